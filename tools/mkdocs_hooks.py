"""mkdocs hooks of the documentation site (mkdocs.yml ``hooks``).

* The home page ``index.md`` is the repository's README.md, with its links into ``docs/``
  made relative to the site (``docs/blocks.md`` -> ``blocks.md``), so the getting-started
  text is written once.
* ``contributing.md`` is CONTRIBUTING.md (layers, the block catalogue and protocol, rules).
* ``docs/README.md`` (the index of the paper documents, which GitHub shows for the folder)
  is published as ``documents.md`` instead of competing with the home page.
* In the API reference (``docs/api.md``, mkdocstrings), the reST roles of the docstrings
  (``:func:`simulate```) are shown as plain code.
"""

from __future__ import annotations

import re
from pathlib import Path

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[1]


_LINK = re.compile(r"(!?)\[([^\]]*)\]\(([^)\s#]+)(#[^)\s]*)?\)")
#: top-level documents that are pages of the site
_PAGES = {"README.md": "index.md", "CONTRIBUTING.md": "contributing.md"}


def _site_link(m: re.Match) -> str:
    bang, text, target, anchor = m.group(1), m.group(2), m.group(3), m.group(4) or ""
    if re.match(r"^[a-z]+:", target):  # http:, https:, mailto:
        return m.group(0)
    if target.startswith("docs/"):
        return f"{bang}[{text}]({target[len('docs/'):]}{anchor})"
    if target in _PAGES:
        return f"{bang}[{text}]({_PAGES[target]}{anchor})"
    # a file of the repository that is not on the site (benchmarks/RESULTS.md, src/...): named, not linked
    return f"{text} (`{target}`)" if text != target else f"`{target}`"


def readme_page(name: str = "README.md") -> str:
    """A top-level document of the repository (README.md, CONTRIBUTING.md) as a site page:
    links into ``docs/`` made relative to it, links to the other top-level page kept, and a
    link to any other file of the repository shown as its path (it is not on the site)."""
    return _LINK.sub(_site_link, (ROOT / name).read_text(encoding="utf-8"))


def on_files(files: Files, config) -> Files:
    docs_readme = files.get_file_from_path("README.md")
    if docs_readme is not None:
        files.remove(docs_readme)
        files.append(File.generated(config, "documents.md", content=Path(docs_readme.abs_src_path).read_text(encoding="utf-8")))
    files.append(File.generated(config, "index.md", content=readme_page()))
    files.append(File.generated(config, "contributing.md", content=readme_page("CONTRIBUTING.md")))
    return files


_ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|obj|exc|py:\w+):(<code>)")
_TILDE = re.compile(r"<code>~(?:[\w]+\.)*([\w]+)</code>")


def on_page_content(html: str, page, config, files) -> str:
    """The package's docstrings cite names with reST roles (``:func:`simulate```), which the
    API reference renders as ``:func:<code>simulate</code>``: keep the code, drop the role,
    and show ``~a.b.C`` as ``C`` (as Sphinx does)."""
    return _TILDE.sub(r"<code>\1</code>", _ROLE.sub(r"\1", html))
