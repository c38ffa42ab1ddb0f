"""Reports: claim checks, paper reports, figures."""

from .claims import ClaimResult, check
from .paper_report import PaperReport, save_figure, write_text_atomic

__all__ = ["ClaimResult", "check", "PaperReport", "save_figure", "write_text_atomic"]
