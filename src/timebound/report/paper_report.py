"""A paper's reproduction report: claims table, metrics table, figures, result files, and the
``index.md`` over all reproduced papers."""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from .. import walltime
from ..outputs import atomic_write, write_text_atomic
from ..scenarios.schema import Scenario
from .claims import ClaimResult, MetricTable, evaluate_claim

SUMMARY = "summary.json"


#: resolution of the saved PNG
FIGURE_DPI = 120


def save_figure(fig, path: Path) -> list[Path]:
    """Save ``fig`` as PNG and PDF (atomically) and close it; returns both paths. Titles
    that do not fit are shrunk and wrapped first (:func:`~timebound.report.figure_text.fit_titles`);
    then long lines are reduced to their per-pixel-column extremes, ``loc="best"`` legends are
    pinned and the no-op layout placeholder is dropped
    (:func:`~timebound.report.figure_data.prepare_for_saving`: the same picture, drawn once per format)."""
    import matplotlib.pyplot as plt

    from .figure_data import prepare_for_saving
    from .figure_text import fit_titles

    fit_titles(fig)
    out = []
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with walltime.timed("figures"):
        prepare_for_saving(fig, FIGURE_DPI)
        for ext in (".png", ".pdf"):
            out.append(atomic_write(path.with_suffix(ext), lambda tmp: fig.savefig(tmp, dpi=FIGURE_DPI), suffix=ext))
    plt.close(fig)
    return out


def _plural(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"


def headline(claims: Sequence[ClaimResult]) -> str:
    """The count by verdict, e.g. ``10 hold · 1 expected violation · 1 not reproducible · 6 findings``."""
    n_hold = sum(c.verdict == "pass" for c in claims)
    n_expected = sum(c.verdict == "fail" and c.expect != "hold" for c in claims)
    n_regress = sum(c.regression for c in claims)
    n_nr = sum(c.verdict == "not_reproducible" for c in claims)
    n_find = sum(c.verdict == "finding" for c in claims)
    parts = [f"{n_hold} hold"]
    if n_regress:
        parts.append(_plural(n_regress, "fails (regression)", "fail (regressions)"))
    if n_expected:
        parts.append(_plural(n_expected, "expected violation", "expected violations"))
    if n_nr:
        parts.append(f"{n_nr} not reproducible")
    if n_find:
        parts.append(_plural(n_find, "finding", "findings"))
    return " · ".join(parts)


def _cell(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v).replace("|", "\\|").replace("\n", " ")


def _md_table(df: pd.DataFrame) -> str:
    if df.empty:
        return "_(empty)_\n"
    cols = list(df.columns)
    lines = ["| " + " | ".join(str(c) for c in cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_cell(row[c]) for c in cols) + " |" for _, row in df.iterrows()]
    return "\n".join(lines) + "\n"


def _mode(fast: bool) -> str:
    return "fast" if fast else "full"


@dataclasses.dataclass
class PaperReport:
    """What ``timebound reproduce PAPER`` produces."""

    paper_id: str
    title: str
    citation: str
    claims: list[ClaimResult]
    metrics: pd.DataFrame
    figures: list[Path] = dataclasses.field(default_factory=list)
    results: list[Path] = dataclasses.field(default_factory=list)
    notes: list[str] = dataclasses.field(default_factory=list)
    wall_time_s: float = float("nan")
    fast: bool = False
    values: pd.DataFrame | None = None  # the claim metrics (long form), when the claims are data
    timing: dict | None = None  # seconds per category (timebound.walltime.Recorder.summary)
    simulations: list[dict] = dataclasses.field(default_factory=list)  # one per simulation: name, backend, times

    @property
    def regressions(self) -> list[ClaimResult]:
        return [c for c in self.claims if c.regression]

    @property
    def headline(self) -> str:
        return headline(self.claims)

    def claims_frame(self) -> pd.DataFrame:
        return pd.DataFrame([c.as_row() for c in self.claims]).assign(mode=_mode(self.fast))

    def write(self, out_dir: Path) -> Path:
        """Write ``report.md``, ``claims.csv``, ``metrics.csv`` (and ``claim_metrics.csv``, the
        quantities the claims were checked on) and ``summary.json`` into ``out_dir``."""
        out_dir = Path(out_dir)
        claims = self.claims_frame()
        write_text_atomic(out_dir / "claims.csv", claims.to_csv(index=False))
        write_text_atomic(out_dir / "metrics.csv", self.metrics.to_csv(index=False))
        if self.values is not None:
            write_text_atomic(out_dir / "claim_metrics.csv", self.values.to_csv(index=False))
        md = [f"# {self.title}\n", f"{self.citation}\n"]
        mode = ("**Fast mode**: coarser steps than the paper's settings, for smoke tests; the reference numbers come from a "
                "full run." if self.fast else "Full settings.")
        md.append(f"{mode} Wall time {self.wall_time_s:.1f} s.\n")
        md.append(f"**Claims: {self.headline}.** Regressions (claims expected to hold that failed): {len(self.regressions)}.\n")
        md.append("Section references (§) to `docs/papers/*.md` point to the reconstruction of a paper: its equations, "
                  "parameters, flags and claims, written from the paper's text.\n")
        md.append("## Claims\n")
        if not claims.empty:
            claims = claims.assign(verdict=[c.shown_verdict for c in self.claims])[
                ["id", "text", "paper_value", "measured", "tolerance", "verdict", "note"]
            ]
        md.append(_md_table(claims))
        md.append("## Metrics\n")
        md.append(_md_table(self.metrics))
        if self.notes:
            md.append("## Notes\n")
            md += [f"- {n}\n" for n in self.notes]
        if self.timing or self.simulations:
            md.append("## Timing and backends\n")
            md += _timing_lines(self.timing, self.simulations)
        pngs = [Path(f) for f in self.figures if Path(f).suffix == ".png"]
        if pngs:
            md.append("## Figures\n")
            md += [f"![{f.stem}]({f.relative_to(out_dir) if f.is_relative_to(out_dir) else f})\n" for f in pngs]
        summary = {
            "paper_id": self.paper_id, "title": self.title, "citation": self.citation, "mode": _mode(self.fast),
            "wall_time_s": self.wall_time_s, "headline": self.headline, "regressions": len(self.regressions),
            "claims": [{"id": c.id, "paper_value": c.paper_value, "measured": c.measured, "verdict": c.shown_verdict}
                       for c in self.claims],
            "figures": [f.relative_to(out_dir).as_posix() if f.is_relative_to(out_dir) else str(f) for f in pngs],
            "timing": self.timing or {}, "simulations": self.simulations,
        }
        write_text_atomic(out_dir / SUMMARY, json.dumps(summary, indent=1))
        return write_text_atomic(out_dir / "report.md", "\n".join(md))


@dataclasses.dataclass
class PaperOutput:
    """What a paper's reproduction computes: the claim metrics, the metrics table shown in the
    report, figures, result files and notes. The claims themselves are data (scenario files)."""

    values: MetricTable
    metrics: pd.DataFrame
    figures: list[Path] = dataclasses.field(default_factory=list)
    results: list[Path] = dataclasses.field(default_factory=list)
    notes: list[str] = dataclasses.field(default_factory=list)
    not_run: set[str] = dataclasses.field(default_factory=set)  # runs of the scenario files left out (e.g. in fast mode)


def paper_title_and_citation(paper_id: str, scenarios: Sequence[Scenario]) -> tuple[str, str]:
    """The title and citation of a paper: from the one scenario file that sets ``paper_title``."""
    heads = [s for s in scenarios if s.paper_title]
    if len(heads) != 1:
        raise ValueError(f"paper {paper_id!r}: exactly one scenario file must set paper_title; found {[s.id for s in heads]}")
    return heads[0].paper_title, heads[0].paper_citation or heads[0].citation


def _natural(cid: str) -> list:
    return [(0, int(p), "") if p.isdigit() else (1, 0, p) for p in re.split(r"(\d+)", cid) if p]


def report(paper_id: str, scenarios: Sequence[Scenario], output: PaperOutput, *, fast: bool = False) -> PaperReport:
    """Evaluate every claim of ``scenarios`` on ``output.values``; the paper's report (claims in
    natural order of their ids: C2 before C10)."""
    title, citation = paper_title_and_citation(paper_id, scenarios)
    todo, skipped = [], []
    for c in (c for s in scenarios for c in s.claims):
        runs = {k.run for k in c.checks} | {k.tolerance.run for k in c.checks if getattr(k.tolerance, "run", None)}
        (skipped if runs & output.not_run else todo).append(c)
    claims = sorted((evaluate_claim(c, output.values) for c in todo), key=lambda c: _natural(c.id))
    notes = list(output.notes)
    if skipped:
        notes.append("Not evaluated in this mode (their runs were not simulated): "
                     + ", ".join(sorted((c.id for c in skipped), key=_natural)) + ".")
    return PaperReport(paper_id=paper_id, title=title, citation=citation, claims=claims, metrics=output.metrics,
                       figures=list(output.figures), results=list(output.results), notes=notes, fast=fast,
                       values=output.values.frame())


_TIMING_COLUMNS = (("compile", "compile"), ("run", "run"), ("netcdf", "NetCDF"), ("figures", "figures"), ("other", "other"))


def _timing_lines(timing: dict | None, simulations: Sequence[dict]) -> list[str]:
    """The wall time by category (one line) and a table of the simulations: backend, why,
    program source (built / disk cache / reused), compile and run seconds."""
    out = []
    if timing:
        parts = ", ".join(f"{label} {timing[k]:.1f} s" for k, label in _TIMING_COLUMNS if k in timing)
        cpu = f" (CPU {timing['cpu']:.1f} s)" if "cpu" in timing else ""
        out.append(f"Wall time {timing.get('wall', float('nan')):.1f} s{cpu}: {parts}. Compile: XLA tracing, lowering and "
                   "compiling, and the native backend's tracing, C translation and cc; run: simulating, net of compiling; "
                   "figures: writing PNG/PDF; other: metrics, claims, figure drawing, reference computations.\n")
    if simulations:
        rows = pd.DataFrame([{"simulation": s["name"], "runs": s["runs"], "backend": s["backend"], "program": s["program"],
                              "compile [s]": s["compile_s"], "run [s]": s["run_s"], "backend reason": s["backend_reason"]}
                             for s in simulations])
        out.append(_md_table(rows))
    return out


def _backend_counts(simulations: Sequence[dict]) -> str:
    counts: dict = {}
    for s in simulations:
        counts[s["backend"]] = counts.get(s["backend"], 0) + 1
    return " · ".join(f"{b} {n}" for b, n in sorted(counts.items())) or "-"


def update_index(out_root: Path) -> Path:
    """Write ``out_root/index.md`` from the ``summary.json`` of every paper reproduced under
    ``out_root`` so far: reproducing one paper adds or replaces its lines, the others stay."""
    out_root = Path(out_root)
    summaries = []
    for sub in sorted(p for p in out_root.iterdir() if p.is_dir()) if out_root.is_dir() else []:
        f = sub / SUMMARY
        if f.is_file():
            try:
                summaries.append((sub.name, json.loads(f.read_text())))
            except (json.JSONDecodeError, OSError):
                continue
    lines = ["# timebound reproduction index\n"]
    fast = [d for d, s in summaries if s.get("mode") == "fast"]
    if fast:
        lines.append(f"**Fast mode** (coarser steps, for smoke tests) for: {', '.join(fast)}. The reference numbers come from a "
                     "full run.\n")
    lines += ["| paper | mode | claims | regressions | wall time [s] | compile [s] | run [s] | NetCDF + figures [s] | "
              "simulations by backend |", "|---|---|---|---|---|---|---|---|---|"]
    for d, s in summaries:
        t = s.get("timing") or {}
        lines.append(f"| [{d}]({d}/report.md) | {s.get('mode', '')} | {s.get('headline', '')} | {s.get('regressions', '')} | "
                     f"{s.get('wall_time_s', float('nan')):.1f} | {t.get('compile', float('nan')):.1f} | {t.get('run', float('nan')):.1f} | "
                     f"{t.get('netcdf', float('nan')) + t.get('figures', float('nan')):.1f} | {_backend_counts(s.get('simulations', []))} |")
    lines += ["\n| paper | claim | paper value | measured | verdict |", "|---|---|---|---|---|"]
    for d, s in summaries:
        lines += [f"| [{d}]({d}/report.md) | {c['id']} | {_cell(c['paper_value'])} | {_cell(c['measured'])} | {c['verdict']} |"
                  for c in s.get("claims", [])]
    total = sum(s.get("wall_time_s", 0.0) for _, s in summaries)
    regress = sum(s.get("regressions", 0) for _, s in summaries)
    lines.append(f"\nTotal wall time: {total:.1f} s. Regressions (claims expected to hold that failed): {regress}.\n")
    for d, s in summaries:
        lines.append(f"\n## {d}: {s.get('title', '')}\n\n{s.get('citation', '')}\n\n"
                     f"{s.get('mode', '')} settings, wall time {s.get('wall_time_s', float('nan')):.1f} s; [report]({d}/report.md).\n")
        lines += _timing_lines(s.get("timing"), s.get("simulations", []))
        lines += [f"![{Path(f).stem}]({d}/{f})" for f in s.get("figures", [])]
    return write_text_atomic(out_root / "index.md", "\n".join(lines))
