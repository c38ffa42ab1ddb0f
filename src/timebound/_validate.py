"""Construction-time checks of physical parameters.

Blocks call :func:`check_fields` from their equinox ``__check_init__``: masses, lengths
and inertias must be positive, every parameter finite, and a violation is a ``ValueError``
naming the class, the field, the value and the rule (``TwoLinkArm.m1=-1.0: must be a
finite number > 0``). Values that are JAX tracers (a block built inside ``jit`` or
``vmap``) are not checked: only concrete values can be, and a block traced from concrete
values was checked when those were built.
"""

from __future__ import annotations

import numbers

import jax
import numpy as np

RULES = {
    "finite": ("a finite number", lambda a: np.isfinite(a)),
    "positive": ("a finite number > 0", lambda a: np.isfinite(a) & (a > 0)),
    "nonnegative": ("a finite number >= 0", lambda a: np.isfinite(a) & (a >= 0)),
    "not_nan": ("a number (not NaN; +-inf allowed)", lambda a: ~np.isnan(a)),
}


def is_concrete(value) -> bool:
    """False if any leaf of ``value`` is a JAX tracer."""
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(value))


def _shown(value):
    arr = np.asarray(value)
    return arr.item() if arr.ndim == 0 else arr.tolist()


def check_value(owner: str, field: str, value, rule: str) -> None:
    """Raise ``ValueError`` unless every entry of ``value`` satisfies ``rule`` (a key of
    :data:`RULES`); a traced value passes unchecked."""
    if value is None or not is_concrete(value):
        return
    text, ok = RULES[rule]
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}.{field}={value!r}: must be {text}") from None
    if not bool(np.all(ok(arr))):
        raise ValueError(f"{owner}.{field}={_shown(arr)!r}: must be {text}" + ("" if arr.ndim == 0 else " (every entry)"))


def check_fields(obj, rules: dict[str, str]) -> None:
    """:func:`check_value` for each ``field: rule`` of ``rules`` on ``obj``'s attributes."""
    owner = type(obj).__name__
    for field, rule in rules.items():
        check_value(owner, field, getattr(obj, field), rule)


def check_int(owner: str, field: str, value, minimum: int = 1) -> None:
    """Raise ``ValueError`` unless ``value`` is an integer (Python or NumPy, not bool, not a
    float such as 2.5 or 2.0) ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise ValueError(f"{owner}.{field}={value!r}: must be an integer >= {minimum}")
    if value < minimum:
        raise ValueError(f"{owner}.{field}={value!r}: must be an integer >= {minimum}")
