"""Performance metrics of tracking runs (NumPy; every function takes time and signal arrays).

Conventions: ``t`` has shape ``(T,)``; a signal has shape ``(T,)`` or ``(T, n)`` and metrics
are returned per component. Integrals use the trapezoidal rule on the saved grid.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "settling_time",
    "window",
    "iae",
    "ise",
    "itae",
    "rms",
    "mean_abs",
    "max_abs",
    "final_abs",
    "control_energy",
    "peak_abs",
    "chattering_index",
    "estimation_error",
]


def _as2d(x) -> tuple[np.ndarray, bool]:
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        return x[:, None], True
    return x.reshape(x.shape[0], -1), False


def _out(v: np.ndarray, squeeze: bool):
    return float(v[0]) if squeeze else v


def settling_time(t, e, band: float, *, relative_to=None, t_start: float | None = None, interpolate: bool = True):
    """Settling time as the **last exit** from the band ``|e| <= band``.

    ``band`` is absolute, or relative to ``relative_to`` (e.g. the step size): the band is
    then ``band * |relative_to|``. Returns ``t_start`` (default ``t[0]``) when ``e`` never
    leaves the band, ``inf`` when it is outside at the last sample, otherwise the time of
    the last crossing into the band (linear interpolation of ``|e|`` between samples,
    or the first sample inside when ``interpolate=False``). Per component.
    """
    t = np.asarray(t, dtype=float)
    E, squeeze = _as2d(e)
    if t_start is not None:
        m = t >= t_start
        t, E = t[m], E[m]
    width = np.broadcast_to(np.asarray(band, dtype=float) * (1.0 if relative_to is None else np.abs(relative_to)), (E.shape[1],))
    out = np.empty(E.shape[1])
    for j in range(E.shape[1]):
        a = np.abs(E[:, j])
        outside = np.flatnonzero(~(a <= width[j]))
        if outside.size == 0:
            out[j] = t[0]
        elif outside[-1] == a.size - 1:
            out[j] = np.inf
        else:
            k = outside[-1]
            if interpolate and a[k] != a[k + 1]:
                frac = (a[k] - width[j]) / (a[k] - a[k + 1])
                out[j] = t[k] + frac * (t[k + 1] - t[k])
            else:
                out[j] = t[k + 1]
    return _out(out, squeeze)


def window(t, x, t_start: float = -np.inf, t_end: float = np.inf):
    t = np.asarray(t, dtype=float)
    m = (t >= t_start) & (t <= t_end)
    return t[m], np.asarray(x)[m]


def _trapz(t, y):
    return np.trapezoid(y, t, axis=0)


def iae(t, e, t_start=-np.inf, t_end=np.inf):
    """``∫ |e| dt`` over the window."""
    tw, E = window(t, e, t_start, t_end)
    E, s = _as2d(E)
    return _out(_trapz(tw, np.abs(E)), s)


def ise(t, e, t_start=-np.inf, t_end=np.inf):
    """``∫ e² dt`` over the window."""
    tw, E = window(t, e, t_start, t_end)
    E, s = _as2d(E)
    return _out(_trapz(tw, E**2), s)


def itae(t, e, t_start=-np.inf, t_end=np.inf):
    """``∫ t |e| dt`` over the window (``t`` measured from the start of the run)."""
    tw, E = window(t, e, t_start, t_end)
    E, s = _as2d(E)
    return _out(_trapz(tw, tw[:, None] * np.abs(E)), s)


def rms(t, e, t_start=-np.inf, t_end=np.inf):
    """Time-weighted RMS ``sqrt(∫ e² dt / duration)``."""
    tw, E = window(t, e, t_start, t_end)
    E, s = _as2d(E)
    return _out(np.sqrt(_trapz(tw, E**2) / (tw[-1] - tw[0])), s)


def mean_abs(t, e, t_start=-np.inf, t_end=np.inf):
    """Time average of ``|e|``: ``∫ |e| dt / duration``."""
    tw, E = window(t, e, t_start, t_end)
    E, s = _as2d(E)
    return _out(_trapz(tw, np.abs(E)) / (tw[-1] - tw[0]), s)


def max_abs(t, e, t_start=-np.inf, t_end=np.inf):
    tw, E = window(t, e, t_start, t_end)
    E, s = _as2d(E)
    return _out(np.max(np.abs(E), axis=0), s)


def final_abs(t, e):
    E, s = _as2d(e)
    return _out(np.abs(E[-1]), s)


def control_energy(t, u, t_start=-np.inf, t_end=np.inf):
    """``∫ u² dt`` per component."""
    return ise(t, u, t_start, t_end)


peak_abs = max_abs


def chattering_index(t, u, t_start=-np.inf, t_end=np.inf):
    """Total variation of ``u`` per second: ``sum |u_{k+1} - u_k| / duration``."""
    tw, U = window(t, u, t_start, t_end)
    U, s = _as2d(U)
    return _out(np.sum(np.abs(np.diff(U, axis=0)), axis=0) / (tw[-1] - tw[0]), s)


def estimation_error(t, estimate, truth, t_start=-np.inf, t_end=np.inf) -> dict:
    """RMS, max and final ``|estimate - truth|`` over the window, per component."""
    err = np.asarray(estimate) - np.asarray(truth)
    return {
        "rms": rms(t, err, t_start, t_end),
        "max": max_abs(t, err, t_start, t_end),
        "final": final_abs(*window(t, err, t_start, t_end)),
    }
