"""Plants: the protocol, generic manipulators and the papers' parameter sets."""

from .base import AbstractPlant, ParameterSwitch
from .manipulator import AbstractManipulator, JointFriction, Manipulator, christoffel_coriolis
from .integrator_chain import IntegratorChain
from .auv import AUVDepthPlane
from .two_link import TwoLinkArm, feng_yu_man_arm, point_mass_arm, vertical_arm
from .linear_motor import LinearMotor, pmlm_stage  # ptsmc2025
from .urdf import UrdfManipulator, panda, ur5

__all__ = [
    "AbstractPlant",
    "ParameterSwitch",
    "AbstractManipulator",
    "JointFriction",
    "Manipulator",
    "christoffel_coriolis",
    "IntegratorChain",
    "TwoLinkArm",
    "feng_yu_man_arm",
    "point_mass_arm",
    "vertical_arm",
    "AUVDepthPlane",
    "LinearMotor",
    "pmlm_stage",
    "UrdfManipulator",
    "panda",
    "ur5",
]
