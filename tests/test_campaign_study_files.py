"""Campaign and study files are validated as strictly as scenario files (issue 25): no type
coercion, no NaN or infinity, unknown keys named with the accepted ones; the CLI exits 2
with field, value and rule and no traceback."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

from timebound.cli import main
from timebound.tune import TuneSpec, TuneSpecError, load_tune_spec
from timebound.verify.spec import VerifySpec, VerifySpecError, load_verify_spec

sys.path.insert(0, str(Path(__file__).parent))
from test_tune import spec_data  # noqa: E402

CAMPAIGN = 'scenario = "demo/computed_torque"\nruns = 16\nband = 0.01\n'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, str):
        return f'"{v}"'
    return repr(v)


def _campaign(tmp_path, text: str) -> Path:
    p = tmp_path / "campaign.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "edit, field, value, rule",
    [
        (('runs = 16', 'runs = "16"'), "runs", "'16'", "valid integer"),
        (('band = 0.01', 'band = "0.01"'), "band", "'0.01'", "valid number"),
        (('runs = 16', 'runs = true'), "runs", "True", "valid integer"),
        (('band = 0.01', 'band = nan'), "band", "nan", "finite number"),
        (('band = 0.01', 'band = 0.01\n[bound]\nkind = "constant"\nvalue = inf'), "bound.value", "inf", "finite number"),
        (('band = 0.01', 'band = 0.01\n[disturbance]\nkind = "constant"\namplitude = nan'), "disturbance.amplitude", "nan", "finite number"),
        (('band = 0.01', 'band = 0.01\n[[gains]]\npath = "controller.kp"\nlow = 0.5\nhigh = 2.0\nlog = "yes"'), "gains.0.log", "'yes'", "valid boolean"),
    ],
)
def test_campaign_file_refuses_coercion_and_non_finite_numbers(tmp_path, edit, field, value, rule):
    path = _campaign(tmp_path, CAMPAIGN.replace(*edit))
    with pytest.raises(VerifySpecError) as exc:
        load_verify_spec(path)
    assert str(exc.value).startswith(f"{field} = {value}: ") and rule in exc.value.rule


def test_campaign_file_accepts_an_integer_where_a_float_is_expected(tmp_path):
    spec = load_verify_spec(_campaign(tmp_path, CAMPAIGN.replace("band = 0.01", "band = 1")))
    assert spec.band == 1.0 and isinstance(spec.band, float)


def test_unknown_campaign_key_lists_every_accepted_key(tmp_path):
    with pytest.raises(VerifySpecError) as exc:
        load_verify_spec(_campaign(tmp_path, CAMPAIGN + "bands = 0.1\n"))
    assert exc.value.field == "bands"
    assert exc.value.rule.endswith("allowed: " + ", ".join(sorted(VerifySpec.model_fields)))


def test_verify_cli_exits_2_on_a_coerced_campaign_field(tmp_path, capsys):
    path = _campaign(tmp_path, CAMPAIGN.replace("runs = 16", 'runs = "16"'))
    rc = main(["verify", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr()
    assert rc == 2
    assert "runs = '16': Input should be a valid integer" in err.out + err.err
    assert "Traceback" not in err.out + err.err
    assert not (tmp_path / "out").exists()


def _study_file(tmp_path, data: dict) -> Path:
    """A study TOML file written from ``data`` (the tables and arrays of tables used by the
    study format only)."""
    lines, tables = [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((f"[{k}]", v))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            tables += [(f"[[{k}]]", item) for item in v]
        else:
            lines.append(f"{k} = {_toml_value(v) if not isinstance(v, list) else '[' + ', '.join(map(_toml_value, v)) + ']'}")
    for head, table in tables:
        lines.append(head)
        for key, v in table.items():
            k = f'"{key}"' if "." in key else key
            if isinstance(v, dict):
                inner = ", ".join(f'"{kk}" = [{", ".join(map(_toml_value, vv))}]' for kk, vv in v.items())
                lines.append(f"{k} = {{ {inner} }}")
            elif isinstance(v, list):
                lines.append(f"{k} = [{', '.join(map(_toml_value, v))}]")
            else:
                lines.append(f"{k} = {_toml_value(v)}")
    p = tmp_path / "study.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_study_file_round_trip_is_the_parsed_study(tmp_path):
    spec = load_tune_spec(_study_file(tmp_path, spec_data()))
    assert spec.budget.trials == 6 and spec.gains[1].high == 4.0 and spec.constraints[0].max == 2.0
    assert spec.overrides == {"reference.params.delay": [0.0, 0.0]}


@pytest.mark.parametrize(
    "change, field, value, rule",
    [
        ({"budget": {"trials": "2"}}, "budget.trials", "'2'", "valid integer"),
        ({"runs": True}, "runs", "True", "valid integer"),
        ({"gains": [{"path": "controller.params.k1", "low": 1.0, "high": 2.0, "log": "yes"}]}, "gains.0.log", "'yes'", "valid boolean"),
        ({"constraints": [{"kind": "metric", "metric": "u_peak", "max": math.nan}]}, "constraints.0.max", "nan", "finite number"),
        ({"constraints": [{"kind": "bound", "max": math.inf}]}, "constraints.0.max", "inf", "finite number"),
        ({"band": math.nan}, "band", "nan", "finite number"),
    ],
)
def test_study_file_refuses_coercion_and_non_finite_numbers(tmp_path, change, field, value, rule):
    with pytest.raises(TuneSpecError) as exc:
        load_tune_spec(_study_file(tmp_path, spec_data(**change)))
    assert str(exc.value).startswith(f"{field} = {value}: ") and rule in exc.value.rule


def test_unknown_study_keys_list_the_accepted_ones(tmp_path):
    with pytest.raises(TuneSpecError) as exc:
        load_tune_spec(_study_file(tmp_path, spec_data(trials=4)))
    assert exc.value.field == "trials"
    assert exc.value.rule.endswith("allowed: " + ", ".join(sorted(TuneSpec.model_fields)))


def test_tune_cli_exits_2_on_a_coerced_study_field(tmp_path, capsys):
    path = _study_file(tmp_path, spec_data(budget={"trials": "2"}))
    rc = main(["tune", str(path), "--out", str(tmp_path / "out")])
    out = capsys.readouterr()
    assert rc == 2 and "budget.trials = '2': Input should be a valid integer" in out.out + out.err
    assert "Traceback" not in out.out + out.err


def test_committed_campaign_and_study_pages_are_up_to_date(capsys):
    """docs/campaign-schema.md and docs/study-schema.md are what tools/gen_schema_docs.py gives
    from the specs now, and list every field of every table."""
    import importlib.util

    from timebound.tune.spec import Budget, GainRange, Objective, VerifyStep
    from timebound.verify.spec import BoundSpec, ContextSpec, DisturbanceSpec, GainSpec, InitialSpec

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("gen_schema_docs", root / "tools" / "gen_schema_docs.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    assert tool.main(["--check"]) == 0, capsys.readouterr().err
    pages = {"campaign-schema.md": (VerifySpec, InitialSpec, DisturbanceSpec, GainSpec, BoundSpec),
             "study-schema.md": (TuneSpec, GainRange, Objective, Budget, ContextSpec, VerifyStep, InitialSpec)}
    for page, models in pages.items():
        text = (root / "docs" / page).read_text()
        for model in models:
            section = text.split(f"## {model.__name__}\n", 1)[1].split("\n## ", 1)[0]
            for field in model.model_fields:
                assert f"| `{field}` |" in section, (page, model.__name__, field)


def test_a_campaign_context_is_read_and_left_out_of_the_default_fingerprint(tmp_path):
    base = load_verify_spec(_campaign(tmp_path, CAMPAIGN))
    ctx = load_verify_spec(_campaign(tmp_path, CAMPAIGN + "[context]\ndisturbance_bound = 0.3\nlumped_bound = [1.0, 2.0]\n"))
    assert ctx.context.disturbance_bound == 0.3 and ctx.context.lumped_bound == [1.0, 2.0]
    # the default context does not enter the fingerprint (earlier campaigns' folders stay valid); a declared one does
    assert "context" not in base.model_dump(mode="json") or base.fingerprint() == base.with_().fingerprint()
    assert ctx.fingerprint() != base.fingerprint()
    with pytest.raises(VerifySpecError) as exc:
        load_verify_spec(_campaign(tmp_path, CAMPAIGN + "[context]\ndisturbance_bound = -1.0\n"))
    assert exc.value.field == "context.disturbance_bound"


def test_a_declared_disturbance_bound_fills_what_the_blocks_do_not_give():
    import numpy as np

    from timebound.signals import FunctionDisturbance
    from timebound.scenarios import load_scenario
    from timebound.verify.providers import context_for
    from timebound.verify.spec import ContextSpec

    system, _, cfg = load_scenario("zhao2010/case4").case("rftsc").build()
    closed = context_for(system, cfg.t0, cfg.t1, 1e-2)
    assert closed.disturbance_bound == pytest.approx(np.sqrt(2) * 10.0)  # the windowed 10 sin(100 t) on both joints
    unknown = system.__class__(**{**{f: getattr(system, f) for f in system.__dataclass_fields__},
                                  "disturbance": FunctionDisturbance(lambda t, x: np.zeros(2))})
    assert context_for(unknown, cfg.t0, cfg.t1, 1e-2).disturbance_bound is None
    declared = context_for(unknown, cfg.t0, cfg.t1, 1e-2, declared=ContextSpec(disturbance_bound=0.3))
    assert declared.disturbance_bound == 0.3
    assert context_for(system, cfg.t0, cfg.t1, 1e-2, declared=ContextSpec(disturbance_bound=0.3)).disturbance_bound == closed.disturbance_bound


def test_verify_refuses_a_signal_the_loop_does_not_record(tmp_path, capsys):
    path = _campaign(tmp_path, CAMPAIGN + 'signal = "no_such_signal"\n')
    rc = main(["verify", str(path), "--out", str(tmp_path / "out")])
    out = capsys.readouterr()
    assert rc == 2
    assert "signal = 'no_such_signal': is not a signal the loop records" in out.out + out.err and "it records:" in out.out + out.err
