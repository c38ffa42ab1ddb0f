"""Results: named signals with units, xarray/NetCDF export (atomic), plots."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write
from ._status import STATUS_NAMES, Status  # noqa: F401 - STATUS_NAMES re-exported

_DEFAULT_UNITS = {"time": "s", "e": "", "ref": "", "u": "", "u_applied": "", "d": "", "d_hat": ""}


def _version() -> str:
    from .._version import __version__

    return __version__


def _units_for(system) -> dict[str, str]:
    units = dict(_DEFAULT_UNITS)
    plant_units = system.plant.units()
    units.update(plant_units)
    pos_unit = next(iter(plant_units.values()), "")
    units["e"] = units["ref"] = pos_unit
    units["u_applied"] = units.get("u", "")
    units["d_hat"] = units.get("d", "")
    return units


class Result:
    """One simulation run.

    ``time`` has shape ``(T,)``; ``signals[name]`` has shape ``(T, ...)``. ``status`` is the
    label of a :class:`~timebound.sim.Status` (``"ok"``, ``"non_finite"``, ``"diverged"``
    or ``"left_domain"``; signals are NaN after a failure, and ``t_fail`` says when).
    ``u_peak`` is the exact peak ``|u|`` over every tick (up to the failure), and
    ``settling_online[b]`` the settling time in ``config.bands[b]`` at tick resolution,
    whatever the saving decimation; NaN for a failed run (it never counts as settled).
    """

    def __init__(
        self,
        time: np.ndarray,
        signals: dict[str, np.ndarray],
        units: dict[str, str],
        status: str = "ok",
        *,
        t_fail: float = float("inf"),
        u_peak: np.ndarray | None = None,
        settling_online: np.ndarray | None = None,
        attrs: dict[str, Any] | None = None,
        name: str = "run",
    ):
        self.time = np.asarray(time)
        self.signals = {k: np.asarray(v) for k, v in signals.items()}
        self.units = dict(units)
        self.status = status
        self.t_fail = float(t_fail)
        self.u_peak = None if u_peak is None else np.asarray(u_peak)
        self.settling_online = None if settling_online is None else np.asarray(settling_online)
        self.attrs = dict(attrs or {})
        self.name = name

    @classmethod
    def from_raw(cls, raw: dict, system, config, *, seed=None, name="run") -> Result:
        attrs = {
            "config": json.dumps(config.to_dict()),
            "mode": config.mode,
            "solver": config.solver,
            "timebound_version": _version(),
            "seed": -1 if seed is None else int(seed),
        }
        return cls(
            raw["time"],
            raw["signals"],
            _units_for(system),
            Status(int(raw["status"])).label,
            t_fail=float(raw["t_fail"]),
            u_peak=raw["u_peak"],
            settling_online=raw["settling_online"],
            attrs=attrs,
            name=name,
        )

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal {name!r}; available: {sorted(self.signals)}") from None

    def __repr__(self) -> str:
        return f"Result({self.name!r}, status={self.status!r}, T={self.time.size}, signals={sorted(self.signals)})"

    @property
    def ok(self) -> bool:
        return self.status == Status.OK.label

    def window(self, t_start: float = -np.inf, t_end: float = np.inf) -> Result:
        m = (self.time >= t_start) & (self.time <= t_end)
        return Result(
            self.time[m],
            {k: v[m] for k, v in self.signals.items()},
            self.units,
            self.status,
            t_fail=self.t_fail,
            attrs=self.attrs,
            name=self.name,
        )

    def to_xarray(self):
        import xarray as xr

        data_vars = {}
        for key, value in self.signals.items():
            dims = ("time",) + tuple(f"{key}_dim{i}" for i in range(value.ndim - 1))
            data_vars[key] = xr.Variable(dims, value, attrs={"units": self.units.get(key, "")})
        attrs = dict(self.attrs)
        attrs.update({"status": self.status, "t_fail": self.t_fail, "name": self.name})
        if self.u_peak is not None:
            attrs["u_peak"] = self.u_peak.tolist()
        if self.settling_online is not None:
            # inf (never settled) as -1, NaN (a failed run) as NaN
            attrs["settling_online"] = json.dumps(np.where(np.isinf(self.settling_online), -1.0, self.settling_online).tolist())
        attrs = {k: (json.dumps(v) if isinstance(v, (list, dict)) else v) for k, v in attrs.items()}
        return xr.Dataset(data_vars, coords={"time": ("time", self.time, {"units": "s"})}, attrs=attrs)

    @classmethod
    def from_xarray(cls, ds) -> Result:
        attrs = dict(ds.attrs)
        status = attrs.pop("status", "ok")
        t_fail = float(attrs.pop("t_fail", np.inf))
        name = attrs.pop("name", "run")
        u_peak = attrs.pop("u_peak", None)
        u_peak = None if u_peak is None else np.asarray(json.loads(u_peak) if isinstance(u_peak, str) else u_peak)
        so = attrs.pop("settling_online", None)
        if so is not None:
            so = np.asarray(json.loads(so), dtype=float)
            so = np.where(so < 0, np.inf, so)
        signals = {k: ds[k].values for k in ds.data_vars}
        units = {k: ds[k].attrs.get("units", "") for k in ds.data_vars}
        return cls(ds["time"].values, signals, units, status, t_fail=t_fail, u_peak=u_peak, settling_online=so, attrs=attrs, name=name)

    def save(self, path) -> Path:
        """Write NetCDF (h5netcdf) atomically: a reader never sees a partial file."""
        ds = self.to_xarray()
        return atomic_write(Path(path), lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf"))

    @classmethod
    def load(cls, path) -> Result:
        import xarray as xr

        with xr.open_dataset(path, engine="h5netcdf") as ds:
            return cls.from_xarray(ds.load())

    def plot(self, signals=("e", "u"), *, axes=None, title: str | None = None):
        """Plot named signals against time, one subplot per signal; returns the figure."""
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        signals = [signals] if isinstance(signals, str) else list(signals)
        if axes is None:
            fig, axes = plt.subplots(len(signals), 1, sharex=True, figsize=(7, 2.2 * len(signals)), squeeze=False)
            axes = axes[:, 0]
        else:
            fig = axes[0].figure
        for ax, key in zip(axes, signals):
            v = self[key].reshape(self.time.size, -1)
            for i in range(v.shape[1]):
                ax.plot(self.time, v[:, i], label=f"{key}[{i}]")
            unit = self.units.get(key, "")
            ax.set_ylabel(f"{key} [{unit}]" if unit else key)
            ax.grid(True, alpha=0.3)
            if v.shape[1] > 1:
                ax.legend(loc="best", fontsize="small")
        axes[-1].set_xlabel("time [s]")
        if title:
            axes[0].set_title(title)
        fig.tight_layout()
        return fig


class BatchResult:
    """``B`` runs: signals of shape ``(B, T, ...)``, one status and one seed per run."""

    def __init__(self, time, signals, units, status, *, t_fail, u_peak, settling_online, attrs, seeds=None, name="batch"):
        self.time = np.asarray(time)
        self.signals = {k: np.asarray(v) for k, v in signals.items()}
        self.units = units
        self.status = np.asarray(status)
        self.t_fail = np.asarray(t_fail)
        self.u_peak = np.asarray(u_peak)
        self.settling_online = np.asarray(settling_online)
        self.attrs = attrs
        self.seeds = None if seeds is None else np.asarray(seeds)
        self.name = name

    @classmethod
    def from_raw(cls, raw, system, config, *, seeds=None, name="batch") -> BatchResult:
        attrs = {
            "config": json.dumps(config.to_dict()),
            "mode": config.mode,
            "solver": config.solver,
            "timebound_version": _version(),
        }
        return cls(
            raw["time"][0],
            raw["signals"],
            _units_for(system),
            raw["status"],
            t_fail=raw["t_fail"],
            u_peak=raw["u_peak"],
            settling_online=raw["settling_online"],
            attrs=attrs,
            seeds=seeds,
            name=name,
        )

    def __len__(self) -> int:
        return int(self.status.shape[0])

    @property
    def status_names(self) -> list[str]:
        return [Status(int(s)).label for s in self.status]

    def __getitem__(self, i: int) -> Result:
        attrs = dict(self.attrs)
        attrs["seed"] = -1 if self.seeds is None else int(self.seeds[i])
        attrs["batch_index"] = int(i)
        return Result(
            self.time,
            {k: v[i] for k, v in self.signals.items()},
            self.units,
            Status(int(self.status[i])).label,
            t_fail=float(self.t_fail[i]),
            u_peak=self.u_peak[i],
            settling_online=self.settling_online[i],
            attrs=attrs,
            name=f"{self.name}[{i}]",
        )

    def summary(self):
        """One row per run: status, seed, failure time, peak |u| and online settling times
        (NaN for a failed run: only a run with status ``ok`` can be settled)."""
        import pandas as pd

        rows: dict[str, Any] = {"run": np.arange(len(self)), "status": self.status_names, "t_fail": self.t_fail}
        if self.seeds is not None:
            rows["seed"] = self.seeds
        for j in range(self.u_peak.shape[1]):
            rows[f"u_peak_{j}"] = self.u_peak[:, j]
        bands = json.loads(self.attrs["config"])["bands"]
        for b, band in enumerate(bands):
            for j in range(self.settling_online.shape[2]):
                rows[f"settling_{band:g}_{j}"] = self.settling_online[:, b, j]
        return pd.DataFrame(rows)
