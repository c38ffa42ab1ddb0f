"""The packaged verify campaigns (registered on first use of the campaign registry)."""

from __future__ import annotations

from .campaigns import register_campaign
from .spec import InitialSpec, VerifySpec

# Closed-form test bed: critically damped PD on a double integrator (no finite settling
# time; the bound is the exact time to enter the band, see tests/test_verify.py).
register_campaign(
    VerifySpec(
        name="pd-double-integrator",
        description="critically damped PD on x'' = u, log-spaced initial errors (no bound: exponential)",
        scenario="verify/double_integrator_pd",
        runs=130,
        chunk_size=65,
        band=1e-3,
        bound={"kind": "none"},
        initial=InitialSpec(kind="log_radii", radius_min=1e-2, radius_max=1e3, n_radii=13),
    )
)
