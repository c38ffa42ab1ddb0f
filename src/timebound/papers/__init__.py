"""Paper reproductions: each module assembles its scenarios, metrics and figures and defines
``PAPER``; :data:`PACKAGED_PAPERS` lists them explicitly (nothing registers itself on import)."""

from .registry import PACKAGED_PAPERS, Paper, all_papers, get_paper, register_paper, run_paper

__all__ = ["PACKAGED_PAPERS", "Paper", "all_papers", "get_paper", "register_paper", "run_paper"]
