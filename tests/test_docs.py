"""The in-repo reconstructions under ``docs/`` and the citation rewriter ``tools/rewrite_citations.py``.

Independent sources: the expected rewrites are written out by hand; a citation
``docs/papers/KEY.md §N`` must name a heading (or a numbered item of a heading) that exists in
that document, so a reader can follow it.
"""

# rewrite_citations: skip  (this file quotes the old citations on purpose)
from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAPERS = ("gao2021", "wang2024", "auv2019", "ptsmc2025", "zhao2010")


def _tool():
    spec = importlib.util.spec_from_file_location("rewrite_citations", ROOT / "tools" / "rewrite_citations.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def sections(md: str) -> set[str]:
    """Section numbers of a document: its numbered headings, plus ``H.k`` for item ``k.`` of a
    numbered list under heading ``H`` (so "finding 6 of §0" is ``0.6``)."""
    out: set[str] = set()
    current = None
    for line in md.splitlines():
        h = re.match(r"^#+\s+(?:R)?(\d+(?:\.\d+)*)\.?\s", line)
        if h:
            current = h.group(1)
            out.add(current)
            continue
        item = re.match(r"^\s*(\d+)\.\s", line)
        if item and current is not None:
            out.add(f"{current}.{item.group(1)}")
    return out


_CITE = re.compile(r"docs/papers/(\w+)\.md\s*((?:§+\s?\d+(?:\.\d+)*)(?:\s*(?:,|/|–|-|and)\s*§*\s?\d+(?:\.\d+)*(?![\d(]))*)")


def citations(text: str) -> list[tuple[str, str]]:
    """``(paper key, section)`` for every ``docs/papers/KEY.md §...`` citation in ``text``."""
    return [(m.group(1), n) for m in _CITE.finditer(text) for n in re.findall(r"\d+(?:\.\d+)*", m.group(2))]


def test_every_paper_has_its_document_and_the_index_lists_it():
    index = (DOCS / "README.md").read_text()
    for key in PAPERS:
        assert (DOCS / "papers" / f"{key}.md").is_file(), key
        assert f"papers/{key}.md" in index, key
    assert "settling-time-bounds.md" in index


@pytest.mark.parametrize("key,expected", [
    # section numbers cited by the code, with the heading they must land on (written out by hand)
    ("zhao2010", {"0", "0.4", "4.2", "5.4", "7.2", "9.2", "9.3", "9.4", "9.4.7", "10", "12"}),
    ("auv2019", {"0.3", "0.6", "3", "4", "6", "7", "10", "11", "12"}),
    ("gao2021", {"1.1", "1.2", "3", "3.3", "4", "4.1", "4.2", "6", "7", "9"}),
    ("wang2024", {"2", "3.1", "3.3", "6.1", "6.3", "7.1", "8", "11"}),
    ("ptsmc2025", {"1", "3", "4", "5", "6", "7", "9"}),
])
def test_cited_sections_exist(key, expected):
    have = sections((DOCS / "papers" / f"{key}.md").read_text())
    assert expected <= have, sorted(expected - have)
    assert "99" not in have  # the parser does not invent sections


def test_settling_time_catalogue_has_entries_1_to_15():
    rows = re.findall(r"^\|\s*(\d+)\s*\|", (DOCS / "settling-time-bounds.md").read_text(), flags=re.M)
    assert [int(r) for r in rows[:15]] == list(range(1, 16))


def test_docs_point_nowhere_outside_the_repository():
    for f in DOCS.rglob("*.md"):
        text = f.read_text()
        for bad in ("../shared", "/work/", "shared/specs", "shared/seeds", "seeds/0", "spec-00", "seed 00"):
            assert bad not in text, (f.name, bad)
        for link in re.findall(r"\]\(([^)#]+)\)", text):
            if not link.startswith("http"):
                assert (f.parent / link).resolve().is_file(), (f.name, link)


@pytest.mark.parametrize("before,after", [
    ("spec-004 §4.2", "docs/papers/zhao2010.md §4.2"),
    ("(spec-002 §0.6)", "(docs/papers/auv2019.md §0.6)"),
    ("Spec-001 §7.1: kappa", "docs/papers/wang2024.md §7.1: kappa"),
    ("spec-000 R4(b)", "docs/papers/gao2021.md R4(b)"),
    ("seed 004 FTSC", "zhao2010 FTSC"),
    ("fixed-time designs of seeds 000 and 002", "fixed-time designs of gao2021 and auv2019"),
    ("the bound providers of seeds 001-004", "the bound providers of wang2024, auv2019, ptsmc2025, zhao2010"),
    ("# Spec: shared/specs/spec-004-rftsc.md; seed: shared/seeds/004_78bcc92b06030c12.txt.", "# Spec: docs/papers/zhao2010.md"),
    ("Reconstruction: shared/specs/spec-002-ftsmdo-auv.md.", "Reconstruction: docs/papers/auv2019.md."),
    ("see ../shared/specs/settling-time-bounds.md", "see docs/settling-time-bounds.md"),
    ("catalogue entry 15 (settling-time-bounds.md)", "catalogue entry 15 (docs/settling-time-bounds.md)"),
    ("the seed's printed eps", "the paper's printed eps"),
    ("the seed lost every displayed equation", "the paper's text lost every displayed equation"),
    ("Franka Panda scenarios of issue 10.", "Franka Panda scenarios."),
    ("Figs. 2 and 4; acceptance of issue 6", "Figs. 2 and 4"),
    ('source = "issue 10 acceptance"', 'source = "acceptance criterion"'),
    ("runs from ``timebound simulate`` (issue 15, item 5).", "runs from ``timebound simulate``."),
    ("output paths (issue 15 item 6, issue 14 items 3 and 4); written", "output paths; written"),
    # left alone: a random-number seed, an API value, a path already rewritten
    ("The seed of run ``run``", "The seed of run ``run``"),
    ('``eps="seed"`` takes', '``eps="seed"`` takes'),
    ("docs/settling-time-bounds.md entry 12", "docs/settling-time-bounds.md entry 12"),
])
def test_rewrite_citations(before, after):
    tool = _tool()
    assert tool.rewrite(before) == after
    assert tool.rewrite(after) == after  # idempotent


def test_rewritten_citations_of_the_package_resolve(tmp_path):
    """After the rewrite, every ``docs/papers/KEY.md §N`` in src/ and tests/ names an existing section
    (checked on a rewritten copy; the tree itself is not touched)."""
    tool = _tool()
    docs = {k: sections((DOCS / "papers" / f"{k}.md").read_text()) for k in PAPERS}
    found, missing = 0, []
    for top in ("src", "tests", "benchmarks"):
        for f in sorted((ROOT / top).rglob("*")):
            if f.suffix not in {".py", ".toml", ".md"} or not f.is_file() or f.name == "test_docs.py":
                continue
            for key, sec in citations(tool.rewrite(f.read_text(encoding="utf-8"))):
                found += 1
                if key not in docs or sec not in docs[key]:
                    missing.append(f"{f.relative_to(ROOT)}: docs/papers/{key}.md §{sec}")
    assert found > 100  # the code does cite the documents
    assert not missing, missing


def test_check_mode_flags_outside_citations(tmp_path, capsys):
    tool = _tool()
    (tmp_path / "a.py").write_text('"""Law (17) of spec-004 §5.1; see ../shared/specs/spec-004-rftsc.md."""\n')
    (tmp_path / "b.py").write_text('"""Law (17) of docs/papers/zhao2010.md §5.1."""\n')
    assert tool.main(["--check", str(tmp_path / "b.py")]) == 0
    assert tool.main(["--check", str(tmp_path)]) == 1
    assert tool.main([str(tmp_path)]) == 0
    assert (tmp_path / "a.py").read_text() == '"""Law (17) of docs/papers/zhao2010.md §5.1; see docs/papers/zhao2010.md."""\n'
    assert tool.main(["--check", str(tmp_path)]) == 0
