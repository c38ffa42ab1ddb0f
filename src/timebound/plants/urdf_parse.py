"""URDF reading with the standard library (``xml.etree``) into a rigid-body kinematic tree.

Reads the URDF elements that define rigid-body dynamics (ROS URDF specification,
``<link><inertial>`` and ``<joint>`` with ``<origin>``, ``<axis>``, ``<limit>``,
``<dynamics>``, ``<mimic>``) and ignores the rest (visuals, collisions, transmissions,
Gazebo tags). Fixed and locked joints are merged: every link rigidly attached to a
moving body adds its spatial inertia to that body (RBDA eq. 2.66), exactly what
Pinocchio's ``buildReducedModel`` does for locked joints.

Extension (not in the URDF specification, ignored by other URDF readers): a joint may
carry ``<timebound:armature value="J"/>`` (namespace ``urn:timebound:urdf``), a rotor
inertia reflected to the joint that adds ``J`` to ``M_ii`` only. URDF has no element for
it; Pinocchio calls the same quantity ``Model.armature`` and MuJoCo ``joint/armature``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping

import numpy as np

ARMATURE_NAMESPACE = "urn:timebound:urdf"
MOVING_TYPES = ("revolute", "continuous", "prismatic")
SUPPORTED_TYPES = (*MOVING_TYPES, "fixed")


def _rpy(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _floats(text: str | None, n: int, where: str, default: tuple[float, ...]) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=float)
    parts = text.split()
    if len(parts) != n:
        raise ValueError(f"{where}={text!r}: must be {n} numbers separated by spaces")
    try:
        return np.array([float(p) for p in parts])
    except ValueError as exc:
        raise ValueError(f"{where}={text!r}: not a list of numbers") from exc


def _attr_float(el: ET.Element | None, name: str, where: str, default: float | None) -> float | None:
    if el is None or el.get(name) is None:
        return default
    try:
        return float(el.get(name))
    except ValueError as exc:
        raise ValueError(f"{where}.{name}={el.get(name)!r}: not a number") from exc


@dataclasses.dataclass(frozen=True)
class Pose:
    """``x_parent = rotation @ x_child + translation``."""

    rotation: np.ndarray
    translation: np.ndarray

    @staticmethod
    def identity() -> Pose:
        return Pose(np.eye(3), np.zeros(3))

    @staticmethod
    def from_origin(el: ET.Element | None, where: str) -> Pose:
        if el is None:
            return Pose.identity()
        xyz = _floats(el.get("xyz"), 3, f"{where}.origin.xyz", (0.0, 0.0, 0.0))
        rpy = _floats(el.get("rpy"), 3, f"{where}.origin.rpy", (0.0, 0.0, 0.0))
        return Pose(_rpy(rpy), xyz)

    def compose(self, other: Pose) -> Pose:
        """Pose of frame C in A from ``self`` (B in A) and ``other`` (C in B)."""
        return Pose(self.rotation @ other.rotation, self.translation + self.rotation @ other.translation)


@dataclasses.dataclass(frozen=True)
class LinkInertial:
    """URDF ``<inertial>``: mass, centre of mass and inertia about it, in the link frame."""

    mass: float
    com: np.ndarray
    inertia_com: np.ndarray

    def spatial(self) -> np.ndarray:
        c = _skew(self.com)
        return np.block(
            [[self.inertia_com + self.mass * c @ c.T, self.mass * c], [self.mass * c.T, self.mass * np.eye(3)]]
        )


@dataclasses.dataclass(frozen=True)
class UrdfJoint:
    name: str
    type: str
    parent: str
    child: str
    origin: Pose
    axis: np.ndarray
    lower: float
    upper: float
    effort: float
    velocity: float
    damping: float
    friction: float
    armature: float
    mimic: str | None


@dataclasses.dataclass(frozen=True)
class UrdfRobot:
    """The dynamics-relevant content of one URDF file."""

    name: str
    links: dict[str, LinkInertial]
    joints: tuple[UrdfJoint, ...]

    @property
    def root(self) -> str:
        children = {j.child for j in self.joints}
        roots = [name for name in self.links if name not in children]
        if len(roots) != 1:
            raise ValueError(f"URDF robot {self.name!r}: expected exactly one root link, found {roots}")
        return roots[0]


def _parse_inertial(link: ET.Element) -> LinkInertial:
    name = link.get("name")
    el = link.find("inertial")
    if el is None:
        return LinkInertial(0.0, np.zeros(3), np.zeros((3, 3)))
    where = f"link[{name!r}].inertial"
    origin = Pose.from_origin(el.find("origin"), where)
    mass = _attr_float(el.find("mass"), "value", f"{where}.mass", 0.0)
    if mass < 0:
        raise ValueError(f"{where}.mass={mass!r}: must be >= 0")
    ie = el.find("inertia")
    vals = {k: _attr_float(ie, k, f"{where}.inertia", 0.0) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    inertia = np.array(
        [
            [vals["ixx"], vals["ixy"], vals["ixz"]],
            [vals["ixy"], vals["iyy"], vals["iyz"]],
            [vals["ixz"], vals["iyz"], vals["izz"]],
        ]
    )
    # <inertial><origin> places the centre of mass and rotates the inertia axes.
    r = origin.rotation
    return LinkInertial(mass, origin.translation, r @ inertia @ r.T)


def _parse_joint(el: ET.Element) -> UrdfJoint:
    name = el.get("name")
    jtype = el.get("type")
    where = f"joint[{name!r}]"
    if jtype not in SUPPORTED_TYPES:
        raise ValueError(f"{where}.type={jtype!r}: must be one of {SUPPORTED_TYPES} (fixed-base serial trees)")
    parent, child = el.find("parent"), el.find("child")
    if parent is None or child is None:
        raise ValueError(f"{where}: needs <parent link=...> and <child link=...>")
    axis = _floats(el.find("axis").get("xyz") if el.find("axis") is not None else None, 3, f"{where}.axis.xyz", (1.0, 0.0, 0.0))
    if jtype in MOVING_TYPES:
        norm = float(np.linalg.norm(axis))
        if norm == 0.0:
            raise ValueError(f"{where}.axis.xyz={axis.tolist()}: must be non-zero")
        axis = axis / norm
    lim = el.find("limit")
    inf = math.inf
    lower = _attr_float(lim, "lower", f"{where}.limit", -inf)
    upper = _attr_float(lim, "upper", f"{where}.limit", inf)
    if jtype == "continuous":
        lower, upper = -inf, inf
    dyn = el.find("dynamics")
    arm = el.find(f"{{{ARMATURE_NAMESPACE}}}armature")
    armature = _attr_float(arm, "value", f"{where}.armature", 0.0)
    if armature < 0:
        raise ValueError(f"{where}.armature={armature!r}: must be >= 0")
    mimic = el.find("mimic")
    return UrdfJoint(
        name=name,
        type=jtype,
        parent=parent.get("link"),
        child=child.get("link"),
        origin=Pose.from_origin(el.find("origin"), where),
        axis=axis,
        lower=lower,
        upper=upper,
        effort=_attr_float(lim, "effort", f"{where}.limit", inf),
        velocity=_attr_float(lim, "velocity", f"{where}.limit", inf),
        damping=_attr_float(dyn, "damping", f"{where}.dynamics", 0.0),
        friction=_attr_float(dyn, "friction", f"{where}.dynamics", 0.0),
        armature=armature,
        mimic=None if mimic is None else mimic.get("joint"),
    )


def read_urdf(source: str | os.PathLike) -> UrdfRobot:
    """Parse a URDF file path, or a URDF document given as a string starting with ``<``."""
    text = os.fspath(source)
    if text.lstrip().startswith("<"):
        root = ET.fromstring(text)
    else:
        if not os.path.isfile(text):
            raise FileNotFoundError(f"urdf={text!r}: no such file")
        root = ET.parse(text).getroot()
    if root.tag != "robot":
        raise ValueError(f"URDF root element is <{root.tag}>: must be <robot>")
    links = {}
    for el in root.findall("link"):  # direct children only (<transmission> has <joint> too)
        links[el.get("name")] = _parse_inertial(el)
    joints = tuple(_parse_joint(el) for el in root.findall("joint"))
    for j in joints:
        for end in (j.parent, j.child):
            if end not in links:
                raise ValueError(f"joint[{j.name!r}] refers to link {end!r}, which the URDF does not define")
    return UrdfRobot(name=root.get("name", ""), links=links, joints=joints)


@dataclasses.dataclass(frozen=True)
class KinematicTree:
    """Moving bodies in topological order (parents first), after merging fixed and locked joints.

    Body ``i`` is the child link of moving joint ``i``; ``parents[i]`` is ``-1`` for the
    fixed base. ``tree[i]`` is the pose of joint ``i``'s frame (at ``q_i = 0``) in the
    parent body's frame; ``spatial[i]`` the merged spatial inertia in body ``i``'s frame.
    ``frames`` maps every URDF link to ``(body, pose in that body)``, body ``-1`` = base.
    """

    robot: str
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    parents: tuple[int, ...]
    tree: tuple[Pose, ...]
    axes: tuple[np.ndarray, ...]
    spatial: tuple[np.ndarray, ...]
    joints: tuple[UrdfJoint, ...]
    frames: dict[str, tuple[int, Pose]]


def kinematic_tree(robot: UrdfRobot, locked_joints: Mapping[str, float] | None = None) -> KinematicTree:
    """Merge fixed joints and the ``locked_joints`` (name -> position) into their parent bodies."""
    locked = dict(locked_joints or {})
    by_name = {j.name: j for j in robot.joints}
    for name in locked:
        if name not in by_name:
            raise ValueError(f"locked_joints: {name!r} is not a joint of URDF robot {robot.name!r}")
        if by_name[name].type not in MOVING_TYPES:
            raise ValueError(f"locked_joints: {name!r} is a {by_name[name].type} joint, only moving joints lock")
    children: dict[str, list[UrdfJoint]] = {}
    for j in robot.joints:
        children.setdefault(j.parent, []).append(j)

    names, types, parents, tree, axes, spatial, kept = [], [], [], [], [], [], []
    frames: dict[str, tuple[int, Pose]] = {}
    base_spatial = np.zeros((6, 6))
    stack = [(robot.root, -1, Pose.identity())]  # (link, body, pose of link in body)
    while stack:
        link, body, pose = stack.pop(0)
        frames[link] = (body, pose)
        inertial = robot.links[link]
        s_link = inertial.spatial()
        x = _motion_transform(pose)
        s_body = x.T @ s_link @ x
        if body >= 0:
            spatial[body] = spatial[body] + s_body
        else:
            base_spatial = base_spatial + s_body
        for j in children.get(link, []):
            if j.type == "fixed" or j.name in locked:
                if j.type != "fixed":
                    q = locked[j.name]
                    motion = (
                        Pose(np.eye(3), j.axis * q) if j.type == "prismatic" else Pose(_axis_angle(j.axis, q), np.zeros(3))
                    )
                    child_pose = pose.compose(j.origin).compose(motion)
                else:
                    child_pose = pose.compose(j.origin)
                stack.insert(0, (j.child, body, child_pose))
            else:
                if j.mimic is not None:
                    raise ValueError(
                        f"joint[{j.name!r}] mimics {j.mimic!r}: mimic joints are not supported; lock it with locked_joints"
                    )
                names.append(j.name)
                types.append("prismatic" if j.type == "prismatic" else "revolute")
                parents.append(body)
                tree.append(pose.compose(j.origin))
                axes.append(j.axis)
                spatial.append(np.zeros((6, 6)))
                kept.append(j)
                stack.append((j.child, len(names) - 1, Pose.identity()))
    if not names:
        raise ValueError(f"URDF robot {robot.name!r}: no moving joint left (all fixed or locked)")
    # Breadth-first insertion above guarantees parents[i] < i.
    return KinematicTree(
        robot=robot.name,
        joint_names=tuple(names),
        joint_types=tuple(types),
        parents=tuple(parents),
        tree=tuple(tree),
        axes=tuple(axes),
        spatial=tuple(spatial),
        joints=tuple(kept),
        frames=frames,
    )


def _motion_transform(pose: Pose) -> np.ndarray:
    """Plücker motion transform parent -> child for a child with ``pose`` in the parent (RBDA eq. 2.24)."""
    e = pose.rotation.T
    return np.block([[e, np.zeros((3, 3))], [-e @ _skew(pose.translation), e]])
