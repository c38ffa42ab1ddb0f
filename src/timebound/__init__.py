"""timebound: robust tracking control with settling-time guarantees.

Importing the package switches JAX to float64.
"""

from . import _config  # noqa: F401  (must come first: float64)

__version__ = "0.1.0"

from . import actuators, controllers, math, metrics, observers, plants, sensors, signals  # noqa: E402
from .actuators import ActuatorFault, DeadZone, IdealActuator, Saturation  # noqa: E402
from .controllers import AbstractController, ComputedTorquePD, PD  # noqa: E402
from .observers import AbstractObserver  # noqa: E402
from .plants import AbstractManipulator, AbstractPlant, Manipulator, TwoLinkArm  # noqa: E402
from .sim import BatchResult, ClosedLoop, Result, SimConfig, simulate, simulate_batch, stack_systems  # noqa: E402

__all__ = [
    "__version__",
    "actuators",
    "controllers",
    "math",
    "metrics",
    "observers",
    "plants",
    "sensors",
    "signals",
    "ActuatorFault",
    "DeadZone",
    "IdealActuator",
    "Saturation",
    "AbstractController",
    "ComputedTorquePD",
    "PD",
    "AbstractObserver",
    "AbstractManipulator",
    "AbstractPlant",
    "Manipulator",
    "TwoLinkArm",
    "BatchResult",
    "ClosedLoop",
    "Result",
    "SimConfig",
    "simulate",
    "simulate_batch",
    "stack_systems",
]
