"""Spatial inertia of a rigid body (Featherstone, *Rigid Body Dynamics Algorithms*, Springer
2008, RBDA eq. 2.63) and its inverse: the construction-time algebra of
:class:`~timebound.plants.urdf.UrdfManipulator`, whose recursions (RNEA, CRBA) carry their own
spatial products, written for the C translator (static masks, no gathers). Conventions (RBDA
Ch. 2): a spatial motion vector is ``[angular; linear]``, a spatial force ``[moment; force]``.
Pure ``jax.numpy`` functions on float64 arrays (``jit``, ``vmap`` and ``grad`` compose).
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float


def skew(v: Float[Array, " 3"]) -> Float[Array, "3 3"]:
    """Cross-product matrix ``[v]x`` with ``[v]x w = v x w``."""
    z = jnp.zeros((), dtype=v.dtype)
    return jnp.array([[z, -v[2], v[1]], [v[2], z, -v[0]], [-v[1], v[0], z]])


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
