"""A paper's reproduction report: claims table, metrics table, figures, result files."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd

from .._io import atomic_write, write_text_atomic
from .claims import ClaimResult


def save_figure(fig, path: Path) -> list[Path]:
    """Save ``fig`` as PNG and PDF (atomically) and close it; returns both paths."""
    import matplotlib.pyplot as plt

    out = []
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    for ext in (".png", ".pdf"):
        out.append(atomic_write(path.with_suffix(ext), lambda tmp: fig.savefig(tmp, dpi=120), suffix=ext))
    plt.close(fig)
    return out


def _md_table(df: pd.DataFrame) -> str:
    if df.empty:
        return "_(empty)_\n"
    cols = list(df.columns)
    lines = ["| " + " | ".join(str(c) for c in cols) + " |", "|" + "---|" * len(cols)]
    for _, row in df.iterrows():
        cells = []
        for c in cols:
            v = row[c]
            cells.append(f"{v:.6g}" if isinstance(v, float) else str(v).replace("|", "\\|").replace("\n", " "))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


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

    @property
    def regressions(self) -> list[ClaimResult]:
        return [c for c in self.claims if c.regression]

    def claims_frame(self) -> pd.DataFrame:
        return pd.DataFrame([c.as_row() for c in self.claims])

    def write(self, out_dir: Path) -> Path:
        """Write ``report.md``, ``claims.csv`` and ``metrics.csv`` into ``out_dir``."""
        out_dir = Path(out_dir)
        claims = self.claims_frame()
        write_text_atomic(out_dir / "claims.csv", claims.to_csv(index=False))
        write_text_atomic(out_dir / "metrics.csv", self.metrics.to_csv(index=False))
        md = [f"# {self.title}\n", f"{self.citation}\n", f"Paper id: `{self.paper_id}`; wall time {self.wall_time_s:.1f} s.\n"]
        n_pass = sum(c.verdict == "pass" for c in self.claims)
        md.append(f"Claims: {n_pass}/{len(self.claims)} pass; regressions: {len(self.regressions)}.\n")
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
        pngs = [f for f in self.figures if Path(f).suffix == ".png"]
        if pngs:
            md.append("## Figures\n")
            md += [f"![{Path(f).stem}]({Path(f).relative_to(out_dir) if Path(f).is_relative_to(out_dir) else f})\n" for f in pngs]
        return write_text_atomic(out_dir / "report.md", "\n".join(md))
