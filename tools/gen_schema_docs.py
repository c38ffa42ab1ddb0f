#!/usr/bin/env python3
"""Write the file-format reference pages from the code: ``docs/scenario-schema.md`` (the file's
tables, from the pydantic models of ``timebound.scenarios.schema``), ``docs/blocks.md``
(every built-in block type, from the factories of ``timebound.scenarios.builtin``),
``docs/campaign-schema.md`` (verify campaigns, ``timebound.verify.spec``) and
``docs/study-schema.md`` (tuning studies, ``timebound.tune.spec``).

Usage::

    python tools/gen_schema_docs.py [--check]

``--check`` writes nothing and exits with status 1 when a committed page differs from what
the code gives (tests/test_blocks_catalogue.py and tests/test_campaign_study_files.py run it); without it, the pages are rewritten.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def pages() -> dict[Path, str]:
    """Each generated page's path and its text, as the code gives them now."""
    from timebound.scenarios.catalogue import blocks_markdown, schema_markdown
    from timebound.tune.spec import schema_markdown as study_markdown
    from timebound.verify.spec import schema_markdown as campaign_markdown

    docs = ROOT / "docs"
    return {docs / "scenario-schema.md": schema_markdown(), docs / "blocks.md": blocks_markdown(),
            docs / "campaign-schema.md": campaign_markdown(), docs / "study-schema.md": study_markdown()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a page is out of date")
    args = parser.parse_args(argv)
    stale = []
    for path, text in pages().items():
        old = path.read_text(encoding="utf-8") if path.is_file() else None
        if old == text:
            continue
        stale.append(path)
        if not args.check:
            path.write_text(text, encoding="utf-8")
    rel = [str(p.relative_to(ROOT)) for p in stale]
    if args.check:
        if stale:
            print(f"out of date: {', '.join(rel)} (run: python tools/gen_schema_docs.py)", file=sys.stderr)
            return 1
        return 0
    print(f"wrote {', '.join(rel)}" if rel else "up to date")
    return 0


if __name__ == "__main__":
    if str(ROOT / "src") not in sys.path:
        sys.path.insert(0, str(ROOT / "src"))
    sys.exit(main())
