"""The documentation site builds in strict mode, and its home page renders in a browser with the
code example and a figure.

``mkdocs build --strict`` (mkdocs.yml) fails on any warning: a broken link or anchor, a page
left out of the navigation. The built home page is then loaded in headless Chromium, and the
DOM it renders must hold README.md's Python example and an ``<img>`` whose file is a PNG in the
site. Skipped, with the reason, without mkdocs (``pip install -e '.[docs]'``, or ``make docs``)
or without Chromium.
"""

from __future__ import annotations

import html.parser
import importlib.util
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NAV_PAGES = ["index.html", "scenario-schema/index.html", "blocks/index.html", "campaign-schema/index.html", "study-schema/index.html",
             "documents/index.html", "settling-time-bounds/index.html", "certify/index.html", "api/index.html",
             "contributing/index.html"] + [f"papers/{p.stem}/index.html" for p in sorted((ROOT / "docs/papers").glob("*.md"))]


def _mkdocs() -> list[str] | None:
    if importlib.util.find_spec("mkdocs") is not None:
        return [sys.executable, "-m", "mkdocs"]
    exe = shutil.which("mkdocs")
    return [exe] if exe else None


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    cmd = _mkdocs()
    if cmd is None:
        pytest.skip("mkdocs is not installed (pip install -e '.[docs]', or make docs)")
    out = tmp_path_factory.mktemp("site")
    run = subprocess.run([*cmd, "build", "--strict", "--site-dir", str(out)], cwd=ROOT, capture_output=True, text=True,
                         env={"PATH": "/usr/bin:/bin", "HOME": str(Path.home()), "NO_MKDOCS_2_WARNING": "1"}, timeout=300)
    if "Unrecognised theme name: 'material'" in run.stderr:
        pytest.skip("mkdocs is installed but mkdocs-material is not (pip install -e '.[docs]')")
    assert run.returncode == 0, run.stderr[-3000:]
    assert "WARNING" not in run.stderr, run.stderr[-3000:]
    return out


def test_strict_build_has_every_page_of_the_nav(site):
    missing = [p for p in NAV_PAGES if not (site / p).is_file()]
    # every page named in mkdocs.yml's nav is one of NAV_PAGES, and the other way round
    nav = re.findall(r"^\s+- [^:]+: (\S+\.md)\s*$", (ROOT / "mkdocs.yml").read_text(), flags=re.M)
    built = sorted("index.html" if m == "index.md" else m[: -len(".md")] + "/index.html" for m in nav)
    assert not missing and built == sorted(NAV_PAGES) and len(NAV_PAGES) >= 12
    # the generated reference pages are on the site with their content
    assert "computed_torque_pd" in (site / "blocks/index.html").read_text()
    assert "divergence_factor" in (site / "scenario-schema/index.html").read_text()
    # the API reference is rendered from the docstrings: the protocol methods and their sections
    api = (site / "api/index.html").read_text()
    for anchor in ("timebound.sim.simulate.simulate_batch", "timebound.controllers.base.AbstractController.control",
                   "timebound.observers.base.AbstractObserver.estimate", "timebound.scenarios.registry.register_block",
                   "timebound.guarantee.Guarantee", "timebound.verify.runner.run_verify", "timebound.verify.falsify.run_falsify",
                   "timebound.tune.study.run_tune", "timebound.export.export_scenario", "timebound.verify.spec.VerifySpec"):
        assert f'id="{anchor}"' in api, anchor
    assert "disturbance_rate_bound" in (site / "study-schema/index.html").read_text()
    assert "explain_max" in (site / "campaign-schema/index.html").read_text()
    assert ":func:<code>" not in api and ":class:<code>" not in api


class _Dom(html.parser.HTMLParser):
    """The text of every ``<pre>`` block and the ``src`` of every ``<img>`` of a page."""

    def __init__(self):
        super().__init__()
        self.pre: list[str] = []
        self.images: list[str] = []
        self._depth = 0

    def handle_starttag(self, tag, attrs):
        if tag == "pre":
            self._depth += 1
            self.pre.append("")
        elif tag == "img":
            self.images.append(dict(attrs).get("src", ""))

    def handle_endtag(self, tag):
        if tag == "pre":
            self._depth -= 1

    def handle_data(self, data):
        if self._depth:
            self.pre[-1] += data


def _chromium() -> str | None:
    return next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)


def test_home_page_renders_with_the_code_example_and_a_figure(site, tmp_path):
    browser = _chromium()
    if browser is None:
        pytest.skip("no Chromium on PATH (apt-get install chromium) for the rendering check")
    page = site / "index.html"
    run = subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", f"--user-data-dir={tmp_path / 'profile'}",
         "--virtual-time-budget=5000", "--dump-dom", page.as_uri()],
        capture_output=True, text=True, timeout=120,
    )
    assert run.returncode == 0 and "</html>" in run.stdout, run.stderr[-2000:]
    dom = _Dom()
    dom.feed(run.stdout)
    code = [t for t in dom.pre if "import timebound as tb" in t]
    assert code, f"no <pre> with the README's example among {len(dom.pre)} blocks"
    assert "tb.simulate(loop" in code[0] and "class MyPD(tb.AbstractController)" in code[0]
    figures = [src for src in dom.images if src.endswith(".png")]
    assert figures, dom.images
    png = (site / figures[0]).resolve()
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", figures[0]
