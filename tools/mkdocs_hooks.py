"""mkdocs hooks of the documentation site (mkdocs.yml ``hooks``).

* The home page ``index.md`` is the repository's README.md, with its links into ``docs/``
  made relative to the site (``docs/blocks.md`` -> ``blocks.md``), so the getting-started
  text is written once.
* ``docs/README.md`` (the index of the paper documents, which GitHub shows for the folder)
  is published as ``documents.md`` instead of competing with the home page.
"""

from __future__ import annotations

import re
from pathlib import Path

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[1]


def readme_page() -> str:
    """README.md as the site's home page: ``](docs/...)`` links made relative to ``docs/``."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.sub(r"\]\(docs/", "](", text)


def on_files(files: Files, config) -> Files:
    docs_readme = files.get_file_from_path("README.md")
    if docs_readme is not None:
        files.remove(docs_readme)
        files.append(File.generated(config, "documents.md", content=Path(docs_readme.abs_src_path).read_text(encoding="utf-8")))
    files.append(File.generated(config, "index.md", content=readme_page()))
    return files
