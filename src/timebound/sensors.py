"""Measurement blocks ``y = s(t, x)``."""

from __future__ import annotations

import abc

import equinox as eqx
from jaxtyping import Array, Float

from ._validate import TypedFields
from .signals import AbstractDisturbance

__all__ = ["AbstractSensor", "FullState", "NoisySensor"]


class AbstractSensor(TypedFields, eqx.Module):
    @abc.abstractmethod
    def __call__(self, t: Float[Array, ""], x: Float[Array, " nx"]) -> Float[Array, " ny"]: ...


class FullState(AbstractSensor):
    def __call__(self, t, x):
        return x


class NoisySensor(AbstractSensor):
    """Full state plus additive noise ``noise(t, x)`` (e.g. :class:`~timebound.signals.BandLimitedNoise`)."""

    noise: AbstractDisturbance

    def __call__(self, t, x):
        return x + self.noise(t, x)
