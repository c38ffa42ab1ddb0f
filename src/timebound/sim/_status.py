"""The run statuses: one enumeration for the tick (which produces them as integer codes),
the results (which show them as strings) and every consumer."""

from __future__ import annotations

import enum

__all__ = ["Status", "STATUS_NAMES"]


class Status(enum.IntEnum):
    """Why a run stopped, or ``OK`` if it reached the final time. A run's status is set once,
    at the first tick where a rule fires; from then on its state is frozen and its saved
    signals are NaN (``t_fail`` says when).

    * ``OK`` (``"ok"``): the run reached ``t1`` with a finite state inside every block's
      domain and within the divergence rule.
    * ``NON_FINITE`` (``"non_finite"``): a NaN or an infinity appeared in the state of the
      plant, the observer or the controller.
    * ``DIVERGED`` (``"diverged"``): the plant left the divergence bound of
      :class:`~timebound.sim.SimConfig`: ``max|x| > divergence_threshold``, or its tracked
      output ``p = plant.position(x)`` has ``max|p| > divergence_factor * (max|x0| +
      max|r(t)| + 1)`` (``r`` the reference).
    * ``LEFT_DOMAIN`` (``"left_domain"``): a block's declared admissible set was left
      (``in_domain`` of the controller or observer returned false at a tick), e.g. a
      barrier-function law with ``|s| >= k_b``.
    """

    OK = 0
    NON_FINITE = 1
    DIVERGED = 2
    LEFT_DOMAIN = 3

    @property
    def label(self) -> str:
        """The string stored in results and tables (``"ok"``, ``"non_finite"``, ...)."""
        return self.name.lower()

    @classmethod
    def from_label(cls, label: str) -> Status:
        for s in cls:
            if s.label == label:
                return s
        raise ValueError(f"status={label!r}: must be one of {STATUS_NAMES}")


STATUS_NAMES: tuple[str, ...] = tuple(s.label for s in Status)
