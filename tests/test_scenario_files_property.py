"""Property test over scenario *files*: a packaged TOML file with one
value replaced (wrong type, sign, NaN/inf, huge, empty, wrong length), one line deleted, a
junk line added or its bytes cut either loads and builds into a loop whose sizes fit
(``ClosedLoop.check``, before tracing), or raises :class:`ScenarioError` with a field, a
value and a rule. Never another exception.

Default run: 50 examples; the full corpus (600 examples, every packaged file) runs with
``-m slow``.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from timebound.scenarios import ScenarioError, load_scenario

DATA = Path(__file__).parents[1] / "src" / "timebound" / "scenarios" / "data"
FILES = sorted(DATA.glob("*/*.toml"))
# a `key = value` assignment (top level or inside an inline table); the value stops at , } or a newline
ASSIGN = re.compile(r"(?m)(\b[A-Za-z_][A-Za-z0-9_]*\s*=\s*)([^,}\n\[{]+|\[[^\[\]\n]*\])")

VALUES = [
    "true", "false", '"5.0"', '"yes"', '""', "nan", "-nan", "inf", "-inf", "1e300", "-1e300", "0", "-1", "-1.0",
    "2.5", "1e-300", "[]", "{}", "[1.0, 2.0, 3.0]", "[nan]", "[[1.0]]", '{ type = "no_such_block" }', "9223372036854775807",
]


def _mutant(text: str, kind: str, i: int, value: str, junk: bytes) -> bytes:
    matches = list(ASSIGN.finditer(text))
    lines = text.splitlines(keepends=True)
    if kind == "replace" and matches:
        m = matches[i % len(matches)]
        return (text[: m.start(2)] + value + text[m.end(2):]).encode()
    if kind == "delete_line":
        del lines[i % len(lines)]
        return "".join(lines).encode()
    if kind == "junk_line":
        raw_lines = [line.encode() for line in lines]
        raw_lines.insert(i % (len(raw_lines) + 1), junk + b"\n")
        return b"".join(raw_lines)
    raw = text.encode()
    return raw[: i % (len(raw) + 1)]  # "truncate"


def _check(raw: bytes, tmp: Path) -> str:
    path = tmp / "mutant.toml"
    path.write_bytes(raw)
    try:
        scen = load_scenario(path)
        built = [scen.build()] + [scen.case(c).build() for c in scen.case_names()[:1]]
    except ScenarioError as exc:
        assert exc.field and exc.rule, str(exc)
        assert str(exc).startswith(str(exc.field))
        assert len(str(exc)) < 2000, "an error message must not dump the file"
        return "error"
    for system, x0, cfg in built:
        # an accepted file gives a loop whose blocks fit the plant, a finite initial state
        # and a finite positive step on a non-empty horizon
        assert x0.shape == (system.plant.n_states,) and np.all(np.isfinite(x0))
        assert math.isfinite(cfg.dt) and cfg.dt > 0 and math.isfinite(cfg.t1) and cfg.t1 > cfg.t0
    return "ok"


_mutation = st.tuples(
    st.sampled_from(FILES),
    st.sampled_from(["replace"] * 6 + ["delete_line", "junk_line", "truncate"]),
    st.integers(0, 10_000),
    st.sampled_from(VALUES),
    st.binary(min_size=1, max_size=12).filter(lambda b: b"\n" not in b and b"\r" not in b),
)


def _run(mutation, tmp_path_factory):
    f, kind, i, value, junk = mutation
    _check(_mutant(f.read_text(), kind, i, value, junk), tmp_path_factory.mktemp("m"))


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture], derandomize=True)
@given(_mutation)
def test_mutated_scenario_files_load_or_give_a_clear_error(tmp_path_factory, mutation):
    _run(mutation, tmp_path_factory)


@pytest.mark.slow
@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture], derandomize=True)
@given(_mutation)
def test_mutated_scenario_files_full_corpus(tmp_path_factory, mutation):
    _run(mutation, tmp_path_factory)


def test_the_mutations_are_real(tmp_path):
    """The generator makes the defects of the audit: each of these is rejected."""
    demo = (DATA / "demo" / "computed_torque.toml").read_text()
    t1 = [k for k, m in enumerate(ASSIGN.finditer(demo)) if m.group(1).startswith("t1")][0]
    for value in ("true", '"5.0"', "nan", "inf", "-1", "[]"):
        assert _check(_mutant(demo, "replace", t1, value, b""), tmp_path) == "error", value
    assert _check(_mutant(demo, "replace", t1, "5.0", b""), tmp_path) == "ok"
    assert _check(_mutant(demo, "truncate", 37, "", b""), tmp_path) == "error"
    assert _check(b"\xef\xbb\xbf" + demo.encode(), tmp_path) == "ok"
