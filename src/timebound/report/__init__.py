"""Reports: claims evaluated from a metrics table, paper reports, the reproduction index, figures."""

from .claims import ClaimResult, MetricTable, check, evaluate_check, evaluate_claim
from .paper_report import PaperOutput, PaperReport, headline, report, save_figure, update_index, write_text_atomic

__all__ = [
    "ClaimResult",
    "MetricTable",
    "PaperOutput",
    "PaperReport",
    "check",
    "evaluate_check",
    "evaluate_claim",
    "headline",
    "report",
    "save_figure",
    "update_index",
    "write_text_atomic",
]
