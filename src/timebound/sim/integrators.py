"""The fixed-step integrators of the simulator (defined in the core, :mod:`timebound._integrators`,
so that blocks that integrate offline, such as the fixed-time differentiator, need not import
the simulator)."""

from .._integrators import STEPPERS, Solver, euler_step, heun_step, rk4_step

__all__ = ["STEPPERS", "Solver", "euler_step", "heun_step", "rk4_step"]
