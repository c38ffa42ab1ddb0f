"""The explicit block catalogue and user blocks: ``register_block``, ``--plugin MODULE``, a
scenario file's ``plugins`` key, and the ``timebound.blocks`` entry-point group.

The user's controller of these tests is a PD written outside the package; the closed loop
it gives on ``x'' = u`` (``kp = w^2``, ``kd = 2 w``) has the closed form
``x(t) = x0 (1 + w t) exp(-w t)``, which the simulated runs must match.
"""

from __future__ import annotations

import ast
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import timebound
from timebound import cli
from timebound.scenarios import (
    KINDS,
    PluginError,
    ScenarioError,
    block_factory,
    block_types,
    load_entry_points,
    load_plugin,
    load_scenario,
    parse_scenario,
    register_block,
)
from timebound.scenarios.builtin import BUILTIN_BLOCKS
from timebound.sim import Result

from helpers import plugin_source, user_pd_scenario

W = 3.0  # rad/s


def _scenario_text(type_name: str, plugins: list[str] | None = None) -> str:
    return user_pd_scenario(type_name, plugins, kp=W * W, kd=2 * W)


def _check_closed_form(res: Result) -> None:
    t, x = np.asarray(res.time), np.asarray(res["q"] if "q" in res.signals else res["x"])[:, 0]
    exact = (1.0 + W * t) * np.exp(-W * t)
    assert res.status == "ok"
    assert np.max(np.abs(x - exact)) < 1e-8  # RK4 at dt = 1e-3 on a smooth loop


@pytest.fixture
def user_dir(tmp_path, monkeypatch):
    """A folder with a user's plugin module; the module is forgotten afterwards."""
    name = f"my_blocks_{tmp_path.name.replace('-', '_')}"
    type_name = f"user_pd_{tmp_path.name.replace('-', '_')}"
    (tmp_path / f"{name}.py").write_text(plugin_source(type_name))
    monkeypatch.chdir(tmp_path)
    yield tmp_path, name, type_name
    sys.modules.pop(name, None)


# ------------------------------------------------------------------ the catalogue
def test_import_timebound_exposes_scenarios_and_the_paper_blocks():
    # in a fresh interpreter: the README's `@timebound.scenarios.register_block` after a plain
    # `import timebound`, and the blocks the papers use without importing any paper module
    code = (
        "import sys, timebound;"
        "s = timebound.scenarios; print(s.register_block.__name__);"
        "print(' '.join(s.block_types('disturbance') + s.block_types('controller')));"
        "print(any(m.startswith('timebound.papers') for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(Path(timebound.__file__).parents[1]), "PATH": "/usr/bin:/bin"})
    lines = out.stdout.strip().splitlines()
    assert lines[0] == "register_block"
    for name in ("tip_force_and_joint_torque", "held_gaussian_noise", "viscous_load", "rftsc", "integral_ftsm", "fxtidtc", "pd"):
        assert name in lines[1].split()
    assert lines[2] == "False"


def test_builtin_catalogue_is_one_literal_of_every_kind():
    assert set(BUILTIN_BLOCKS) == set(KINDS)
    # the builtin module registers nothing: BUILTIN_BLOCKS is a dict display, and no call
    # in the module is a registration
    tree = ast.parse(Path(sys.modules["timebound.scenarios.builtin"].__file__).read_text())
    calls = {ast.unparse(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    assert not {c for c in calls if "register" in c}
    literal = [n for n in tree.body if isinstance(n, ast.AnnAssign) and ast.unparse(n.target) == "BUILTIN_BLOCKS"]
    assert len(literal) == 1 and isinstance(literal[0].value, ast.Dict)
    # every entry of the literal is one factory: the dict display's entries, counted in the source
    entries = sum(len(v.keys) for v in literal[0].value.values if isinstance(v, ast.Dict))
    assert sum(len(v) for v in BUILTIN_BLOCKS.values()) == entries >= 51  # 51: the MuJoCo plant joined on 2026-12-25


def test_register_block_refuses_builtin_names_and_conflicts():
    with pytest.raises(ValueError, match="built-in controller type"):
        register_block("controller", "pd")
    with pytest.raises(ValueError, match="must be one of"):
        register_block("gizmo", "x")

    def a():  # noqa: ANN202
        return None

    def b():  # noqa: ANN202
        return None

    register_block("sensor", "test_plugins_conflict")(a)
    register_block("sensor", "test_plugins_conflict")(a)  # the same function again: fine
    with pytest.raises(ValueError, match="already registered"):
        register_block("sensor", "test_plugins_conflict")(b)
    assert block_factory("sensor", "test_plugins_conflict") is a


def test_a_fresh_catalogue_keeps_what_is_registered_in_it():
    """What a ``use_block_catalogue`` block registers is there inside it and gone after; the
    built-in types are in every catalogue."""
    from timebound.scenarios import BlockCatalogue, block_catalogue, use_block_catalogue

    def factory():  # noqa: ANN202
        return None

    outer = block_catalogue()
    with use_block_catalogue(BlockCatalogue()) as fresh:
        assert block_catalogue() is fresh is not outer
        register_block("sensor", "test_plugins_fresh_only")(factory)
        assert block_factory("sensor", "test_plugins_fresh_only") is factory
        assert "pd" in block_types("controller")
    assert block_catalogue() is outer
    assert "test_plugins_fresh_only" not in block_types("sensor")
    with pytest.raises(TypeError, match="must be a BlockCatalogue"):
        with use_block_catalogue({}):
            pass


def test_unknown_type_points_to_plugins():
    with pytest.raises(ScenarioError, match=r"controller\.type.*unknown controller type.*--plugin"):
        parse_scenario(__import__("tomllib").loads(_scenario_text("no_such_law"))).build()


# ------------------------------------------------------------------ plugins
def test_cli_simulate_with_plugin(user_dir, capsys):
    tmp, name, type_name = user_dir
    (tmp / "my.toml").write_text(_scenario_text(type_name))
    out = tmp / "run.nc"
    # without the plugin: the clear "unknown controller type" error, exit 2
    assert cli.main(["simulate", "my.toml", "--out", str(out)]) == 2
    assert "unknown controller type" in capsys.readouterr().err
    assert cli.main(["simulate", "my.toml", "--plugin", name, "--out", str(out)]) == 0
    _check_closed_form(Result.load(out))


def test_scenario_plugins_key(user_dir, tmp_path_factory, monkeypatch):
    tmp, name, type_name = user_dir
    (tmp / "my.toml").write_text(_scenario_text(type_name, plugins=[name]))
    # loaded from another working directory: the module is found next to the scenario file
    monkeypatch.chdir(tmp_path_factory.mktemp("elsewhere"))
    scen = load_scenario(tmp / "my.toml")
    assert scen.plugins == [name]
    system, x0, cfg = scen.build()
    _check_closed_form(timebound.simulate(system, x0, cfg))


def test_plugin_given_as_a_file_path(user_dir):
    tmp, name, type_name = user_dir
    mod = load_plugin(str(tmp / f"{name}.py"))
    assert type_name in block_types("controller") and mod.__name__ == name


def test_bad_plugin_names_give_clear_errors(user_dir, capsys):
    tmp, name, type_name = user_dir
    assert cli.main(["scenarios", "--plugin", "no_such_plugin_module"]) == 2
    err = capsys.readouterr().err
    assert "--plugin[0] = 'no_such_plugin_module'" in err and "no module named 'no_such_plugin_module'" in err
    assert "Traceback" not in err
    (tmp / "broken_plugin.py").write_text("import math\nraise RuntimeError('boom in user code')\n")
    with pytest.raises(PluginError, match="RuntimeError: boom in user code"):
        load_plugin("broken_plugin")
    (tmp / "bad.toml").write_text(_scenario_text(type_name, plugins=["no_such_plugin_module"]))
    with pytest.raises(ScenarioError, match=r"plugins\[0\] = 'no_such_plugin_module'"):
        load_scenario(tmp / "bad.toml")
    with pytest.raises(PluginError, match="no such plugin file"):
        load_plugin("missing.py")


# ------------------------------------------------------------------ entry points
def _fake_distribution(root: Path, value: str) -> None:
    dist = root / "tb_fake_plugin-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: tb-fake-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[timebound.blocks]\nfake = {value}\n")


def test_entry_point_group_loads_a_module(tmp_path, monkeypatch):
    type_name = f"ep_pd_{tmp_path.name.replace('-', '_')}"
    (tmp_path / "tb_ep_blocks.py").write_text(plugin_source(type_name))
    _fake_distribution(tmp_path, "tb_ep_blocks")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        assert "fake" in load_entry_points(force=True)
        assert type_name in block_types("controller")
        assert load_entry_points() == []  # once
    finally:
        sys.modules.pop("tb_ep_blocks", None)


def test_failing_entry_point_raises_every_time(tmp_path, monkeypatch):
    _fake_distribution(tmp_path, "tb_no_such_module_anywhere")
    monkeypatch.syspath_prepend(str(tmp_path))
    match = r"entry point fake = 'tb_no_such_module_anywhere'.*tb-fake-plugin.*ModuleNotFoundError"
    with pytest.raises(PluginError, match=match):
        load_entry_points(force=True)
    with pytest.raises(PluginError, match=match):  # not "loaded" after a failure: the next use raises again
        block_types("controller")
    monkeypatch.undo()
    assert "pd" in block_types("controller")  # the group is healthy again


def test_closed_form_reference_is_right():
    # the independent source itself: x'' = -w^2 x - 2 w x' from (1, 0)
    t = 0.7
    x = (1 + W * t) * math.exp(-W * t)
    xd = -W * W * t * math.exp(-W * t)
    xdd = W**3 * t * math.exp(-W * t) - W * W * math.exp(-W * t)
    assert xdd == pytest.approx(-W * W * x - 2 * W * xd, rel=1e-12)


def test_a_plugin_that_calls_sys_exit_is_a_plugin_error(user_dir, capsys):
    """``sys.exit(3)`` at a plugin's import ended the process with exit 3 and no message
    (issue 25); it is a :class:`PluginError`, exit 2 from the command line."""
    tmp, name, type_name = user_dir
    (tmp / "exiting_plugin.py").write_text("import sys\nsys.exit(3)\n")
    with pytest.raises(PluginError, match=r"importing the plugin raised SystemExit: 3"):
        load_plugin("exiting_plugin")
    with pytest.raises(PluginError, match=r"importing the plugin file raised SystemExit: 3"):
        load_plugin(str(tmp / "exiting_plugin.py"))
    assert cli.main(["scenarios", "--plugin", "exiting_plugin"]) == 2
    assert "SystemExit: 3" in capsys.readouterr().err


def test_a_factory_returning_a_non_block_is_named(user_dir):
    tmp, name, type_name = user_dir
    (tmp / "nonblock_plugin.py").write_text(textwrap.dedent(f'''
        import timebound

        @timebound.scenarios.register_block("controller", "{type_name}_nonblock")
        def not_a_block(kp: float) -> float:
            return kp
        '''))
    load_plugin("nonblock_plugin")
    text = _scenario_text(f"{type_name}_nonblock").replace(f"kp = {W * W}, kd = {2 * W}", "kp = 1.0")
    (tmp / "nb.toml").write_text(text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(tmp / "nb.toml").build()
    assert exc.value.field == "controller.type"
    assert f"the factory of controller type '{type_name}_nonblock' returned a float, not an instance of AbstractController" in exc.value.rule
    sys.modules.pop("nonblock_plugin", None)
