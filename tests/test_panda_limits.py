"""The Panda scenarios within the Panda's documented joint torque limits (claims L1-L3).

Independent sources:

* the limits: Franka's FCI documentation, "Robot and interface specifications", limits for
  Panda: tau_max = (87, 87, 87, 87, 12, 12, 12) N m (written out below by hand), and the
  ``effort`` attributes of example-robot-data's ``panda.urdf``, read here with ``xml.etree``
  (not with the package's URDF parser);
* the saturation: ``|clip(u, -L, L)_i| <= L_i`` and ``clip`` of a value inside the limits is that
  value, exactly (IEEE comparisons, no arithmetic); ``clip(u, -inf, inf) = u`` bit for bit, so the
  ideal case (``+inf`` limits) equals a loop without the block; the slow test checks it on the
  Panda closed loop, and that the limited case runs the ideal case's compiled program.

Default run: no closed-loop Panda run (a 7-joint compile takes 15-60 s); the closed-loop checks
are slow.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import jax.numpy as jnp
import numpy as np
import pytest

import timebound  # noqa: F401  (float64)
from timebound.actuators import IdealActuator, Saturation
from timebound.papers import panda as P
from timebound.scenarios import load_scenario

#: Franka Emika, FCI documentation, "Robot and interface specifications", limits for Panda (N m)
FRANKA_TAU_MAX = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)


def _urdf_effort() -> np.ndarray:
    from timebound.plants.urdf import example_robot_data_path

    root = ET.parse(example_robot_data_path("panda_description/urdf/panda.urdf")).getroot()
    effort = {j.get("name"): float(j.find("limit").get("effort")) for j in root.findall("joint") if j.get("type") == "revolute"}
    return np.asarray([effort[f"panda_joint{i}"] for i in range(1, 8)])


def test_saturation_keeps_every_torque_within_its_limit_exactly():
    lim = np.asarray(FRANKA_TAU_MAX)
    rng = np.random.default_rng(18)
    u = np.concatenate([rng.normal(0.0, 60.0, (2000, 7)), rng.normal(0.0, 1e6, (200, 7)),
                        lim[None], -lim[None], np.nextafter(lim, np.inf)[None], np.full((1, 7), np.inf), np.full((1, 7), -np.inf)])
    sat = Saturation(lim)
    out = np.asarray(sat(0.0, jnp.asarray(u)))
    assert np.all(np.abs(out) <= lim)
    inside = np.abs(u) <= lim
    np.testing.assert_array_equal(out[inside], u[inside])  # untouched inside, bit for bit
    np.testing.assert_array_equal(out[~inside], np.sign(u[~inside]) * np.broadcast_to(lim, u.shape)[~inside])
    assert inside.mean() > 0.2 and (~inside).mean() > 0.2  # both sides exercised


def test_infinite_limits_are_the_identity_bit_for_bit():
    """``clip(u, -inf, inf)`` is ``u`` bit for bit, signed zeros and +-1.7e308 included. XLA on the
    CPU flushes subnormals to zero in every operation (so no block of the loop ever outputs one),
    the clip included: on those it gives a zero."""
    rng = np.random.default_rng(7)
    u = np.concatenate([rng.normal(0.0, 1.0, 500) * 10.0 ** rng.integers(-300, 300, 500), [0.0, -0.0, 1.7e308, -1.7e308, 5e-324, -2.2e-308]])
    out = np.asarray(Saturation(np.full(u.shape, np.inf))(0.0, jnp.asarray(u)))
    normal = (u == 0) | (np.abs(u) >= np.finfo(float).tiny)
    assert normal.sum() == u.size - 2
    assert out[normal].tobytes() == u[normal].tobytes()
    np.testing.assert_array_equal(out[~normal], 0.0)


@pytest.mark.requires_robots
def test_documented_limits_match_franka_and_the_urdf():
    np.testing.assert_array_equal(_urdf_effort(), FRANKA_TAU_MAX)
    for file in P.FILES:
        np.testing.assert_array_equal(P.documented_limits(file), FRANKA_TAU_MAX)


def test_each_file_has_an_ideal_and_a_limited_case_differing_only_in_the_limits():
    """Case ``full`` keeps the ideal actuator as +inf limits, case ``torque_limits`` the documented
    ones; nothing else differs, so both build the same loop structure (one compiled program), and
    the claims L1-L3 read the runs ``reproduce`` makes."""
    for file, lid in zip(P.FILES, ("L1", "L2", "L3"), strict=True):
        scen = load_scenario(f"panda/{file}")
        assert scen.case_names() == ["full", "torque_limits"]
        ideal, lim = (scen.case(c).model_dump() for c in P.CASES)
        assert ideal["actuator"] == {"type": "saturation", "params": {"limit": [np.inf] * 7}}
        assert lim["actuator"] == {"type": "saturation", "params": {"limit": list(FRANKA_TAU_MAX)}}
        for d in (ideal, lim):
            for key in ("id", "description", "actuator"):
                d.pop(key)
        assert ideal == lim
        claims = {c.id: c for c in scen.claims}
        assert set(claims) == {P.CLAIM_OF[file], lid}
        runs = {ch.run for ch in claims[lid].checks}
        assert runs == {file, f"{file}.torque_limits"}
        assert claims[lid].expect == "hold"


def test_bad_case_is_named():
    with pytest.raises(ValueError, match=r"case='ideal': must be one of \('full', 'torque_limits'\)"):
        P.panda_scenario("rftsc", case="ideal")
    with pytest.raises(ValueError, match=r"cases: 'x': must be one of"):
        P.run_designs(("rftsc",), cases=("x",))


# ------------------------------------------------------------------------ closed loop (slow)
@pytest.mark.slow  # two 7-joint compiles (with and without the block): 30-120 s
@pytest.mark.requires_robots
def test_panda_ideal_block_is_bit_identical_and_the_limited_case_reuses_the_program():
    import dataclasses

    import equinox as eqx

    from timebound.sim import program_cache, simulate

    def short(file, case):
        system, x0, cfg = P.panda_scenario(file, case=case).build()
        return system, x0, dataclasses.replace(cfg, t1=0.05, save_every=1)  # every tick saved

    system, x0, cfg = short("rftsc", "full")
    bare = eqx.tree_at(lambda s: s.actuator, system, IdealActuator())
    r_block = simulate(system, x0, cfg, name="ideal-block")
    r_bare = simulate(bare, x0, cfg, name="no-block")
    for k in r_bare.signals:
        assert np.asarray(r_block[k]).tobytes() == np.asarray(r_bare[k]).tobytes(), k
    np.testing.assert_array_equal(r_block.u_peak, r_bare.u_peak)
    # the limited case: the same compiled program (no new build), every tick within the limits
    n_programs = len(program_cache().programs)
    lim_system, _, _ = short("rftsc", "torque_limits")
    r_lim = simulate(lim_system, x0, cfg, name="limited")
    assert r_lim.attrs["backend"] == r_block.attrs["backend"]
    if r_lim.attrs["backend"] == "native":
        assert len(program_cache().programs) == n_programs
    ua, u = np.asarray(r_lim["u_applied"]), np.asarray(r_lim["u"])
    assert np.all(np.abs(ua) <= np.asarray(FRANKA_TAU_MAX))
    np.testing.assert_array_equal(ua, np.clip(u, -np.asarray(FRANKA_TAU_MAX), FRANKA_TAU_MAX))
    assert np.any(np.abs(u) > FRANKA_TAU_MAX)  # RFTSC does command beyond the wrist limits here


@pytest.mark.slow
@pytest.mark.requires_robots
def test_fast_timeline_within_limits_claims():
    """Each law on the reduced timeline within the limits: the P criterion holds, the applied
    torque stays within tau_max on the saved grid; FTSM + FTDO and FxTIDTC + FxTESDO command
    below tau_max at every tick, so their limited runs equal the ideal ones."""
    runs = P.run_designs(fast=True, cases=P.CASES)
    table = P.claim_values(runs)
    lim = np.asarray(FRANKA_TAU_MAX)
    for file in P.FILES:
        name = f"{file}.torque_limits"
        assert runs[name].result.status == "ok"
        assert np.all(table.get(name, "max_err_after_settle") < 1e-3)
        assert np.all(table.get(name, "applied_peak_grid") <= lim)
        if file != "rftsc":
            assert np.all(table.get(name, "commanded_peak") < lim)
            np.testing.assert_array_equal(table.get(name, "diff_from_ideal"), 0.0)
    assert P.figure_limits(runs) is not None
