"""The docs site: ``mkdocs build --strict`` passes, the pages' Python blocks run, and the built site works in a
real browser (Debian's chromium through Playwright: navigation, the API reference, the results page, search).

Without the ``docs`` extra the build tests skip, unless ``BSC_QP_REQUIRE_DOCS=1`` (CI sets it): then they fail.
The browser test skips without chromium or playwright, unless ``BSC_QP_REQUIRE_BROWSER=1``.
"""

from __future__ import annotations

import contextlib
import functools
import http.server
import os
import re
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
CHROMIUM = "/usr/bin/chromium"
#: The hand-written pages (the results reports under docs/results are generated and hold no Python blocks).
PAGES = sorted(p for p in DOCS.glob("*.md"))
BLOCKS = [(p.name, i, code) for p in PAGES for i, code in enumerate(re.findall(r"```python\n(.*?)```", p.read_text(),
                                                                                  re.S))]


def _need(module: str, env: str, why: str) -> None:
    try:
        __import__(module)
    except ImportError:
        if os.environ.get(env) == "1":
            pytest.fail(f"{module} missing and {env}=1: {why}")
        pytest.skip(f"{module} not installed ({why})")


@pytest.mark.parametrize(("page", "index", "code"), BLOCKS, ids=[f"{p}-block{i}" for p, i, _ in BLOCKS])
def test_docs_python_block_runs(page: str, index: int, code: str) -> None:
    pytest.importorskip("pymunk")  # the simulator pages' blocks run episodes
    exec(compile(code, f"docs/{page} block {index}", "exec"), {})


def test_every_page_is_in_the_nav() -> None:
    nav = (ROOT / "mkdocs.yml").read_text()
    for page in PAGES:
        assert f" {page.name}" in nav, f"docs/{page.name} is not in mkdocs.yml's nav"


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The site, built once with ``mkdocs build --strict`` (a warning fails the build)."""
    _need("mkdocs", "BSC_QP_REQUIRE_DOCS", "pip install -e '.[docs]'")
    _need("mkdocstrings", "BSC_QP_REQUIRE_DOCS", "pip install -e '.[docs]'")
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)], cwd=ROOT,
                          capture_output=True, text=True, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    warnings = [line for line in proc.stderr.splitlines() if "WARNING" in line or "ERROR" in line]
    assert proc.returncode == 0, "mkdocs build --strict failed:\n" + "\n".join(warnings or proc.stderr.splitlines())
    return out


@pytest.fixture(scope="module")
def hooks() -> Any:
    """tools/mkdocs_hooks.py, the docs site's hooks (they import mkdocs)."""
    _need("mkdocs", "BSC_QP_REQUIRE_DOCS", "pip install -e '.[docs]'")
    import importlib.util

    spec = importlib.util.spec_from_file_location("mkdocs_hooks", ROOT / "tools" / "mkdocs_hooks.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_committed_results_page_is_current(hooks: Any) -> None:
    """docs/results/index.md (read on the repository's web page) is what the hook builds from the committed files."""
    assert (DOCS / "results" / "index.md").read_text() == hooks.results_index(site=False), (
        "docs/results/index.md is stale: run `python tools/mkdocs_hooks.py`")


def test_every_committed_benchmark_result_records_its_command(hooks: Any) -> None:
    """Each file under benchmarks/results (a JSON's ``command``, a report's "Made by `...`" / "Command: `...`")
    names the command that made it, so the results page never says "not recorded"."""
    missing = [rel for rel, _, command in hooks._bench_entries() if not command]
    assert not missing, f"no command recorded in benchmarks/results/{missing}"


#: A table cell that is a measured number: digits first (``103.2``, ``5/8``, ``**0**``, ``~40 %``, ``1.4 (1.4-17.9)``).
_NUMBER_CELL = re.compile(r"^[*~<>]*[-+]?\d")
#: A p-value typed into prose (``p = 2e-20``, ``p < 0.001``).
_P_VALUE = re.compile(r"\bp [=<] ?\d")


def _outside_code(text: str) -> list[tuple[int, str]]:
    """(line number, line) of a page outside fenced code blocks, inline code removed."""
    out, fenced = [], False
    for i, line in enumerate(text.splitlines(), 1):
        if line.lstrip().startswith("```"):
            fenced = not fenced
        elif not fenced:
            out.append((i, re.sub(r"`[^`]*`", "`...`", line)))
    return out


def hand_typed_results(text: str) -> list[str]:
    """Where a hand-written page holds measured numbers of its own: a table row whose cell is a number (a header
    row excepted), or a p-value in prose. Tables generated from result files go in as ``<!-- results: NAME -->``."""
    found, header = [], True
    for i, line in _outside_code(text):
        if not line.lstrip().startswith("|"):
            header = True
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if header or all(set(c) <= set("-: ") for c in cells):
            header = False
            continue
        found += [f"line {i}: table cell {c!r}" for c in cells if _NUMBER_CELL.match(c)]
    found += [f"line {i}: p-value in prose" for i, line in _outside_code(text) if _P_VALUE.search(line)]
    return found


@pytest.mark.parametrize("page", [p.name for p in PAGES])
def test_hand_written_pages_type_no_results(page: str) -> None:
    """Measured numbers appear once, generated from the committed result files (issue 18): a page that needs a
    result table puts a ``<!-- results: NAME -->`` marker (tools/mkdocs_hooks.py TABLES) or links the report."""
    found = hand_typed_results((DOCS / page).read_text())
    assert not found, f"docs/{page} types results by hand: {found}"
    typed = "\n\n| a | b |\n|---|---|\n| x | 103.2 |\n\n"  # the check finds a table typed into the same page
    assert hand_typed_results((DOCS / page).read_text().replace("\n\n", typed, 1))


def test_result_markers_expand_to_tables_that_name_their_command(hooks: Any) -> None:
    """Every marker of the hand-written pages names a table; each expands to a table and a "Made by `command`"
    line, and every table the hook offers is used by a page."""
    used: set[str] = set()
    for page in PAGES:
        text = page.read_text()
        names = hooks.MARKER.findall(text)
        used.update(names)
        expanded = rest = hooks.expand_results(text)
        assert not hooks.MARKER.search(expanded)
        for name in names:
            block = "\n".join(hooks.TABLES[name]())
            assert block in expanded and re.search(r"^\|---", block, re.M), (page.name, name)
            assert re.search(r"Made by `(python|bsc-qp) [^`]+`", block), (page.name, name)
            rest = rest.replace(block, "")
        assert not hand_typed_results(rest), page.name  # the numbers of the page are its generated tables'
    assert used == set(hooks.TABLES), f"tables no page uses: {set(hooks.TABLES) - used}"


def test_a_result_file_without_a_command_makes_no_table(hooks: Any, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "bench_osqp.json").write_text('{"results": {"ticks": 1, "max_command_difference": 0.0}}')
    monkeypatch.setattr(hooks, "BENCH", tmp_path)
    with pytest.raises(hooks.MissingCommand, match="bench_osqp.json records no command"):
        hooks.expand_results("<!-- results: osqp -->")
    with pytest.raises(KeyError):
        hooks.expand_results("<!-- results: no-such-table -->")


def test_site_builds_with_api_and_results(site: Path) -> None:
    api = (site / "api" / "core" / "index.html").read_text()
    assert 'id="bsc_qp.controller.SharedController"' in api  # a class rendered from its docstring
    assert ":class:`" not in api and ":mod:`" not in api  # reST roles rendered (tools/griffe_rst.py)
    # the input policy's one table (bsc_qp.inputs' docstring, a reST table) is an HTML table on the API page
    inputs = api[api.index('id="bsc_qp.inputs"'):]
    assert re.search(r"<table>.*?<code>obstacle_velocities</code>.*?</table>", inputs, re.S)
    assert "=====" not in inputs[:inputs.index('id="bsc_qp.inputs.TickInputs"')]
    results = (site / "results" / "index.html").read_text()
    for folder in sorted(p for p in (DOCS / "results").iterdir() if (p / "runs.csv").is_file()):
        assert f"--out docs/results/{folder.name}</code>" in results, folder.name  # each table names its command
    assert (site / "results" / "benchmarks" / "control" / "index.html").is_file()
    concepts = (site / "concepts" / "index.html").read_text()  # the generated tables are in the built page
    assert re.search(r"<table>.*?<code>qp</code> / <code>scan180</code>.*?</table>\s*<p>Made by <code>python "
                     r"benchmarks/bench_tick.py", concepts, re.S)
    assert "<!-- results:" not in concepts
    assert (site / "results" / "benchmarks" / "control_box.png").is_file()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:  # noqa: A002 (the base class's name)
        pass


@contextlib.contextmanager
def _serve(folder: Path) -> Iterator[str]:
    handler = functools.partial(_QuietHandler, directory=str(folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


def test_site_in_a_real_browser(site: Path) -> None:
    """Home -> nav -> API reference; the results table; search finds a word of the studies page; no page error,
    no broken image, and no request leaves 127.0.0.1 (the site works offline)."""
    if not Path(CHROMIUM).is_file():
        if os.environ.get("BSC_QP_REQUIRE_BROWSER") == "1":
            pytest.fail(f"{CHROMIUM} missing and BSC_QP_REQUIRE_BROWSER=1")
        pytest.skip(f"{CHROMIUM} not found (apt-get install chromium)")
    _need("playwright.sync_api", "BSC_QP_REQUIRE_BROWSER", "pip install -e '.[test]'")
    from playwright.sync_api import sync_playwright

    errors: list[str] = []
    outside: list[str] = []
    with _serve(site) as url, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--headless", "--no-sandbox", "--disable-gpu"])
        try:
            page = browser.new_page()
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
            page.on("request", lambda req: outside.append(req.url) if not req.url.startswith(url) else None)
            page.goto(url + "/")
            assert "bsc_qp" in page.title()
            page.locator("nav.md-nav--primary").get_by_role("link", name="Simulator", exact=True).first.click()
            page.wait_for_url(re.compile(r".*/simulator/$"))
            assert page.locator("h1").first.inner_text().startswith("The simulator")
            images = page.eval_on_selector_all("article img", "els => els.map(e => [e.src, e.naturalWidth])")
            assert images and all(width > 0 for _, width in images), images
            page.goto(url + "/api/core/")
            assert page.locator("[id='bsc_qp.controller.SharedController']").count() == 1
            page.goto(url + "/results/")
            table = page.locator("article table").first
            assert table.locator("th").first.inner_text() == "controller"
            assert page.locator("article code", has_text="bsc-qp study validation").count() >= 1
            page.goto(url + "/studies/")
            page.keyboard.press("s")  # Material's shortcut opens the search box
            page.locator("input.md-search__input").fill("Wilcoxon")
            hits = page.locator(".md-search-result__item")
            hits.first.wait_for(timeout=15_000)
            assert hits.count() >= 1
        finally:
            browser.close()
    assert not errors, errors
    assert not outside, outside
