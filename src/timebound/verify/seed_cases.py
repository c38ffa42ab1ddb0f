"""The seed papers' documented violations as falsification problems (``timebound falsify --list``).

* ``seed-002-eta``: auv2019 Lemma 3, bound (12) (catalogue entry 12,
  :func:`timebound.bounds.fixed_time_super_twisting_bound`), isolated: the sliding dynamics
  ``sigma' = -phi1 sig^(1/2)(sigma) - phi2 sig^p(sigma) + zeta``,
  ``zeta' = -eta sign(sigma) + D'(t)`` with the catalogue's gains that satisfy the conditions at
  ``L = 0`` (``phi1, phi2, eta, p = 9.456, 8, 6, 3/2``: (12) = 1.1756 s) and
  ``sigma(0) = zeta(0) = 0`` (where (12) is valid, docs/papers/auv2019.md §3 caveat (a)). The
  claim under test is (12) with ``L = 0`` used for disturbance rates ``sup |D'|`` up to
  ``2 eta`` (the campaign's multisines): the hypothesis ``eta > sup |D'|`` is assumed. The
  documented answer: violated where ``sup |D'| > eta`` (the super-twisting integral cannot
  follow ``D'``); with ``sup |D'| <= eta`` it holds.
* ``seed-003-barrier``: ptsmc2025 Example A case 2 (the packaged ``ptsmc2025-blf`` campaign):
  initial states near the barrier edge ``|s(0)| -> k_b`` inside the admissible set leave it
  (``|s| >= k_b``, status ``left_domain``) in discrete time; docs/papers/ptsmc2025.md §7:
  the ``sigma(0) = 20`` run reaches ``max |s| = 2.16 k_b``, while with ``dt = 5e-6`` it stays at
  ``0.99984 k_b``. Verify's explanation classifies it.
* ``seed-004-a3``: zhao2010 Case 2 (RFTSC (17), nominal masses 0.4 / 1.2 kg against the true
  0.5 / 1.5 kg, set-point ``q_d = (1, 1)``), Theorem 2's bound used although (A3) fails at the
  set-point (docs/papers/zhao2010.md finding 4: ``||rho|| = 1.50 > b0 + b1 ||q_d|| = 1.04``):
  ``assume = "(A3) covers the model error"``. The robust term cannot cancel the gravity
  mismatch, so the error stops at a floor (about ``3e-5`` rad without disturbance) instead of
  reaching zero in finite time: in band ``1e-3`` (with the campaign's disturbances) the bound
  is missed.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..controllers.base import AbstractController
from ..guarantee import Guarantee, GuaranteeContext, Hypothesis
from ..plants.base import AbstractPlant

__all__ = ["seed_problems", "Lemma3Sliding", "Lemma3Integral", "LEMMA3_GAINS"]

LEMMA3_GAINS = {"phi1": 9.456, "phi2": 8.0, "eta": 6.0, "p": 1.5}  # catalogue entry 12 (docs/papers/auv2019.md §3 (b))


class Lemma3Sliding(AbstractPlant):
    """auv2019 Lemma 3's sliding dynamics with state ``(sigma, zeta)``:
    ``sigma' = -phi1 sig^(1/2)(sigma) - phi2 sig^p(sigma) + zeta``, ``zeta' = u + w`` (``u`` the
    integral term ``-eta sign(sigma)`` of :class:`Lemma3Integral`, ``w = D'`` the lumped
    disturbance's rate). The tracked output is ``(sigma, zeta)``: both must reach zero."""

    phi1: jnp.ndarray
    phi2: jnp.ndarray
    p: jnp.ndarray

    def __init__(self, phi1, phi2, p):
        self.phi1, self.phi2, self.p = (jnp.asarray(v, dtype=float) for v in (phi1, phi2, p))

    @property
    def n_states(self) -> int:
        return 2

    @property
    def n_inputs(self) -> int:
        return 1

    def dynamics(self, t, x, u, w):
        s, z = x[0], x[1]
        a = jnp.abs(s)
        sd = -self.phi1 * jnp.sign(s) * jnp.sqrt(a) - self.phi2 * jnp.sign(s) * a**self.p + z
        return jnp.stack([sd, u[0] + w[0]])


class Lemma3Integral(AbstractController):
    """``u = -eta sign(sigma)``, the integral channel of Lemma 3 (auv2019 eq. (11)). Its
    guarantee is (12) with ``L = 0`` (the claim under test), with the hypothesis
    ``eta > sup |D'|`` checked against the loop's disturbance bound (``w = D'``)."""

    ref_order = 0
    eta: jnp.ndarray
    phi1: float = eqx.field(static=True)
    phi2: float = eqx.field(static=True)
    p: float = eqx.field(static=True)

    def __init__(self, eta, phi1, phi2, p):
        self.eta = jnp.asarray(eta, dtype=float)
        self.phi1, self.phi2, self.p = float(phi1), float(phi2), float(p)

    def control(self, t, s, y, ref, d_hat):
        return jnp.atleast_1d(-self.eta * jnp.sign(y[0] - ref[0, 0]))

    def settling_guarantee(self, x0s, context: GuaranteeContext) -> Guarantee:
        """auv2019 Lemma 3, (12) at ``L = 0`` (catalogue entry 12), valid for ``sigma(0) =
        zeta(0) = 0`` and ``eta > sup |D'|``."""
        from .. import bounds

        B = int(np.shape(x0s)[0])
        x0s = np.asarray(x0s, dtype=float)
        eta = float(self.eta)
        L = context.disturbance_bound
        r = bounds.fixed_time_super_twisting_bound(self.phi1, self.phi2, eta, self.p, 0.0)
        hyps = [
            Hypothesis.check("sigma(0) = 0 and zeta(0) = 0", np.all(x0s == 0, axis=1), "(12) is valid from sigma(0) = y(0) + D(0) = 0", B),
            Hypothesis.check("eta > sup |D'|", L is not None and eta > L, f"eta = {eta:g} vs sup |D'| <= {L}", B),
        ]
        return Guarantee.evaluate(r.value, hyps, signal=context.signal, theorem="auv2019 Lemma 3, eq. (12) with L = 0 (entry 12)", B=B)


def _seed002():
    from ..signals import Constant
    from ..sim import ClosedLoop, SimConfig
    from .campaign import Campaign
    from .spec import VerifySpec

    g = LEMMA3_GAINS
    system = ClosedLoop(
        plant=Lemma3Sliding(g["phi1"], g["phi2"], g["p"]),
        controller=Lemma3Integral(g["eta"], g["phi1"], g["phi2"], g["p"]),
        reference=Constant(np.zeros(2)),
    )
    spec = VerifySpec(
        name="seed-002-eta", description="auv2019 Lemma 3 bound (12) at L = 0 with sup|D'| up to 2 eta",
        scenario="<python>", runs=256, chunk_size=128, band=1e-2, initial={"kind": "nominal"},
        disturbance={"kind": "multisine", "amplitude": 2 * g["eta"], "rate": 40.0, "n_tones": 2, "omega_min": 1.0, "omega_max": 100.0},
        bound={"kind": "auto"},
    )
    return Campaign(spec, system, np.zeros(2), SimConfig(t1=3.0, dt=1e-4, Ts=1e-3))


def _seed003():
    from .campaigns import get_campaign

    return get_campaign("ptsmc2025-blf")


def _seed004():
    from .campaign import Campaign
    from .packaged import ZHAO_RFTSC

    spec = ZHAO_RFTSC.with_(
        name="seed-004-a3", band=1e-5, t1=5.0, dt=1e-4, overrides={"reference.params.delay": [0.0, 0.0]},
        disturbance={"kind": "none"}, runs=64, chunk_size=32,
        initial={"kind": "log_radii", "components": "full", "radius_min": 1e-2, "radius_max": 1.0, "n_radii": 8},
        description="zhao2010 Case 2 (paper's nominal masses): Theorem 2 with (A3) assumed",
    )
    return Campaign.from_spec(spec)


def seed_problems() -> list:
    from .problem import KnownAnswer

    return [
        KnownAnswer("seed-002-eta", "auv2019 (12) at L = 0 used with sup|D'| up to 2 eta: violated where sup|D'| > eta = 6",
                    _seed002, None, True, None, assume=("eta > sup |D'|",), tags=("seed",)),
        KnownAnswer("seed-003-barrier", "ptsmc2025 Example A case 2: initial states at the barrier edge |s(0)| -> k_b leave |s| < k_b",
                    _seed003, None, True, None, cause="", tags=("seed",)),
        KnownAnswer("seed-004-a3", "zhao2010 Case 2, Theorem 2 with (A3) assumed although it fails at the set-point (1.50 > 1.04)",
                    _seed004, None, True, None, assume=("(A3) covers the model error",), tags=("seed",)),
    ]
