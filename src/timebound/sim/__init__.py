"""Closed-loop simulation: assembly, fixed-step integrators, sampled-data scan, results."""

from .closed_loop import ClosedLoop, LoopOutputs, LoopState
from .config import SimConfig
from .integrators import STEPPERS, euler_step, heun_step, rk4_step
from .result import STATUS_NAMES, BatchResult, Result
from .simulate import simulate, simulate_batch, stack_systems

__all__ = [
    "ClosedLoop",
    "LoopOutputs",
    "LoopState",
    "SimConfig",
    "STEPPERS",
    "euler_step",
    "heun_step",
    "rk4_step",
    "STATUS_NAMES",
    "BatchResult",
    "Result",
    "simulate",
    "simulate_batch",
    "stack_systems",
]
