"""Property test over the Python API (issue 15, "the bar": 3000 hypothesis cases).

Two generators:

* **block constructors**: every row of the controller/observer table of
  ``test_gain_validation`` with one numeric parameter replaced by a drawn value (the row's
  documented bad values, any float including NaN/inf/huge/tiny, NumPy scalars, and
  non-numeric values: strings, None, dicts, junk/ragged lists, bools, complex numbers).
  Invariant: it builds, or raises ``ValueError``/``TypeError`` (``ValueError`` for a
  non-numeric value) whose message names the parameter; never another exception, and never
  a silent accept of a value the row documents as bad, of a non-finite number or of a
  non-numeric value (``None`` only where the parameter's default is ``None``);
* **SimConfig**: keyword sets drawn per field from valid, degenerate and wrongly typed
  values. Invariant: it is accepted and then satisfies every documented rule (finite
  ``t0 < t1``, ``dt > 0``, ``Ts`` a multiple of ``dt``, ``1 <= n_ticks <= max_ticks``,
  ``save_every`` dividing the ticks, ``n_saved <= max_saved``, bands and windows as
  documented, and no bool or string taken for a number), or raises ``ValueError``
  starting ``SimConfig.<field>`` for a field that was given; never another exception.

Default run: 100 + 100 examples; ``-m slow``: 2000 + 1000 (the 3000-case bar).
"""

from __future__ import annotations

import inspect
import math
import re
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from test_gain_validation import TABLE
from timebound.sim import SimConfig

ROWS = [(name, build, p, bad) for name, build, params in TABLE for p, bad in params.items()]


def _same(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


def _numbers():
    return st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from([0.0, -0.0, 1.0, 0.5, 1.5, 2.0, 1e-300, 1e300, -1e300]),
        st.floats(-1e6, 1e6).map(np.float32),
        st.integers(-5, 5).map(np.int64),
        st.floats(0.01, 100.0).map(np.float64),
    )


class NonNumeric:
    """A drawn value that is not a number (so that :func:`_check_block` knows)."""

    def __init__(self, value):
        self.value = value

    def __repr__(self):
        return f"NonNumeric({self.value!r})"


def _non_numeric():
    scalar = st.one_of(st.text(max_size=4), st.none(), st.booleans(), st.just({}), st.just({"a": 1.0}), st.complex_numbers(max_magnitude=10).filter(lambda z: z.imag != 0))
    junk = st.lists(st.one_of(scalar, st.floats(-10, 10), st.lists(st.floats(-10, 10), max_size=2)), min_size=1, max_size=3).filter(_not_numeric)
    return st.one_of(scalar, junk, st.sampled_from(["1.0", np.bool_(True), b"1", [[1.0, 2.0], [3.0]], np.array(["a"])])).map(NonNumeric)


def _not_numeric(x) -> bool:
    try:
        arr = np.asarray(x)
    except ValueError:  # ragged
        return True
    return arr.dtype.kind not in "iuf" or arr.size == 0


def _block_case():
    return st.sampled_from(ROWS).flatmap(lambda row: st.tuples(st.just(row), st.one_of(st.sampled_from(row[3]), _numbers(), _non_numeric())))


def _check_block(row, value) -> None:
    name, build, param, bad = row
    if isinstance(value, NonNumeric):
        _check_non_numeric(row, value.value)
        return
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the ESOs' gain-condition warnings
            build(**{param: value})
    except (ValueError, TypeError) as exc:
        msg = str(exc)
        assert re.search(rf"(^|[.\s,]){re.escape(param)}\s*=", msg), f"{name}.{param}={value!r}: message does not name it: {msg}"
        return
    # accepted: it must not be a documented bad value, nor non-finite
    assert not any(_same(value, b) for b in bad), f"{name}.{param}={value!r}: a documented bad value was accepted"
    arr = np.asarray(value, dtype=float)
    assert np.all(np.isfinite(arr)), f"{name}.{param}={value!r}: a non-finite value was accepted"


def _check_non_numeric(row, value) -> None:
    name, build, param, _ = row
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            build(**{param: value})
    except ValueError as exc:
        msg = str(exc)
        assert re.search(rf"\b[A-Z]\w*\.{re.escape(param)}=", msg) and "must be" in msg, f"{name}.{param}={value!r}: message does not name it: {msg}"
        return
    default = inspect.signature(build).parameters[param].default
    assert value is None and default is None, f"{name}.{param}={value!r}: a non-numeric value was accepted"


NUM_FIELDS = ("t1", "dt", "Ts", "t0", "divergence_threshold", "divergence_factor")
POOLS = {
    "t1": [1.0, 0.5, 2, 1e-300, 1e300, math.nan, math.inf, -1.0, 0.0, True, "5", np.float32(1.0)],
    "dt": [1e-3, 0.25, 0.3, math.nan, math.inf, -1e-3, 0.0, 1e300, np.float32(1e-3), True],
    "Ts": [None, 1e-3, 2e-3, 1.5e-3, 0.0, math.nan, 0.5, "x"],
    "t0": [0.0, 0.5, -1.0, math.nan, math.inf, np.float64(0.25)],
    "mode": ["sampled", "continuous", "x", 1],
    "solver": ["rk4", "euler", "heun", "dopri5", 3],
    "save_every": [1, 2, 3, 0, -1, 2.0, np.int64(2), True, 1000],
    "divergence_threshold": [1e8, 0.0, -1.0, math.nan, math.inf],
    "divergence_factor": [None, 100.0, 0.0, -1.0, math.nan, math.inf],
    "bands": [(), (0.1,), (0.1, 1e-3), [0.05], (-1.0,), (math.nan,), (math.inf,), (True,), "ab", 5],
    "windows": [(), ((0.0, 0.5),), [[0, 1]], ((0.5, 0.1),), ((math.nan, 1.0),), ((0.0,),), ((-math.inf, math.inf),), ((math.inf, math.inf),),
                ((0.0, "1"),), "ab", 5],
    "max_ticks": [10**9, 0, 10, 2.0],
    "max_saved": [10**7, 1, 5],
}


def _config_case():
    always = st.fixed_dictionaries({"t1": st.sampled_from(POOLS["t1"]), "dt": st.sampled_from(POOLS["dt"])})
    optional = st.fixed_dictionaries({}, optional={k: st.sampled_from(v) for k, v in POOLS.items() if k not in ("t1", "dt")})
    return st.tuples(always, optional).map(lambda d: {**d[0], **d[1]})


def _is_real(v) -> bool:
    return not isinstance(v, (bool, np.bool_, str)) and isinstance(v, (int, float, np.integer, np.floating))


def _check_config(kw) -> None:
    try:
        cfg = SimConfig(**kw)
    except ValueError as exc:
        m = re.match(r"SimConfig\.([A-Za-z_0-9]+)", str(exc))
        assert m, f"{kw}: message does not start with the field: {exc}"
        cross = m.group(1) == "save_every" and "max_saved" in str(exc)  # too many saved points: the default save_every is the fix
        assert m.group(1) in kw or cross, f"{kw}: names {m.group(1)!r}, which was not given: {exc}"
        return
    # accepted: every documented rule holds, and no bool/string was read as a number
    for f in NUM_FIELDS:
        if kw.get(f) is not None:
            assert _is_real(kw[f]) and math.isfinite(float(kw[f])), f"{kw}: {f}={kw[f]!r} accepted"
    assert math.isfinite(cfg.t0) and math.isfinite(cfg.t1) and cfg.t0 < cfg.t1 and cfg.dt > 0
    ratio = cfg.tick / cfg.dt
    assert abs(ratio - round(ratio)) <= 1e-9 * ratio and round(ratio) >= 1
    if cfg.mode == "continuous":
        assert cfg.substeps == 1
    n = (cfg.t1 - cfg.t0) / cfg.tick
    assert 1 <= cfg.n_ticks <= cfg.max_ticks and abs(n - cfg.n_ticks) <= 1e-9 * n
    assert isinstance(cfg.save_every, int) and not isinstance(kw.get("save_every"), (bool, float)) and cfg.n_ticks % cfg.save_every == 0
    assert cfg.n_saved <= cfg.max_saved and cfg.divergence_threshold > 0
    assert cfg.divergence_factor is None or cfg.divergence_factor > 0
    assert all(_is_real(b) for b in kw.get("bands", ())) and all(math.isfinite(b) and b > 0 for b in cfg.bands)
    for a, b in cfg.windows:
        assert not (math.isnan(a) or math.isnan(b)) and a < b
    assert cfg.mode in ("sampled", "continuous") and cfg.solver in ("rk4", "euler", "heun")


_FAST = settings(max_examples=100, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
_SLOW_BLOCKS = settings(max_examples=2000, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
_SLOW_CONFIGS = settings(max_examples=1000, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


@_FAST
@given(_block_case())
def test_block_constructors_build_or_name_the_parameter(case):
    _check_block(*case)


@_FAST
@given(_config_case())
def test_simconfig_is_valid_or_names_the_field(kw):
    _check_config(kw)


@pytest.mark.slow
@_SLOW_BLOCKS
@given(_block_case())
def test_block_constructors_full_corpus(case):
    _check_block(*case)


@pytest.mark.slow
@_SLOW_CONFIGS
@given(_config_case())
def test_simconfig_full_corpus(kw):
    _check_config(kw)


def test_the_checks_catch_a_silent_accept_and_an_unnamed_error():
    """The invariants can fail: a constructor that accepts NaN, and one whose error does
    not name the field, are both reported."""
    row = ("Fake", lambda k=1.0: k, "k", [math.nan])
    with pytest.raises(AssertionError, match="documented bad value was accepted"):
        _check_block(row, math.nan)

    def unnamed(k=1.0):
        raise ValueError("something went wrong")

    with pytest.raises(AssertionError, match="does not name it"):
        _check_block(("Fake", unnamed, "k", []), 2.0)
    with pytest.raises(AssertionError, match="non-numeric value was accepted"):
        _check_block(row, NonNumeric("x"))
    with pytest.raises(AssertionError, match="does not name it"):
        _check_block(("Fake", unnamed, "k", []), NonNumeric(None))
