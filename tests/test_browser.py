"""The built book in a real browser: every page of the table of contents loads in headless Chromium with no
console error, no failed request, nothing fetched from another host, every image drawn, every formula typeset,
every internal link pointing at a page and an anchor that exist, nothing cut off at the column's edge (no code
block or displayed equation of the article wider than its box, at a 1280 px window), and no bookkeeping (``glue(``,
``plt.close(``, temporary folders) in a code cell a reader can see. A screenshot of the top of each page goes to
``_build/screenshots/``.

The HTML is rebuilt (``jupyter-book build . -W -n``) unless ``_build/html`` is newer than every source; the
notebooks then come from the execution cache that the chapters' nbval run has just filled (see ``conftest.py``).
Set ``RLCOURSE_BOOK_HTML`` to test another build. Chromium is Debian's ``chromium`` package, driven by
Playwright; without it, the test is skipped and says how to install it.
"""

from __future__ import annotations

import functools
import html.parser
import http.server
import os
import pathlib
import shutil
import subprocess
import sys
import threading
import urllib.parse

import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parent.parent
HTML = pathlib.Path(os.environ.get("RLCOURSE_BOOK_HTML", ROOT / "_build" / "html"))
SCREENSHOTS = ROOT / "_build" / "screenshots"
SOURCES = [ROOT / "_config.yml", ROOT / "_toc.yml", ROOT / "references.bib", ROOT / "benchmarks" / "RESULTS.md",
           *ROOT.glob("book/*.md"), *ROOT.glob("rlcourse/**/*.py"), *ROOT.glob("_ext/*.py"), *ROOT.glob("_static/*")]
SCREENSHOT_HEIGHT = 10_000
"""Pixels of a page the screenshot keeps: the API page is over 120,000 px tall, and a full-page screenshot of it
cost more than the rest of its test."""
BOOKKEEPING = ("glue(", "plt.close(", "tempfile", "TemporaryDirectory")
"""What no code cell a reader can see may show (``hide-input`` cells count: one click shows them)."""


def toc_pages() -> list[str]:
    """The book's pages in table-of-contents order, as paths of HTML files relative to the build."""
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text())
    files = [toc["root"]]
    for part in toc.get("parts", []):
        files += [chapter["file"] for chapter in part["chapters"]]
    return [f"{f}.html" for f in files]


def chromium_path() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


def build_is_fresh() -> bool:
    index = HTML / toc_pages()[0]
    return index.exists() and index.stat().st_mtime > max(p.stat().st_mtime for p in SOURCES)


@pytest.fixture(scope="module")
def site(executed_chapters):
    """The built book served on localhost: yields its base URL. Built after the run's chapters have finished
    (``executed_chapters``, in ``conftest.py``), from their outputs in the execution cache."""
    if "RLCOURSE_BOOK_HTML" not in os.environ and not build_is_fresh():
        # The jupyter-book script of this environment (the package has no ``python -m`` entry point).
        jupyter_book = pathlib.Path(sys.executable).with_name("jupyter-book")
        subprocess.run([str(jupyter_book) if jupyter_book.exists() else "jupyter-book", "build", str(ROOT), "-W", "-n",
                        "--keep-going"], check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    handler = functools.partial(QuietHandler, directory=str(HTML))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):  # noqa: A002 - the base class's signature
        pass


@pytest.fixture(scope="module")
def browser():
    path = chromium_path()
    if path is None:
        pytest.skip("Chromium is not installed, so the browser test cannot run: install Debian's package with "
                    "`apt-get install chromium` (.ci/run does this) and run pytest again")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=path, args=["--no-sandbox", "--disable-gpu"])
        try:
            yield browser
        finally:
            browser.close()


class Links(html.parser.HTMLParser):
    """The ``href`` of every ``<a>`` and every ``id`` in a page."""

    def __init__(self):
        super().__init__()
        self.hrefs, self.ids = [], set()

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if "id" in attrs:
            self.ids.add(attrs["id"])
        if tag == "a" and attrs.get("href"):
            self.hrefs.append(attrs["href"])


@functools.lru_cache(maxsize=None)
def parse(path: pathlib.Path) -> Links:
    links = Links()
    links.feed(path.read_text(encoding="utf-8"))
    return links


def broken_links(page: str) -> list[str]:
    """Internal links of ``page`` whose file or anchor does not exist in the build."""
    broken = []
    for href in parse(HTML / page).hrefs:
        url = urllib.parse.urlparse(href)
        if url.scheme or url.netloc or href.startswith("mailto:"):
            continue  # links to other sites are not loaded; they are not tested
        target = HTML / page if not url.path else (HTML / page).parent / urllib.parse.unquote(url.path)
        target = target.resolve()
        if target.is_dir():
            target = target / "index.html"
        if not target.exists():
            broken.append(f"{href} (no such file)")
        elif url.fragment and target.suffix == ".html" and urllib.parse.unquote(url.fragment) not in parse(target).ids:
            broken.append(f"{href} (no such anchor)")
    return broken


PAGE_CHECK = """(bookkeeping) => {
    const images = [...document.querySelectorAll('img')];
    const missing = images.filter(img => !img.complete || img.naturalWidth === 0).map(img => img.src);
    const math = [...document.querySelectorAll('span.math, div.math')];
    const raw = math.filter(el => !el.querySelector('mjx-container')).map(el => el.textContent.slice(0, 60));
    // Folded cells and dropdowns open, as a reader who clicks sees them; then nothing may be wider than its box.
    document.querySelectorAll('details').forEach(el => { el.open = true; });
    document.querySelectorAll('.toggle-hidden').forEach(el => el.classList.remove('toggle-hidden'));
    const article = document.querySelector('article') || document.body;
    const wide = [];
    for (const pre of article.querySelectorAll('pre')) {
        if (pre.scrollWidth > pre.clientWidth + 1) {
            const line = pre.textContent.split('\\n').reduce((a, b) => (b.length > a.length ? b : a), '');
            wide.push(`code block ${pre.scrollWidth} px in ${pre.clientWidth} px: ${line.trim().slice(0, 70)}`);
        }
    }
    for (const box of article.querySelectorAll('div.math mjx-container, mjx-container[display="true"]')) {
        if (box.scrollWidth > box.clientWidth + 1) {
            const items = MathJax.startup.document.getMathItemsWithin(box);
            const tex = items.length ? items[0].math : box.textContent;
            wide.push(`equation ${box.scrollWidth} px in ${box.clientWidth} px: ${tex.trim().slice(0, 70)}`);
        }
    }
    const cells = [...article.querySelectorAll('div.cell_input')].map(el => el.textContent);
    const shown = cells.flatMap(code => bookkeeping.filter(word => code.includes(word))
        .map(word => `${word} in a visible code cell: ${code.trim().split('\\n')[0].slice(0, 60)}`));
    return {images: images.length, missing, math: math.length, raw, wide: [...new Set(wide)], shown};
}"""


@pytest.mark.parametrize("page", toc_pages())
def test_page_in_a_real_browser(site, browser, page):
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    problems: list[str] = []

    def route(route):
        host = urllib.parse.urlparse(route.request.url).hostname
        if host not in ("127.0.0.1", "localhost"):
            problems.append(f"request to another host: {route.request.url}")
            route.abort()
        else:
            route.continue_()

    context.route("**/*", route)
    tab = context.new_page()
    tab.on("console", lambda msg: problems.append(f"console {msg.type}: {msg.text}")
           if msg.type == "error" else None)
    tab.on("pageerror", lambda error: problems.append(f"page error: {error}"))
    tab.on("requestfailed", lambda request: problems.append(f"failed request: {request.url}")
           if urllib.parse.urlparse(request.url).hostname in ("127.0.0.1", "localhost") else None)
    tab.on("response", lambda response: problems.append(f"HTTP {response.status}: {response.url}")
           if response.status >= 400 else None)
    try:
        tab.set_default_timeout(120_000)  # room for a slow machine (Playwright's default is 30 s)
        tab.goto(site + page, wait_until="networkidle")
        has_math = tab.evaluate("() => document.querySelectorAll('span.math, div.math').length > 0")
        if has_math:  # MathJax typesets after load: wait for it
            tab.wait_for_function("() => window.MathJax && MathJax.startup && MathJax.startup.promise",
                                  timeout=120_000)
            tab.evaluate("() => MathJax.startup.promise")
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        height = tab.evaluate("() => document.documentElement.scrollHeight")
        tab.set_viewport_size({"width": 1280, "height": min(height, SCREENSHOT_HEIGHT)})  # the top of a long page
        tab.screenshot(path=str(SCREENSHOTS / (page.replace("/", "_").removesuffix(".html") + ".png")))
        tab.set_viewport_size({"width": 1280, "height": 900})
        found = tab.evaluate(PAGE_CHECK, list(BOOKKEEPING))
    finally:
        context.close()
    problems += [f"image not drawn: {src}" for src in found["missing"]]
    problems += [f"math not typeset: {text!r}" for text in found["raw"]]
    problems += [f"broken link: {link}" for link in broken_links(page)]
    problems += [f"wider than the column: {item}" for item in found["wide"]]
    problems += found["shown"]
    assert not problems, f"{page}:\n  " + "\n  ".join(problems)
