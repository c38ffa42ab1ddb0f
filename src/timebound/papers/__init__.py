"""Paper reproductions: each module assembles its scenarios, metrics and figures and defines
``PAPER``; :data:`PACKAGED_PAPERS` lists them explicitly (nothing registers itself on import)."""

from .registry import PACKAGED_PAPERS, Paper, PaperCatalogue, all_papers, get_paper, paper_catalogue, register_paper, run_paper, use_paper_catalogue

__all__ = ["PACKAGED_PAPERS", "Paper", "PaperCatalogue", "all_papers", "get_paper", "paper_catalogue", "register_paper", "run_paper", "use_paper_catalogue"]
