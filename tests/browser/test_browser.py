"""The documentation site and the report of ``cruise-smc reproduce`` work without a network.

Two kinds of check:

* a scan of every page of the built site (``docs/_build/html``) for scripts, styles, fonts,
  images or frames loaded from an ``http(s)`` host (links to other sites are fine: a reader
  follows them, the page does not load them);
* a real browser (Debian's ``chromium``, driven by Playwright for Python) that opens a few
  built pages and ``report.html`` with every request outside the folder they were written to
  refused. It checks that the mathematics is typeset by MathJax (``mjx-container`` elements, no
  TeX error, no raw ``\\[`` or ``\\(`` left in the visible text, no display equation cut off
  at the column's edge), that every image loads, that no request was refused or failed and no
  script error was raised; and it saves screenshots of each page (in
  ``docs/_build/screenshots/``, or ``$CRUISE_SMC_SCREENSHOTS``).

Without the built site, Playwright or chromium these tests are skipped, saying why; with
``CRUISE_SMC_REQUIRE_BROWSER=1`` (as ``.ci/run`` sets it, after building the site) that is a
failure instead. ``$CRUISE_SMC_DOCS_HTML`` points at another built site, ``$CRUISE_SMC_CHROMIUM``
at another chromium.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from html.parser import HTMLParser
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[2]
SITE = Path(os.environ.get("CRUISE_SMC_DOCS_HTML", ROOT / "docs" / "_build" / "html"))
SHOTS = Path(os.environ.get("CRUISE_SMC_SCREENSHOTS", ROOT / "docs" / "_build" / "screenshots"))
REQUIRE = os.environ.get("CRUISE_SMC_REQUIRE_BROWSER") == "1"
#: Chromium and the built site: the slow tier (``.ci/run`` runs these after the docs build).
pytestmark = pytest.mark.slow

#: The pages opened in the browser: (page, what it must show).
PAGES = {
    "index.html": "text",
    "theory/basins.html": "display math",
    "tutorials/first_trajectory.html": "figure",
    "tutorials/explorer.html": "figure",
    "api/cruise_smc.html": "api",
}


def _unavailable(reason: str) -> None:
    """Skip, or fail under ``CRUISE_SMC_REQUIRE_BROWSER=1``."""
    if REQUIRE:
        pytest.fail(f"{reason} (and CRUISE_SMC_REQUIRE_BROWSER=1 requires these tests)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def site() -> Path:
    """The built site (requested before ``browser``, so that without it no browser starts)."""
    if not (SITE / "index.html").is_file():
        _unavailable(
            f"no built documentation site at {SITE} "
            "(python -m sphinx -W --keep-going -b html docs docs/_build/html)"
        )
    return SITE


# -- the static scan ------------------------------------------------------------------------
# The attributes through which a page loads something (rather than links to it).
_LOADS = {
    "script": ("src",),
    "img": ("src", "srcset"),
    "source": ("src", "srcset"),
    "iframe": ("src",),
    "frame": ("src",),
    "embed": ("src",),
    "object": ("data",),
    "video": ("src", "poster"),
    "audio": ("src",),
    "track": ("src",),
    "input": ("src",),
}
# <link rel=...> values that make the browser fetch the target (stylesheet, font, icon, ...).
_LINK_FETCHES = {
    "stylesheet",
    "preload",
    "prefetch",
    "modulepreload",
    "icon",
    "shortcut",
    "apple-touch-icon",
    "manifest",
    "preconnect",
    "dns-prefetch",
}
_CSS_URL = re.compile(r"""(?:url\(\s*|@import\s+)['"]?\s*((?:https?:)?//[^'")\s]+)""", re.I)


def _external(url: str) -> bool:
    url = url.strip()
    return url.startswith("//") or urlsplit(url).scheme.lower() in ("http", "https")


class _Loads(HTMLParser):
    """The external URLs an HTML page loads: (what, url)."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.found: list[tuple[str, str]] = []
        self._in_style = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = {k: v or "" for k, v in attrs}
        names: tuple[str, ...] = _LOADS.get(tag, ())
        if tag == "link" and set(values.get("rel", "").lower().split()) & _LINK_FETCHES:
            names = ("href", "imagesrcset")
        for name in names:
            value = values.get(name, "")
            # A srcset is "url descriptor, url descriptor, ...".
            urls = (
                [c.split()[0] for c in value.split(",") if c.strip()]
                if "srcset" in name
                else [value]
            )
            self.found += [(f"<{tag} {name}>", url) for url in urls if url and _external(url)]
        if "style" in values:
            self.found += [(f"<{tag} style>", u) for u in _CSS_URL.findall(values["style"])]
        self._in_style = tag == "style"

    def handle_endtag(self, tag: str) -> None:
        if tag == "style":
            self._in_style = False

    def handle_data(self, data: str) -> None:
        if self._in_style:
            self.found += [("<style>", u) for u in _CSS_URL.findall(data)]


def external_loads(folder: Path) -> list[str]:
    """Every external script, style, font, image or frame loaded by the HTML and CSS files
    under ``folder``, as ``"file: what url"``."""
    problems = []
    for path in sorted(folder.rglob("*.html")):
        parser = _Loads()
        parser.feed(path.read_text(encoding="utf-8", errors="replace"))
        parser.close()
        rel = path.relative_to(folder).as_posix()
        problems += [f"{rel}: {what} {url}" for what, url in parser.found]
    for path in sorted(folder.rglob("*.css")):
        rel = path.relative_to(folder).as_posix()
        text = path.read_text(encoding="utf-8", errors="replace")
        problems += [f"{rel}: css {url}" for url in _CSS_URL.findall(text)]
    return problems


def test_the_scan_finds_external_scripts_styles_and_fonts(tmp_path: Path) -> None:
    (tmp_path / "a.html").write_text(
        "<html><head>"
        '<script src="https://cdn.example.org/mathjax.js"></script>'
        '<link rel="stylesheet" href="//fonts.example.org/css">'
        '<link rel="canonical" href="https://example.org/a.html">'
        "<style>@font-face{src:url('https://fonts.example.org/f.woff2')}</style>"
        '</head><body><a href="https://example.org">a link, not a load</a>'
        '<img src="local.png"><img srcset="x.png 1x, http://img.example.org/y.png 2x">'
        "</body></html>",
        encoding="utf-8",
    )
    (tmp_path / "s.css").write_text('@import "https://example.org/more.css";', encoding="utf-8")
    assert external_loads(tmp_path) == [
        "a.html: <script src> https://cdn.example.org/mathjax.js",
        "a.html: <link href> //fonts.example.org/css",
        "a.html: <style> https://fonts.example.org/f.woff2",
        "a.html: <img srcset> http://img.example.org/y.png",
        "s.css: css https://example.org/more.css",
    ]


def test_no_page_of_the_built_site_loads_anything_external(site: Path) -> None:
    assert len(list(site.rglob("*.html"))) > 10
    problems = external_loads(site)
    assert not problems, "the built site loads from the network:\n" + "\n".join(problems)


# The served MathJax (an incremental build appends Sphinx's ?v=checksum).
_MATHJAX_SCRIPT = re.compile(r'<script[^>]* src="(\.\./)*_static/mathjax/tex-chtml\.js(\?v=\w+)?"')


def test_every_built_page_with_math_loads_the_served_mathjax(site: Path) -> None:
    """Also the pages whose math is only in the navigation (a theory page's title)."""
    missing = [
        path.relative_to(site).as_posix()
        for path in sorted(site.rglob("*.html"))
        if 'class="math' in (text := path.read_text(encoding="utf-8"))
        and not _MATHJAX_SCRIPT.search(text)
    ]
    assert (site / "_static" / "mathjax" / "tex-chtml.js").is_file()
    assert not missing, "pages with math but without MathJax: " + ", ".join(missing)


# -- the browser ----------------------------------------------------------------------------
def _chromium() -> str:
    found = os.environ.get("CRUISE_SMC_CHROMIUM") or next(
        filter(None, (shutil.which(n) for n in ("chromium", "chromium-browser"))), None
    )
    if not found:
        _unavailable("no chromium on PATH (apt-get install -y chromium)")
    assert found is not None
    return found


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """Headless chromium under Playwright (its own browser download is not used)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("playwright is not installed (pip install -e '.[browser]')")
    executable = _chromium()
    with sync_playwright() as p:
        launched = p.chromium.launch(executable_path=executable, headless=True)
        try:
            yield launched
        finally:
            launched.close()


@dataclass
class Visit:
    """What one page did in the browser."""

    refused: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    facts: dict[str, Any] = field(default_factory=dict)

    def problems(self) -> list[str]:
        f = self.facts
        out = [f"refused request outside the folder: {u}" for u in self.refused]
        out += [f"failed request: {u}" for u in self.failed]
        out += [f"script error: {e}" for e in self.errors]
        if f["math"] and f["typeset"] < f["math"]:
            out.append(f"{f['math'] - f['typeset']} of {f['math']} math elements not typeset")
        if f["merror"]:
            out.append(f"{f['merror']} MathJax errors (mjx-merror)")
        out += [f"raw TeX in the visible text: {t!r}" for t in f["raw"]]
        out += [f"image not loaded: {s}" for s in f["broken"]]
        out += [f"display math wider than its block, cut off: {t!r}" for t in f["clipped"]]
        return out


# Runs in the page once it has loaded: waits for MathJax (when the page has it) and for every
# image and font, then reports what is on the page.
_FACTS = r"""
async () => {
  for (const img of document.images) img.loading = "eager";
  if (window.MathJax && MathJax.startup && MathJax.startup.promise) {
    await MathJax.startup.promise;
  }
  await Promise.all([...document.images].map((i) => i.decode().catch(() => null)));
  await document.fonts.ready;
  const maths = [...document.querySelectorAll(".math")];
  const text = document.body.innerText;
  const raw = [];
  for (const pattern of [/\\\[/g, /\\\(/g, /\\begin\{/g, /\$\$/g]) {
    for (const m of text.matchAll(pattern)) {
      raw.push(text.slice(Math.max(0, m.index - 30), m.index + 50));
    }
  }
  return {
    mathjax: Boolean(window.MathJax && MathJax.version),
    math: maths.length,
    display: document.querySelectorAll("div.math").length,
    typeset: maths.filter((m) => m.querySelector("mjx-container")).length,
    containers: document.querySelectorAll("mjx-container").length,
    merror: document.querySelectorAll("mjx-merror").length,
    raw: raw.slice(0, 5),
    images: document.images.length,
    broken: [...document.images]
      .filter((i) => !(i.complete && i.naturalWidth > 0))
      .map((i) => i.getAttribute("src")),
    clipped: [...document.querySelectorAll("div.math")]
      .filter((d) => {
        const c = d.querySelector("mjx-container");
        const scrolls = ["auto", "scroll"].includes(getComputedStyle(d).overflowX);
        return c && c.scrollWidth > d.clientWidth + 1 && !scrolls;
      })
      .map((d) => d.textContent.trim().slice(0, 60)),
    api: document.querySelectorAll("dl.py").length,
    height: document.documentElement.scrollHeight,
  };
}
"""


def visit(browser: Any, folder: Path, page_name: str, shots: Path, shot: str) -> Visit:
    """Open ``folder/page_name`` (a ``file://`` URL) with every request outside ``folder``
    refused; save in ``shots`` the screenshots ``shot.png`` (the top of the page) and, when the
    page has them, ``shot-math.png`` and ``shot-figure.png`` (its first display math and
    first image)."""
    inside = folder.resolve().as_uri() + "/"
    seen = Visit()
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    context.set_default_timeout(60_000)

    def route(r: Any) -> None:
        url = r.request.url
        if url.startswith(inside) or url.startswith(("data:", "blob:", "about:")):
            r.continue_()
        else:
            seen.refused.append(url)
            r.abort("blockedbyclient")

    context.route("**/*", route)
    try:
        page = context.new_page()
        page.on(
            "requestfailed",
            lambda req: (
                None
                if req.url in seen.refused
                else seen.failed.append(f"{req.url} ({req.failure})")
            ),
        )
        page.on("pageerror", lambda exc: seen.errors.append(str(exc)))
        page.on(
            "console",
            lambda msg: seen.errors.append(f"console: {msg.text}") if msg.type == "error" else None,
        )
        page.goto((folder / page_name).resolve().as_uri(), wait_until="load")
        seen.facts = page.evaluate(_FACTS)
        shots.mkdir(parents=True, exist_ok=True)
        height = min(seen.facts["height"], 2400)
        page.screenshot(
            path=shots / f"{shot}.png",
            full_page=True,
            clip={"x": 0, "y": 0, "width": 1280, "height": height},
        )
        for what, selector in (("math", "div.math"), ("figure", "img")):
            target = page.locator(f"article {selector}, body > {selector}").first
            if target.count():
                target.scroll_into_view_if_needed()
                page.evaluate("() => window.scrollBy(0, -200)")
                page.screenshot(path=shots / f"{shot}-{what}.png")
    finally:
        context.close()
    return seen


def _shot_name(page_name: str) -> str:
    return page_name.removesuffix(".html").replace("/", "-")


@pytest.mark.parametrize("page_name", list(PAGES))
def test_built_page_renders_offline_in_chromium(site: Path, browser: Any, page_name: str) -> None:
    seen = visit(browser, site, page_name, SHOTS, _shot_name(page_name))
    problems = seen.problems()
    assert not problems, f"{page_name} (screenshots in {SHOTS}):\n" + "\n".join(problems)
    facts = seen.facts
    kind = PAGES[page_name]
    if kind == "display math":
        assert facts["mathjax"], "MathJax did not run"
        assert facts["display"] > 0 and facts["containers"] >= facts["math"] > 0, facts
    elif kind == "figure":
        assert facts["images"] > 0, facts
    elif kind == "api":
        assert facts["api"] > 10, facts


def test_the_browser_check_sees_untypeset_math_and_refused_requests(
    browser: Any, tmp_path: Path
) -> None:
    """The page checks fail on a page whose MathJax comes from the network."""
    (tmp_path / "bad.html").write_text(
        "<!DOCTYPE html><html><head>"
        '<script src="https://cdn.jsdelivr.net/npm/mathjax@4/tex-mml-chtml.js"></script>'
        '</head><body><div class="math">\\[x^2\\]</div><img src="missing.png"></body></html>',
        encoding="utf-8",
    )
    problems = visit(browser, tmp_path, "bad.html", tmp_path, "bad").problems()
    assert any(p.startswith("refused request outside the folder: https://cdn.") for p in problems)
    assert "1 of 1 math elements not typeset" in problems
    assert any(p.startswith("raw TeX in the visible text: '\\\\[x^2") for p in problems)
    assert "image not loaded: missing.png" in problems
    assert any(p.startswith("failed request: file://") for p in problems)
    assert (tmp_path / "bad.png").is_file()


def test_the_browser_check_sees_display_math_cut_off(
    site: Path, browser: Any, tmp_path: Path
) -> None:
    """A display equation wider than its block is a problem unless the block scrolls."""
    shutil.copytree(site / "_static" / "mathjax", tmp_path / "mathjax")
    wide = "\\[" + " + ".join(f"x_{{{i}}}^2" for i in range(60)) + "\\]"
    for overflow, cut in (("visible", True), ("auto", False)):
        (tmp_path / f"{overflow}.html").write_text(
            '<!DOCTYPE html><html><head><script defer src="mathjax/tex-chtml.js"></script>'
            f"<style>div.math{{width:300px;overflow-x:{overflow}}}</style></head>"
            f'<body><div class="math">{wide}</div></body></html>',
            encoding="utf-8",
        )
        problems = visit(browser, tmp_path, f"{overflow}.html", tmp_path, overflow).problems()
        assert any(p.startswith("display math wider than its block") for p in problems) == cut
        assert all(p.startswith("display math wider than its block") for p in problems)


def test_reproduce_report_renders_offline_in_chromium(browser: Any, tmp_path: Path) -> None:
    """``report.html`` of ``cruise-smc reproduce --quick`` loads nothing from outside its
    folder, shows its figures and no raw TeX."""
    out = tmp_path / "results"
    script = shutil.which("cruise-smc", path=str(Path(sys.executable).parent))
    assert script is not None, "the cruise-smc script is not installed (pip install -e .)"
    proc = subprocess.run(
        [script, "reproduce", "--quick", "--no-progress", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert not external_loads(out)
    seen = visit(browser, out, "report.html", SHOTS, "report")
    problems = seen.problems()
    assert not problems, f"report.html (screenshots in {SHOTS}):\n" + "\n".join(problems)
    figures = len(list(out.glob("*.png")))
    assert seen.facts["images"] == figures > 0, (seen.facts, figures)
