"""Paper reproductions. Each module registers itself (and its scenario blocks) on import."""

import importlib
import pkgutil

from .registry import Paper, all_papers, get_paper, register_paper, run_paper

for _mod in pkgutil.iter_modules(__path__):
    if _mod.name != "registry" and not _mod.name.startswith("_"):
        importlib.import_module(f"{__name__}.{_mod.name}")

__all__ = ["Paper", "all_papers", "get_paper", "register_paper", "run_paper"]
