"""Closed-loop simulation: assembly, fixed-step integrators, sampled-data scan, results."""

from ._cache import ProgramCache, program_cache, use_program_cache
from ._leaves import TracedFloatError, dynamic_floats, float_leaf_paths
from .memory import OutputTooLarge, recorded_signals
from ._status import STATUS_NAMES, Status
from .closed_loop import ClosedLoop, LoopOutputs, LoopShapeError, LoopState
from .config import SimConfig
from .integrators import STEPPERS, euler_step, heun_step, rk4_step
from .result import BatchResult, Result
from .simulate import BACKENDS, run_raw, simulate, simulate_batch, stack_systems
from ._many import RunItem, simulate_many, structure_key

__all__ = [
    "BACKENDS",
    "ClosedLoop",
    "ProgramCache",
    "program_cache",
    "use_program_cache",
    "LoopOutputs",
    "LoopShapeError",
    "LoopState",
    "TracedFloatError",
    "OutputTooLarge",
    "recorded_signals",
    "SimConfig",
    "STEPPERS",
    "euler_step",
    "heun_step",
    "rk4_step",
    "STATUS_NAMES",
    "Status",
    "BatchResult",
    "Result",
    "simulate",
    "simulate_batch",
    "stack_systems",
    "run_raw",
    "dynamic_floats",
    "float_leaf_paths",
    "RunItem",
    "simulate_many",
    "structure_key",
]
