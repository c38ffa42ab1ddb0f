"""Shared test configuration: optional dependencies as central marks.

Marks (apply with ``@pytest.mark.requires_robots`` or a module's ``pytestmark``):

- ``requires_pinocchio``: Pinocchio (``pin``), the independent reference of the URDF dynamics;
- ``requires_robots``: the Panda/UR5 URDFs of ``example-robot-data``;
- ``requires_mujoco``: the ``mujoco`` module (wheel ``mujoco-core``), for the MuJoCo plant;
- ``requires_ray``: Ray, for ``timebound verify --executor ray``;
- ``requires_cc``: a C compiler on ``PATH``, for the native backend.

A test whose dependency is missing is skipped with the reason and the install command. Under CI
(the ``CI`` environment variable set, as ``.ci/run`` does), a missing dependency of the ``test``
extra (``pin``, ``example-robot-data``, ``mujoco-core``; see pyproject.toml) is an error instead: the session stops
before collecting, so a CI run can never pass with the robot tests silently skipped.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))


def _have_pinocchio() -> bool:
    return importlib.util.find_spec("pinocchio") is not None


def _have_robots() -> bool:
    from timebound.plants.urdf import example_robot_data_path

    try:
        example_robot_data_path("panda_description/urdf/panda.urdf")
        example_robot_data_path("ur_description/urdf/ur5_robot.urdf")
    except (ModuleNotFoundError, FileNotFoundError):
        return False
    return True


def _have_mujoco() -> bool:
    return importlib.util.find_spec("mujoco") is not None


def _have_ray() -> bool:
    return importlib.util.find_spec("ray") is not None


def _have_cc() -> bool:
    from timebound.sim import native

    return bool(native.native_available())


#: mark -> (availability check, what is missing, how to install it, required under CI)
OPTIONAL = {
    "requires_pinocchio": (_have_pinocchio, "pinocchio (pin)", "pip install -e '.[test]'", True),
    "requires_robots": (_have_robots, "example-robot-data (Panda/UR5 URDFs)", "pip install -e '.[robots]'", True),
    "requires_mujoco": (_have_mujoco, "mujoco (wheel mujoco-core)", "pip install -e '.[mujoco]'", True),
    "requires_ray": (_have_ray, "ray", "pip install -e '.[ray]'", False),
    "requires_cc": (_have_cc, "a C compiler (cc/gcc/clang) on PATH", "install a C toolchain", False),
}


@functools.cache
def available(mark: str) -> bool:
    """Whether the dependency behind ``mark`` is importable here (checked once per session)."""
    return OPTIONAL[mark][0]()


def in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def pytest_configure(config):
    for mark, (_, what, how, _) in OPTIONAL.items():
        config.addinivalue_line("markers", f"{mark}: needs {what} ({how}); skipped without it, an error under CI")
    if in_ci():
        missing = [f"{what} ({how})" for mark, (_, what, how, required) in OPTIONAL.items() if required and not available(mark)]
        if missing:
            raise pytest.UsageError(
                "CI is set but the test extra is incomplete, so the robot tests would be skipped: missing "
                + "; ".join(missing)
            )


def pytest_runtest_setup(item):
    for mark in item.iter_markers():
        if mark.name in OPTIONAL and not available(mark.name):
            _, what, how, required = OPTIONAL[mark.name]
            if required and in_ci():  # unreachable after pytest_configure, kept for a late CI flag
                pytest.fail(f"{item.nodeid} needs {what} ({how}), which CI must provide")
            pytest.skip(f"needs {what} ({how})")
