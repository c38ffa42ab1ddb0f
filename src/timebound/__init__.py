"""timebound: robust tracking control with settling-time guarantees.

Importing the package switches JAX to float64. The flat namespace holds the everyday
names; the subpackages ``actuators``, ``controllers``, ``disturbances``, ``math``, ``metrics``,
``observers``, ``plants``, ``sensors``, ``signals``, ``sim`` and ``scenarios`` (scenario files
and the block catalogue: ``timebound.scenarios.register_block``) are attributes too.
``timebound.verify``, ``timebound.report`` and ``timebound.papers`` are imported on demand.
Nothing inside the package imports this module (tests/test_import_graph.py).
"""

from . import _config  # noqa: F401  (must come first: float64)

from ._version import __version__  # noqa: E402
from . import actuators, controllers, disturbances, math, metrics, observers, plants, sensors, signals  # noqa: E402
from . import scenarios, sim  # noqa: E402
from .actuators import ActuatorFault, DeadZone, IdealActuator, Saturation  # noqa: E402
from .controllers import AbstractController, ComputedTorquePD, PD  # noqa: E402
from .observers import AbstractObserver  # noqa: E402
from .plants import AbstractManipulator, AbstractPlant, Manipulator, TwoLinkArm  # noqa: E402
from .sim import BatchResult, ClosedLoop, Result, SimConfig, simulate, simulate_batch, stack_systems  # noqa: E402

__all__ = [
    "__version__",
    "actuators",
    "controllers",
    "disturbances",
    "math",
    "metrics",
    "observers",
    "plants",
    "sensors",
    "signals",
    "scenarios",
    "sim",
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
