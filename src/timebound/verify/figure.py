"""The reviewers' figure: measured settling time against the initial error norm (log axis),
one panel per design, with each design's theoretical bound drawn."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["settling_vs_norm_figure"]

_STYLE = {
    "ok": dict(marker="o", s=9, color="tab:blue", alpha=0.55, label="settled within bound"),
    "no_bound": dict(marker="o", s=9, color="tab:green", alpha=0.55, label="settled (bound not applicable)"),
    "violation": dict(marker="x", s=22, color="tab:red", alpha=0.9, label="violation"),
    "inconclusive": dict(marker="^", s=14, color="0.5", alpha=0.8, label="not settled, bound > horizon"),
    "failed": dict(marker="v", s=14, color="0.3", alpha=0.8, label="failed"),
    "unresolved": dict(marker="^", s=14, color="tab:purple", alpha=0.8, label="band below what the step resolves"),
}


def settling_vs_norm_figure(panels: list[tuple[str, pd.DataFrame]], path, *, x: str = "x0_err_norm", horizon: list | None = None):
    """One panel per ``(title, summary)``: settling time in the verified band against
    ``x`` (default: the initial error norm), log-log, with the per-run bound as black
    dashes and its upper envelope per distinct radius as a line. Returns the saved paths
    (PNG and PDF)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from ..report.figure_text import wrap_title
    from ..report.paper_report import save_figure

    import textwrap

    ncols = min(3, len(panels))
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.0 * ncols, 4.3 * nrows), squeeze=False)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for k, (title, df) in enumerate(panels):
        ax = axes.flat[k]
        xs = df[x].to_numpy()
        st = df["settling"].to_numpy()
        top = np.nanmax(np.concatenate([st[np.isfinite(st)], df["bound"].to_numpy()[df["bound_applicable"].to_numpy()], [1e-3]]))
        positive = st[np.isfinite(st) & (st > 0)]
        # runs inside the band from t0 (settling 0) are drawn at the bottom of a log axis
        floor = 0.5 * positive.min() if positive.size else 1e-3
        st = np.where(st > 0, st, floor)
        for verdict, style in _STYLE.items():
            m = (df["verdict"] == verdict).to_numpy() & np.isfinite(st)
            if verdict in ("inconclusive", "failed", "unresolved"):
                m = (df["verdict"] == verdict).to_numpy()
            if not m.any():
                continue
            y = st[m] if verdict not in ("inconclusive", "failed", "unresolved") else np.full(m.sum(), top)
            ax.scatter(xs[m], y, **style)
        unsettled = (~np.isfinite(st)) & ~df["verdict"].isin(["inconclusive", "failed", "unresolved"]).to_numpy()
        if unsettled.any():
            ax.scatter(xs[unsettled], np.full(unsettled.sum(), top), marker="^", s=16, color="tab:orange", alpha=0.9,
                       label="not settled by the horizon (drawn at top)")
        app = df["bound_applicable"].to_numpy()
        if app.any():
            b = df["bound"].to_numpy()
            ax.scatter(xs[app], b[app], marker="_", s=30, color="k", lw=0.8, label="bound (per run)")
            g = pd.DataFrame({"x": np.round(np.log10(xs[app]), 6), "xv": xs[app], "b": b[app]}).groupby("x").agg({"xv": "median", "b": "max"})
            ax.plot(g["xv"], g["b"], color="k", lw=1.2, label="bound (max per radius)")
        else:
            reasons = df["bound_reason"].astype(str)
            text = "no bound drawn: " + reasons.iloc[0].removeprefix("not applicable, because ")
            ax.text(0.02, 0.98, "\n".join(textwrap.wrap(text, 60)[:3]), transform=ax.transAxes, fontsize=6.5, va="top")
        ax.set_xscale("log")
        finite = st[np.isfinite(st) & (st > 0)]
        if finite.size and finite.max() / max(finite.min(), 1e-12) > 30:
            ax.set_yscale("log")
        ax.set_xlabel("||x0 - x_ref(0)||" if x == "x0_err_norm" else x.replace("_", " "))
        sig_name = str(df["signal"].iloc[0]) if "signal" in df and len(df) else "e"
        ax.set_ylabel(f"settling time of {sig_name} [s]" + (" (0: drawn at bottom)" if positive.size < np.isfinite(df["settling"]).sum() else ""))
        ax.set_title(wrap_title(title, 48), fontsize=9)  # never "Theorem / 1"
        ax.grid(True, which="both", alpha=0.25)
        ax.legend(fontsize=6.5, loc="lower right", framealpha=0.6)
    fig.tight_layout()
    return save_figure(fig, Path(path))
