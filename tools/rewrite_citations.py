#!/usr/bin/env python3
"""Rewrite citations of the papers' reconstructions into the in-repo documents under ``docs/``.

The code and the tests used to cite the reconstructions by working names that do not exist in this
repository ("spec-004 §4.2", "seed 004", "shared/specs/spec-004-rftsc.md"). This tool rewrites them into
paths a reader can follow:

=====================================  ==========================================
before                                 after
=====================================  ==========================================
``spec-004 §4.2``                      ``docs/papers/zhao2010.md §4.2``
``spec-002 §0.6``                      ``docs/papers/auv2019.md §0.6``
``shared/specs/spec-000-....md``       ``docs/papers/gao2021.md``
``settling-time-bounds.md``            ``docs/settling-time-bounds.md``
``seed 004`` / ``seeds 000 and 002``   ``zhao2010`` / ``gao2021 and auv2019``
``; seed: shared/seeds/004_....txt``   (removed: the source text is not in the repository)
``the seed's`` / ``the seed``          ``the paper's`` / ``the paper`` (``the paper's text``)
``(issue 10)``, ``acceptance of ...``  (removed: tracker numbers)
=====================================  ==========================================

Usage::

    python tools/rewrite_citations.py [--check] [--dry-run] PATH...

PATH may be a file or a directory (searched for ``*.py``, ``*.toml``, ``*.md``, ``*.txt``, ``*.cfg``,
``*.json``). ``--dry-run`` prints a unified diff and writes nothing; ``--check`` writes nothing and exits
with status 1 when some file still cites an outside document. The rewrite is idempotent. Files under
``docs/``, this tool itself and files containing the line ``# rewrite_citations: skip`` (e.g. the
tool's own tests, which quote old citations) are neither rewritten nor checked.
"""

from __future__ import annotations

import argparse
import difflib
import re
import sys
from pathlib import Path

#: reconstruction number -> paper key (the document is ``docs/papers/<key>.md``)
PAPERS = {"000": "gao2021", "001": "wang2024", "002": "auv2019", "003": "ptsmc2025", "004": "zhao2010"}
SUFFIXES = {".py", ".toml", ".md", ".txt", ".cfg", ".json", ".ini", ".yaml", ".yml"}
_NUM = r"0?0?([0-4])"


def _key(num: str) -> str:
    return PAPERS["00" + num[-1]]


def _doc(num: str) -> str:
    return f"docs/papers/{_key(num)}.md"


_RULES: list[tuple[re.Pattern[str], object]] = [
    # "; seed: shared/seeds/004_xxx.txt" (scenario-file headers): the source text is not shipped
    (re.compile(r";?\s*[Ss]eed:\s*(?:\.\./|/work/)?(?:shared/)?seeds/00[0-4]_[0-9a-f]+\.txt\.?"), ""),
    # a bare path to a source text
    (re.compile(r"`?(?:\.\./|/work/)?(?:shared/)?seeds/00([0-4])_[0-9a-f]+\.txt`?"),
     lambda m: f"the {_key(m.group(1))} source text"),
    # a path to a reconstruction
    (re.compile(r"`?(?:\.\./|/work/)?(?:shared/)?specs/spec-00([0-4])-[a-z0-9-]+\.md`?"), lambda m: _doc(m.group(1))),
    (re.compile(r"(?:\.\./|/work/)?(?:shared/)?specs/settling-time-bounds\.md"), "docs/settling-time-bounds.md"),
    (re.compile(r"(?<![\w/.-])settling-time-bounds\.md"), "docs/settling-time-bounds.md"),
    # "spec-004", "spec 004", "Spec-004", "spec-004's"
    (re.compile(r"\b[Ss]pec[- ]00([0-4])\b(?!-)"), lambda m: _doc(m.group(1))),
    # "seeds 001-004", "seeds 000, 001 and 004", "seed 004"
    (re.compile(r"\bseeds 00([0-4])[-–]00([0-4])\b"),
     lambda m: ", ".join(_key(str(i)) for i in range(int(m.group(1)), int(m.group(2)) + 1))),
    (re.compile(r"\bseeds? (00[0-4](?:(?:, | and | & |/)00[0-4])*)\b"),
     lambda m: re.sub(r"00([0-4])", lambda n: _key(n.group(1)), m.group(1))),
    # the development tracker's issue numbers mean nothing to a reader of the repository
    (re.compile(r"(?<=[Tt]he )acceptance of issue \d+"), "acceptance criterion"),
    (re.compile(r"\bissue \d+ acceptance\b"), "acceptance criterion"),
    # a parenthesis holding only tracker references: "(issue 15, item 5)", "(issue 15 item 6, issue 14 items 3 and 4)"
    (re.compile(r" ?\((?:issues? \d+(?:,? items? \d+(?:(?:, | and )\d+)*)?(?:, |; )?)+\)"), ""),
    (re.compile(r";? acceptance of issue \d+"), ""),
    (re.compile(r",? (?:of )?issue \d+(?=[.)])"), ""),
    (re.compile(r" \(issue \d+\)"), ""),
    (re.compile(r" of issue \d+\b"), ""),
    (re.compile(r"\bissue \d+: "), ""),
    # the extracted text of the paper, in prose
    (re.compile(r"\bseed(?=[- ](?:designs?|gains|controller|papers?|scenarios?|values|numbers|model)\b)"), "paper"),
    (re.compile(r"\bnot in the seed\b"), "not in the paper's text"),
    (re.compile(r"\b([Tt])he seed (?=lost|keeps|kept|has|does not|says)"), lambda m: f"{m.group(1)}he paper's text "),
    (re.compile(r"\b([Tt])he seed papers\b"), lambda m: f"{m.group(1)}he papers"),
    (re.compile(r"\b([Tt])he seeds'"), lambda m: f"{m.group(1)}he papers'"),
    (re.compile(r"\b([Tt])he seed's\b"), lambda m: f"{m.group(1)}he paper's"),
    (re.compile(r"\b([Tt])he seed\b(?![-_=]| of\b| for\b| is\b| value| must\b| used\b)"), lambda m: f"{m.group(1)}he paper"),
]

#: what --check reports: a citation of a document that is not in the repository
OUTSIDE = re.compile(
    r"(?:\.\./shared|/work/shared|shared/specs|shared/seeds|\b[Ss]pec[- ]00[0-4]\b|\bseeds? 00[0-4]\b"
    r"|(?<![\w/.-])settling-time-bounds\.md|\b[Ii]ssue \d+\b)"
)


SKIP_MARKER = "# rewrite_citations: skip"


def rewrite(text: str) -> str:
    """Return ``text`` with every citation of an outside reconstruction replaced by its ``docs/`` path."""
    for pat, rep in _RULES:
        text = pat.sub(rep, text)
    return text


def _files(paths: list[str]) -> list[Path]:
    me = Path(__file__).resolve()
    out: list[Path] = []
    for p in map(Path, paths):
        cands = sorted(p.rglob("*")) if p.is_dir() else [p]
        for f in cands:
            if not f.is_file() or f.suffix not in SUFFIXES or f.resolve() == me:
                continue
            if "docs" in f.resolve().relative_to(f.resolve().anchor).parts[-3:-1] and f.suffix == ".md":
                continue  # the documents themselves
            if any(part in {".git", ".venv", "__pycache__", "node_modules"} for part in f.parts):
                continue
            out.append(f)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if an outside citation remains")
    ap.add_argument("--dry-run", action="store_true", help="print a diff; write nothing")
    args = ap.parse_args(argv)
    bad = changed = 0
    for f in _files(args.paths):
        old = f.read_text(encoding="utf-8")
        if SKIP_MARKER in old:
            continue
        if args.check:
            for i, line in enumerate(old.splitlines(), 1):
                if OUTSIDE.search(line):
                    print(f"{f}:{i}: {line.strip()}")
                    bad += 1
            continue
        new = rewrite(old)
        if new == old:
            continue
        changed += 1
        if args.dry_run:
            sys.stdout.writelines(difflib.unified_diff(old.splitlines(True), new.splitlines(True), str(f), str(f)))
        else:
            f.write_text(new, encoding="utf-8")
    if args.check:
        print(f"{bad} line(s) cite a document outside the repository", file=sys.stderr)
        return 1 if bad else 0
    print(f"{changed} file(s) {'would be ' if args.dry_run else ''}rewritten", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
