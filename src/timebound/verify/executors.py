"""Pluggable executors: where the chunks of a campaign are computed.

An executor maps ``campaign.run_chunk`` over chunk indices and yields ``(chunk, table)``
as chunks finish (in any order); the driver (:func:`timebound.verify.run_verify`) writes
each table atomically as it arrives, so an interrupted campaign loses at most the chunks
in flight.

* :class:`InProcessExecutor` (default): one chunk after the other in this process (each
  chunk is already a vmapped batch that uses every core XLA gives it).
* :class:`RayExecutor`: one Ray task per chunk (optional extra ``timebound[ray]``), for
  users who outgrow one machine. Workers rebuild the campaign from its spec when it came
  from a scenario file, otherwise they receive the pickled campaign.
"""

from __future__ import annotations

import abc
from collections.abc import Iterable, Iterator

import pandas as pd

__all__ = ["AbstractExecutor", "InProcessExecutor", "RayExecutor"]


class AbstractExecutor(abc.ABC):
    @abc.abstractmethod
    def map_chunks(self, campaign, chunks: Iterable[int]) -> Iterator[tuple[int, pd.DataFrame]]:
        """Yield ``(chunk, campaign.run_chunk(chunk))`` for every chunk, as they finish."""

    def close(self) -> None:  # noqa: B027 (optional hook)
        """Release resources (default: nothing)."""


class InProcessExecutor(AbstractExecutor):
    """Compute chunks sequentially in this process."""

    def map_chunks(self, campaign, chunks):
        for c in chunks:
            yield c, campaign.run_chunk(c)


def _ray_chunk(payload, chunk: int):
    from .campaign import Campaign
    from .spec import VerifySpec

    kind, data = payload
    if kind == "spec":
        campaign = Campaign.from_spec(VerifySpec.model_validate(data))
    else:
        campaign = data
    return chunk, campaign.run_chunk(chunk)


def start_ray(address: str | None, num_cpus: int | None, user: str):
    """``(ray, started)``: the imported ``ray`` module, connected to the cluster at ``address``
    (or to a running one ``ray.init`` finds), else to a local instance with ``num_cpus``
    workers that this call started (``started`` is then true, and the caller shuts it down).
    ``user`` names the caller in the error raised when Ray is not installed."""
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(f"{user} needs the optional dependency 'ray' (pip install 'timebound[ray]')") from exc
    if ray.is_initialized():
        return ray, False
    kwargs = {"include_dashboard": False, "log_to_driver": False}
    if address is not None:
        kwargs["address"] = address
    elif num_cpus is not None:
        kwargs["num_cpus"] = num_cpus
    ray.init(**kwargs)
    return ray, True


class RayExecutor(AbstractExecutor):
    """One Ray task per chunk.

    ``address=None`` connects to a running cluster if ``ray.init`` finds one, else starts a
    local instance (``num_cpus`` workers). ``max_in_flight`` bounds the number of submitted
    tasks, so tables arrive (and are written) steadily.
    """

    def __init__(self, address: str | None = None, *, num_cpus: int | None = None, max_in_flight: int | None = None):
        self._ray, self._started = start_ray(address, num_cpus, "RayExecutor")
        ray = self._ray
        self.max_in_flight = max_in_flight or max(1, int(ray.available_resources().get("CPU", 1)))
        self._task = ray.remote(_ray_chunk)

    def map_chunks(self, campaign, chunks):
        ray = self._ray
        if getattr(campaign, "from_scenario", False):
            payload = ("spec", campaign.spec.model_dump(mode="json"))
        else:
            payload = ("campaign", campaign)
        ref = ray.put(payload)
        pending = list(chunks)
        in_flight = []
        while pending or in_flight:
            while pending and len(in_flight) < self.max_in_flight:
                in_flight.append(self._task.remote(ref, pending.pop(0)))
            done, in_flight = ray.wait(in_flight, num_returns=1)
            for obj in done:
                yield ray.get(obj)

    def close(self) -> None:
        if self._started:
            self._ray.shutdown()
            self._started = False
