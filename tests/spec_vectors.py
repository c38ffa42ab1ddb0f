"""The shared spec test vectors, ``tests/data/spec_vectors.json`` (each entry names its source section
in ``docs/``). ``SV`` is the parsed file; :func:`printed_tol` is the rounding half-width of a printed value."""

from __future__ import annotations

import json
from pathlib import Path

SV: dict = json.loads((Path(__file__).parent / "data" / "spec_vectors.json").read_text(encoding="utf-8"))


def printed_tol(entry: dict) -> float:
    """Half a unit of the last printed decimal of ``entry`` (its ``digits``): the rounding error of a
    value printed to that many decimals."""
    return 0.5 * 10.0 ** (-int(entry["digits"]))


def citation_record(paper: str) -> list[str]:
    """The bibliographic fields (authors, title, venue, year, DOI) printed for ``paper``."""
    rec = SV["papers"][paper]
    return [*rec.get("authors", []), *(rec[k] for k in ("title", "venue", "year", "doi") if k in rec)]
