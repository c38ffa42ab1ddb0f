"""The report of a ``timebound falsify`` search: ``report.md`` and ``convergence.png``
(:func:`~timebound.verify.falsify.run_falsify` writes them)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from .stats import violation_statement

if TYPE_CHECKING:
    from .campaign import Campaign
    from .falsify import FalsifyOutcome, SearchSpace
    from .searchers import FalsifySettings

__all__ = ["convergence_figure", "report_text"]


def convergence_figure(runs: dict[str, pd.DataFrame], path, *, title: str = ""):
    """Best score so far against simulations used, one line per searcher (PNG + PDF)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from ..report.paper_report import save_figure

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for name, df in runs.items():
        best = np.maximum.accumulate(df["score"].to_numpy(float))
        ax.step(np.arange(1, len(best) + 1), best, where="post", label=name)
    ax.axhline(1.0, color="r", lw=0.8, ls="--", label="score 1 (bound)")
    ax.set_xscale("log")
    ax.set_xlabel("simulations")
    ax.set_ylabel("best settling / bound so far")
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, Path(path))


def report_text(campaign: Campaign, space: SearchSpace, settings: FalsifySettings, o: FalsifyOutcome, fig=None) -> str:
    """The text of ``report.md``: the search, the candidates with an applicable bound, the best
    score, the verdict, the counterexample with its diagnosed cause and replay command, and the
    statistical statement of the uniform draws."""
    spec = campaign.spec
    df = o.results
    b = o.best
    lines = [
        f"# falsify {spec.name}",
        "",
        f"Searcher `{settings.searcher}`, budget {settings.budget} simulations, batches of {settings.batch}, seed {settings.seed}"
        + (f", assuming {list(settings.assume)}" if settings.assume else "") + ".",
        f"Search space ({space.dim} coordinates of the unit cube): {', '.join(space.names)}; the same space verify samples "
        f"(initial {spec.initial.kind}, disturbance {spec.disturbance.kind}, gains {[g.path for g in spec.gains] or 'none'}).",
        f"Property: settling in band {spec.band:g} of signal `{spec.signal}` by the bound ({b['bound_reason']}); "
        f"score = settling / bound (> 1: violation).",
        "",
        f"Simulations used: {o.sims_used} ({o.generations_computed} batches computed, {o.generations_reused} reused from disk).",
        f"Candidates with an applicable bound: {o.verdict.checked} of {o.verdict.total}.",
        f"Best score: {b['score']:.6g} (candidate {int(b['candidate'])}, seed {int(b['seed'])}: settling {b['settling']:.6g} s, "
        f"bound {b['bound']:.6g} s, verdict {b['verdict']}); a run that never settles scores above horizon / bound.",
        "",
        f"**Verdict: {o.verdict.verdict.value}** (exit {o.exit_code}): {o.verdict.reason}.",
    ]
    if o.counterexample is not None:
        from .explain import CAUSE_LABELS

        ce = o.counterexample
        x0 = [ce[c] for c in df.columns if c.startswith("x0_") and c[3:].isdigit()]
        settled = f"settling {ce['settling']:.6g} s" if np.isfinite(ce["settling"]) else "never settles by the horizon"
        lines += [
            "",
            f"**Counterexample** after {o.sims_to_counterexample} simulations: candidate {int(ce['candidate'])} "
            f"(seed {int(ce['seed'])}), x0 = {np.array2string(np.asarray(x0), precision=6)}, "
            f"{settled}, bound {ce['bound']:.6g} s (score {ce['score']:.6g}, status {ce['status']}).",
            f"Diagnosed cause (a diagnosis, not a pass): **{CAUSE_LABELS.get(ce['cause'], ce['cause']) or 'not analysed'}** -- "
            f"{ce['explanation']}",
            f"Replay: `{o.replay_hint.format(K=int(ce['candidate']))}`.",
        ]
    else:
        lines += ["", "No counterexample found within the budget."]
    uni = df[df["searcher"] == "uniform"]
    if len(uni):
        k = int((uni["verdict"] == "violation").sum())
        dist = f"the uniform distribution on the search cube ({', '.join(space.names)})"
        lines += ["", violation_statement(len(uni), k, dist).text()]
    else:
        lines += ["", f"No statistical statement: the {settings.searcher} candidates are chosen by an optimiser, not drawn i.i.d. "
                      f"from a distribution (run `--searcher uniform` for one)."]
    if fig:
        lines += ["", f"Convergence: ![best score so far]({Path(fig[0]).name})"]
    lines += ["", f"Wall time this session: {o.wall_s:.1f} s.", ""]
    return "\n".join(lines)
