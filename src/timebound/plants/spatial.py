"""Spatial (6-D) vector algebra for rigid-body dynamics, after Featherstone (2008).

R. Featherstone, *Rigid Body Dynamics Algorithms*, Springer 2008 (RBDA). Conventions
(RBDA Ch. 2): a spatial motion vector is ``[angular; linear]`` in Plücker coordinates,
a spatial force is ``[moment; force]``. ``X`` below is always a *motion* transform from
a parent frame A to a child frame B; the matching force transform is ``X^{-T}`` and the
dual transform used in backward passes is ``X^T`` (RBDA eq. 2.25).

Everything here is a pure ``jax.numpy`` function on float64 arrays, so it composes with
``jit``, ``vmap`` and ``grad``.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float


def skew(v: Float[Array, " 3"]) -> Float[Array, "3 3"]:
    """Cross-product matrix ``[v]x`` with ``[v]x w = v x w``."""
    z = jnp.zeros((), dtype=v.dtype)
    return jnp.array([[z, -v[2], v[1]], [v[2], z, -v[0]], [-v[1], v[0], z]])


def rotation_rpy(rpy: Float[Array, " 3"]) -> Float[Array, "3 3"]:
    """URDF fixed-axis roll-pitch-yaw: ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (URDF spec, ``<origin>``)."""
    r, p, y = rpy[0], rpy[1], rpy[2]
    cr, sr, cp, sp, cy, sy = jnp.cos(r), jnp.sin(r), jnp.cos(p), jnp.sin(p), jnp.cos(y), jnp.sin(y)
    return jnp.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rotation_axis_angle(axis: Float[Array, " 3"], angle: Float[Array, ""]) -> Float[Array, "3 3"]:
    """Rodrigues' formula ``R = I + sin(a) [k]x + (1 - cos(a)) [k]x^2`` for a unit axis ``k``."""
    k = skew(axis)
    return jnp.eye(3) + jnp.sin(angle) * k + (1.0 - jnp.cos(angle)) * (k @ k)


def plucker(rotation: Float[Array, "3 3"], translation: Float[Array, " 3"]) -> Float[Array, "6 6"]:
    """Motion transform from frame A to frame B, where B has pose ``(E^T, p)`` in A.

    ``rotation`` is the orientation of B in A (``x_A = rotation x_B + translation``), so
    ``E = rotation^T`` and ``X = [[E, 0], [-E [p]x, E]]`` (RBDA eq. 2.24).
    """
    e = rotation.T
    top = jnp.concatenate([e, jnp.zeros((3, 3))], axis=1)
    bottom = jnp.concatenate([-e @ skew(translation), e], axis=1)
    return jnp.concatenate([top, bottom], axis=0)


def cross_motion(v: Float[Array, " 6"]) -> Float[Array, "6 6"]:
    """Spatial cross product for motion vectors ``v x`` (RBDA eq. 2.31)."""
    w, u = skew(v[:3]), skew(v[3:])
    z = jnp.zeros((3, 3))
    return jnp.concatenate([jnp.concatenate([w, z], 1), jnp.concatenate([u, w], 1)], 0)


def cross_force(v: Float[Array, " 6"]) -> Float[Array, "6 6"]:
    """Spatial cross product for force vectors ``v x* = -(v x)^T`` (RBDA eq. 2.32)."""
    return -cross_motion(v).T


def spatial_inertia(
    mass: Float[Array, ""], com: Float[Array, " 3"], inertia_com: Float[Array, "3 3"]
) -> Float[Array, "6 6"]:
    """Spatial inertia about a frame's origin of a body with centre of mass ``com`` (RBDA eq. 2.63).

    ``[[I_c + m [c]x [c]x^T, m [c]x], [m [c]x^T, m 1]]`` with ``I_c`` the rotational inertia
    about the centre of mass, in the frame's axes.
    """
    c = skew(com)
    top = jnp.concatenate([inertia_com + mass * c @ c.T, mass * c], axis=1)
    bottom = jnp.concatenate([mass * c.T, mass * jnp.eye(3)], axis=1)
    return jnp.concatenate([top, bottom], axis=0)


def inertia_parameters(spatial: Float[Array, "6 6"]) -> tuple[Array, Array, Array]:
    """Inverse of :func:`spatial_inertia`: ``(mass, com, inertia_com)``; a massless body gives ``com = 0``.

    Uses ``m [c]x`` = the upper-right block, so ``c`` is read off its off-diagonal entries.
    """
    mass = spatial[3, 3]
    mc_skew = spatial[:3, 3:]
    mc = jnp.array([mc_skew[2, 1], mc_skew[0, 2], mc_skew[1, 0]])
    safe = jnp.where(mass > 0, mass, 1.0)
    com = jnp.where(mass > 0, mc / safe, 0.0)
    c = skew(com)
    inertia_com = spatial[:3, :3] - mass * c @ c.T
    return mass, com, inertia_com


def transform_inertia(
    rotation: Float[Array, "3 3"], translation: Float[Array, " 3"], spatial: Float[Array, "6 6"]
) -> Float[Array, "6 6"]:
    """Spatial inertia ``spatial`` given in frame B, expressed in frame A (B has pose ``(rotation, translation)`` in A).

    ``I_A = X^T I_B X`` with ``X`` the motion transform A -> B (RBDA eq. 2.66).
    """
    x = plucker(rotation, translation)
    return x.T @ spatial @ x
