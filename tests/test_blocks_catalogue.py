"""``timebound blocks`` and the schema pages describe the catalogue that ``build_block`` uses.

Independent checks: a parameter the listing shows is one ``build_block`` accepts (and one it
does not show is rejected); a required one, when left out, is the one ``build_block`` says is
missing; the class a type "builds" is the class of the block built from the packaged
scenario files; a plugin's block shows up with the unit written in its own source; and the
committed pages ``docs/blocks.md`` and ``docs/scenario-schema.md`` are what the code gives.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import textwrap
import tomllib
from pathlib import Path

import pytest

from timebound.cli import main
from timebound.scenarios import KINDS, ScenarioError, packaged_scenarios
from timebound.scenarios.builtin import BUILTIN_BLOCKS
from timebound.scenarios.catalogue import blocks_markdown, describe_block, describe_blocks
from timebound.scenarios.registry import NOT_GIVEN, build_block

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "src/timebound/scenarios/data"


def _json(capsys, *argv) -> list[dict]:
    assert main(["blocks", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_lists_every_builtin_type_of_every_kind(capsys):
    rows = _json(capsys)
    listed = {(r["kind"], r["type"]) for r in rows}
    assert {(k, n) for k in KINDS for n in BUILTIN_BLOCKS[k]} <= listed
    assert len(rows) == len(listed)  # each once
    assert {r["kind"] for r in rows} == set(KINDS)
    assert all(r["builds"] and r["summary"] for r in rows if r["origin"] == "built-in")


def test_one_kind_and_one_type(capsys):
    rows = _json(capsys, "controller")
    assert {r["kind"] for r in rows} == {"controller"} and len(rows) >= len(BUILTIN_BLOCKS["controller"])
    # a name used by two kinds is shown for both
    rows = _json(capsys, "sinusoid")
    assert [(r["kind"], r["builds"]) for r in rows] == [
        ("reference", "timebound.signals.Sinusoid"),
        ("disturbance", "timebound.signals.SinusoidalDisturbance"),
    ]
    (pd,) = _json(capsys, "controller", "pd")
    assert [(p["name"], p["required"], p["default"]) for p in pd["params"]] == [("kp", True, None), ("kd", True, None), ("feedforward", False, True)]


def test_text_output_names_class_parameters_defaults_and_units(capsys):
    assert main(["blocks", "plant", "two_link_arm"]) == 0
    text = capsys.readouterr().out
    head, summary, *rows = text.splitlines()
    assert head == "plant two_link_arm  ->  timebound.plants.two_link.TwoLinkArm"
    assert summary.strip() == "Planar two-link arm (`TwoLinkArm`)."
    by_name = {r.split()[0]: r for r in rows}
    # units of the module docstring of plants/two_link.py: masses, lengths, inertias, gravity
    assert by_name["m1"].split()[1:] == ["float", "required", "[kg]"]
    assert by_name["l2"].split()[1:] == ["float", "required", "[m]"]
    assert by_name["I1"].endswith("default 0.0 [kg m^2]") and by_name["g"].endswith("default 9.81 [m/s^2]")
    assert '"physical" | "printed"' in by_name["gravity_form"] and by_name["gravity_form"].endswith('default "physical"')


@pytest.mark.parametrize("argv,words", [(["contoller"], "(did you mean 'controller'?)"), (["plant", "pnda"], "(did you mean 'panda'?)"),
                                        (["plnt", "panda"], "is not a block kind"), (["a", "b", "c"], "at most KIND and TYPE")])
def test_unknown_names_exit_2_with_a_suggestion(capsys, argv, words):
    assert main(["blocks", *argv]) == 2
    assert words in capsys.readouterr().err


def test_listed_parameters_are_the_ones_build_block_accepts():
    for info in describe_blocks():
        names = [p.name for p in info.params]
        # a name that is not listed is refused, naming that name
        with pytest.raises(ScenarioError) as err:
            build_block(info.kind, {"type": info.type, "params": {"zz_not_listed": 1.0}}, info.kind)
        assert err.value.field == f"{info.kind}.params.zz_not_listed" and "not a parameter" in err.value.rule
        # with nothing given, the missing parameter reported is one the listing marks required
        required = {p.name for p in info.params if p.required}
        if required:
            with pytest.raises(ScenarioError) as err:
                build_block(info.kind, {"type": info.type, "params": {}}, info.kind)
            assert err.value.value is NOT_GIVEN and err.value.field.rsplit(".", 1)[-1] in required, (info.type, str(err.value))
        assert len(set(names)) == len(names)


def _block_specs():
    """Every top-level block table of the packaged scenario files, as (file, kind, spec)."""
    for sid in packaged_scenarios():
        data = tomllib.loads((DATA / f"{sid}.toml").read_text())
        for kind in KINDS:
            if kind in data:
                yield sid, kind, data[kind]


def test_builds_is_the_class_of_the_built_block():
    seen = set()
    for sid, kind, spec in _block_specs():
        if (kind, spec["type"]) in seen:
            continue
        seen.add((kind, spec["type"]))
        block = build_block(kind, spec, kind)
        declared = describe_block(kind, spec["type"]).builds
        assert f"{type(block).__module__}.{type(block).__qualname__}" == declared, (sid, kind, spec["type"])
    assert len(seen) >= 20  # the packaged files use most of the catalogue


def test_a_plugin_block_is_listed_with_its_own_units(tmp_path, monkeypatch, capsys):
    (tmp_path / "blocks_units_plugin.py").write_text(textwrap.dedent('''
        from typing import Annotated
        import timebound
        from timebound.scenarios.units import Unit


        @timebound.scenarios.register_block("controller", "catalogue_test_law")
        def law(gain: float, horizon: Annotated[float, Unit("s")] = 2.0, mode: str = "a") -> timebound.PD:
            """A user's law for the catalogue test.

            More text that is not the summary.
            """
            return timebound.PD(gain, gain)
    '''))
    monkeypatch.chdir(tmp_path)
    assert main(["blocks", "--plugin", "blocks_units_plugin", "controller", "catalogue_test_law", "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["origin"] == "blocks_units_plugin.law" and row["builds"] == "timebound.controllers.linear.PD"
    assert row["summary"] == "A user's law for the catalogue test."
    assert [(p["name"], p["type"], p["default"], p["units"]) for p in row["params"]] == [
        ("gain", "float", None, None), ("horizon", "float", 2.0, "s"), ("mode", "string", "a", None)]
    # the generated page lists built-in types only, whatever a process has registered
    assert "catalogue_test_law" not in blocks_markdown()


def test_committed_schema_pages_are_up_to_date(capsys):
    spec = importlib.util.spec_from_file_location("gen_schema_docs", ROOT / "tools" / "gen_schema_docs.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    assert tool.main(["--check"]) == 0, capsys.readouterr().err
    page = (ROOT / "docs" / "blocks.md").read_text()
    for kind in KINDS:
        for name in BUILTIN_BLOCKS[kind]:
            assert f"### `{name}`" in page, name
    schema = (ROOT / "docs" / "scenario-schema.md").read_text()
    for field in ("initial_state", "divergence_factor", "overrides", "tolerance"):
        assert f"| `{field}` |" in schema, field


def test_units_marker_rejects_an_empty_symbol():
    from timebound.scenarios.units import Unit

    with pytest.raises(ValueError, match="Unit.symbol"):
        Unit(" ")
    assert importlib.import_module("timebound.scenarios").Unit is Unit
