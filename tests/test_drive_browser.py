"""The browser kit in a real browser: Debian's chromium driven by Playwright (no downloaded browser).

Each test starts ``bsc-qp drive`` as a process (``--no-browser --port 0``), reads the URL it prints,
and drives the page as a participant would: keys held down, a stubbed gamepad, the questionnaire's
radio buttons. The robot's motion is checked through ``GET /api/state`` and the rows through
``runs.csv``; nothing here asserts a wall-clock duration.

Without chromium or playwright these tests skip, unless ``BSC_QP_REQUIRE_BROWSER=1`` (CI sets it):
then they fail. ``BSC_QP_SCREENSHOTS=DIR`` also writes the docs' screenshots into DIR.
"""

from __future__ import annotations

import csv
import json
import os
import re
import select
import signal
import subprocess
import sys
import time
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

CHROMIUM = "/usr/bin/chromium"
LAUNCH_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync"]
SHOTS = os.environ.get("BSC_QP_SCREENSHOTS")

#: A short straight corridor: a held arrow key reaches the finish line in about 1 s.
CORRIDOR = {
    "name": "corridor",
    "description": "test scenario: 0.5 m straight to a finish line",
    "robot": {"preset": "turtlebot2", "overrides": {}},
    "start": [0.0, 0.0, 0.0],
    "goal": [0.8, 0.0],
    "goal_radius_m": 0.3,
    "finish": {"kind": "line", "line": [[0.5, -0.7], [0.5, 0.7]]},
    "time_limit_s": 20.0,
    "route": [[0.4, 0.0], [0.8, 0.0]],
    "walls": [{"points": [[-0.6, -0.8], [1.4, -0.8], [1.4, 0.8], [-0.6, 0.8], [-0.6, -0.8]], "thickness_m": 0.1}],
    "circles": [],
    "boxes": [],
    "people": {"routes": [], "count": [0, 0]},
}


def _missing() -> str | None:
    if not Path(CHROMIUM).is_file():
        return f"{CHROMIUM} not found (apt-get install chromium)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright not installed (pip install -e '.[test]')"
    for name in ("starlette", "uvicorn", "websockets"):
        try:
            __import__(name)
        except ImportError:
            return f"{name} not installed (pip install -e '.[drive]')"
    return None


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    why = _missing()
    if why is not None:
        if os.environ.get("BSC_QP_REQUIRE_BROWSER") == "1":
            pytest.fail(f"BSC_QP_REQUIRE_BROWSER=1 but {why}")
        pytest.skip(why)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=LAUNCH_ARGS)  # a fresh profile per launch
        yield b
        b.close()


@pytest.fixture()
def page(browser: Any) -> Iterator[Any]:
    context = browser.new_context(viewport={"width": 1280, "height": 720})
    pg = context.new_page()
    yield pg
    context.close()


@pytest.fixture(scope="module")
def corridor(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("scenario") / "corridor.json"
    path.write_text(json.dumps(CORRIDOR))
    return path


class Drive:
    """A ``bsc-qp drive`` process and the URL it serves."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "bsc_qp", "drive", "--no-browser", "--port", "0", *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        ready, _, _ = select.select([self.proc.stdout], [], [], 60.0)
        line = self.proc.stdout.readline() if ready else ""
        m = re.search(r"http://127\.0\.0\.1:\d+/", line)
        if m is None:
            self.proc.kill()
            raise AssertionError(f"no URL printed: {line!r} {self.proc.stderr.read()}")
        self.url = m.group(0)

    def state(self) -> dict[str, Any]:
        with urllib.request.urlopen(self.url + "api/state", timeout=5) as res:
            return json.load(res)

    def wait(self, cond: Callable[[dict[str, Any]], bool], timeout: float = 60.0) -> dict[str, Any]:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            st = self.state()
            if cond(st):
                return st
            time.sleep(0.05)
        raise AssertionError(f"timed out waiting; state {self.state()}")

    def finish(self, timeout: float = 30.0) -> tuple[int, str, str]:
        out, err = self.proc.communicate(timeout=timeout)
        return self.proc.returncode, out, err

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.communicate(timeout=10)


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _open(page: Any, drive: Drive) -> None:
    page.goto(drive.url)
    page.wait_for_function("() => window.bscStats !== undefined && document.querySelector('#p-participant')"
                           ".textContent !== '-'")


def _page_ready(page: Any, drive: Drive) -> dict[str, Any]:
    """The server's ready screen, once the page shows it too (a key pressed before that is ignored)."""
    st = drive.wait(lambda s: s["phase"] == "ready")
    page.wait_for_function(f"() => bscStats.phase === 'ready' && bscStats.run === {st['run']}")
    return st


def _drive_run(page: Any, drive: Drive, keys: tuple[str, ...] = ("ArrowUp",)) -> dict[str, Any]:
    """From a ready screen: Enter, hold ``keys`` until the run is over; the state after it."""
    st = _page_ready(page, drive)
    page.keyboard.press("Enter")
    drive.wait(lambda s: s["phase"] == "running")
    for k in keys:
        page.keyboard.down(k)
    try:
        return drive.wait(lambda s: s["phase"] != "running" or s["run"] != st["run"])
    finally:
        for k in keys:
            page.keyboard.up(k)


def test_bad_flag_is_one_error_line_and_exit_2(tmp_path: Path) -> None:
    for args in (["--participant", "P01", "--time-limit", "-1"], ["--participant", "John Smith"],
                 ["--participant", "P01", "--protocol", "no-such-protocol"],
                 ["--participant", "P01", "--scenario", "no-such-scenario"],
                 ["--participant", "P01", "--controller", "qp:bogus"]):
        res = subprocess.run([sys.executable, "-m", "bsc_qp", "drive", "--no-browser", "--out", str(tmp_path / "x"),
                              *args], capture_output=True, text=True, timeout=60)
        assert res.returncode == 2, (args, res.stderr)
        lines = res.stderr.strip().splitlines()
        # argparse's own rejections read "bsc-qp drive: error: ...", the command's "error: ..."
        assert len(lines) == 1 and re.match(r"(bsc-qp drive: )?error: ", lines[0]), (args, res.stderr)
    assert not (tmp_path / "x" / "runs.csv").exists()


def test_done_when_command_held_arrows_drive_and_one_human_row_lands(page: Any, tmp_path: Path) -> None:
    out = tmp_path / "DIR"
    drive = Drive("--scenario", "doorway", "--controller", "qp", "--participant", "demo01", "--out", str(out),
                  "--time-limit", "8")
    try:
        _open(page, drive)
        start = _page_ready(page, drive)  # the page has drawn the ready screen
        assert page.locator("#ready").is_visible() and page.locator("canvas#map").is_visible()
        assert start["pose"] == {"x": 0.0, "y": 0.0, "theta": 0.0}
        page.keyboard.press("Enter")
        drive.wait(lambda s: s["phase"] == "running")
        page.keyboard.down("ArrowUp")
        moved = drive.wait(lambda s: s["pose"]["x"] > 0.5)
        assert moved["t"] > 0 and moved["run"] == 1
        page.keyboard.down("ArrowLeft")
        drive.wait(lambda s: s["pose"]["theta"] > 0.3)
        if SHOTS:
            page.wait_for_timeout(300)
            page.screenshot(path=str(Path(SHOTS) / "drive_view.png"))
        page.keyboard.up("ArrowLeft")
        page.keyboard.up("ArrowUp")
        code, stdout, stderr = drive.finish(timeout=40)
    finally:
        drive.kill()
    assert code == 0, stderr
    (row,) = _rows(out / "runs.csv")
    assert row["source"] == "human" and row["operator"] == "demo01" and row["scenario"] == "doorway"
    assert row["controller"] == "qp" and float(row["time_s"]) == pytest.approx(8.0)
    assert float(row["distance_m"]) > 0.5 and float(row["input_lag_p95_s"]) >= float(row["input_lag_median_s"]) >= 0
    record = out / row["path_file"].replace(".npz", ".json")
    plot = subprocess.run([sys.executable, "-m", "bsc_qp", "plot", str(record), "--out", str(tmp_path / "p.png")],
                          capture_output=True, text=True, timeout=120)
    assert plot.returncode == 0 and (tmp_path / "p.png").is_file(), plot.stderr
    assert page.locator("#complete").is_visible()


GAMEPAD_STUB = """
window.__pad = { id: "stub pad", index: 0, connected: true, mapping: "standard", timestamp: 0,
                 axes: [0, 0, 0, 0], buttons: Array.from({ length: 17 }, () => ({ pressed: false, value: 0 })) };
navigator.getGamepads = () => [window.__pad, null, null, null];
window.setPad = (axes, button0) => {
  window.__pad.axes = axes; window.__pad.buttons[0] = { pressed: !!button0, value: button0 ? 1 : 0 };
  window.__pad.timestamp = performance.now();
};
"""


def test_stubbed_gamepad_drives_through_injected_latency_and_visual_delay(page: Any, tmp_path: Path,
                                                                          corridor: Path) -> None:
    out = tmp_path / "pad"
    drive = Drive("--scenario", str(corridor), "--controller", "manual", "--participant", "pad01", "--out", str(out),
                  "--time-limit", "6", "--dead-zone", "0.2", "--end-screen", "0.2", "--delay", "1.0",
                  "--visual-delay", "0.5")
    try:
        page.add_init_script(GAMEPAD_STUB)
        _open(page, drive)
        _page_ready(page, drive)
        page.evaluate("setPad([0, 0, 0, 0], true)")  # button A starts the run
        drive.wait(lambda s: s["phase"] == "running")
        page.evaluate("setPad([0.1, -0.15, 0, 0], false)")  # inside the dead zone: no motion
        watch = page.context.new_page()  # a researcher's observer page: the same view, no input
        watch.goto(drive.url + "?observe=1")
        assert drive.wait(lambda s: s["t"] > 1.5)["drivers"] == 1  # longer than the injected latency
        page.bring_to_front()
        assert abs(drive.state()["pose"]["x"]) < 0.01
        page.evaluate("setPad([0, -1, 0, 0], false)")  # stick forward
        drive.wait(lambda s: s["pose"]["x"] > 0.2)
        assert "gamepad" in page.locator("#p-input").text_content()
        k, seen_k = page.evaluate("[bscStats.lastK, bscStats.lastSeenK]")
        assert k - seen_k == 10  # the page draws the world as it was 0.5 s (10 ticks) before
        assert watch.evaluate("bscStats.frames") > 3 and watch.locator("#observer-note").is_visible()
        watch.close()
        code, _, stderr = drive.finish(timeout=40)
    finally:
        drive.kill()
    assert code == 0, stderr
    (row,) = _rows(out / "runs.csv")
    assert row["source"] == "human" and row["controller"] == "manual" and row["success"] == "True"
    assert float(row["delay_s"]) == 1.0 and float(row["input_lag_median_s"]) >= 0
    timing = json.loads((out / row["path_file"].replace(".npz", ".json")).read_text())["timing"]
    total, beyond = timing["input_lag_total_s"], timing["input_lag_s"]
    assert len(total) >= 1
    for tot, extra in zip(total, beyond, strict=True):
        assert 1.0 - 1e-9 <= tot - extra <= 1.0 + 0.05 + 1e-9  # the injected part: within one tick of 1.0 s
        assert tot >= 0.95  # the stick's command reached the controller no earlier (clock sync error < 50 ms)


def _answer_questionnaire(page: Any, drive: Drive, values: dict[str, int]) -> None:
    drive.wait(lambda s: s["phase"] == "questionnaire")
    page.wait_for_selector("#questionnaire:not(.hidden) input[type=radio]")
    for qid, v in values.items():
        page.check(f"input[name='q-{qid}'][value='{v}']")
    if SHOTS:
        page.screenshot(path=str(Path(SHOTS) / "drive_questionnaire.png"))
    page.click("#q-submit")
    drive.wait(lambda s: s["phase"] == "complete")


def test_killed_server_or_closed_tab_resumes_and_repeats_the_run(page: Any, tmp_path: Path, corridor: Path) -> None:
    out = tmp_path / "resume"
    args = ("--protocol", "validation", "--scenario", str(corridor), "--participant", "P05", "--out", str(out),
            "--time-limit", "3", "--end-screen", "0.2")
    drive = Drive(*args)
    try:
        _open(page, drive)
        _drive_run(page, drive)  # the practice run
        st = _page_ready(page, drive)
        assert st["run"] == 2 and st["condition"] == "manual"  # P05's order starts with manual: no key, no motion
        page.keyboard.press("Enter")
        drive.wait(lambda s: s["phase"] == "running")
        context = page.context
        page.close()  # the participant closes the tab mid-run: after 1 s without a page the run is abandoned
        st = drive.wait(lambda s: s["phase"] == "ready" and s["restarts"] == 1)
        assert st["run"] == 2 and st["finished_runs"] == 1
        page = context.new_page()
        _open(page, drive)
        _page_ready(page, drive)  # the page has drawn the ready screen (the note is set with it)
        assert "interrupted" in page.locator("#ready-note").text_content()
        page.keyboard.press("Enter")
        drive.wait(lambda s: s["phase"] == "running" and s["t"] > 0.3)
    finally:
        drive.kill()  # SIGKILL mid-run: nothing is written for it
    assert len(_rows(out / "practice" / "runs.csv")) == 1 and not (out / "runs.csv").exists()
    drive = Drive(*args)
    try:
        _open(page, drive)
        st = _page_ready(page, drive)
        assert st["run"] == 2 and st["restarts"] == 2
        assert "interrupted" in page.locator("#ready-note").text_content()
        _drive_run(page, drive)
        assert _page_ready(page, drive)["run"] == 3
    finally:
        drive.kill()
    (row,) = _rows(out / "runs.csv")
    assert row["order"] == "1" and row["restarts"] == "2" and row["operator"] == "P05" and row["success"] == "True"
    log = [json.loads(x) for x in (out / "drive" / "P05.log.jsonl").read_text().splitlines()]
    reasons = [e["reason"] for e in log if e["event"] == "run_interrupted"]
    assert reasons == ["no page connected", "server stopped during the run"]


def test_validation_protocol_two_participants_then_the_report(page: Any, tmp_path: Path, corridor: Path) -> None:
    out = tmp_path / "study"
    answers = {"P01": {"A": 3, "B": 2, "C": 4, "D": 6, "E": 8}, "P02": {"A": 5, "B": 4, "C": 3, "D": 7, "E": 9}}
    orders = {}
    for participant, values in answers.items():
        drive = Drive("--protocol", "validation", "--scenario", str(corridor), "--participant", participant,
                      "--out", str(out), "--time-limit", "1.2", "--end-screen", "0.1")
        try:
            _open(page, drive)
            for _ in range(9):  # the practice run and the 8 runs of Table I
                _drive_run(page, drive)
            _answer_questionnaire(page, drive, values)
            code, _, stderr = drive.finish(timeout=30)
            assert code == 0, stderr
        finally:
            drive.kill()
        rows = [r for r in _rows(out / "runs.csv") if r["operator"] == participant]
        assert len(rows) == 8 and {r["source"] for r in rows} == {"human"}
        orders[participant] = [r["condition"] for r in sorted(rows, key=lambda r: int(r["order"]))]
    assert orders["P01"] != orders["P02"]  # two rows of the balanced Latin square
    enrolment = json.loads((out / "drive" / "participants.json").read_text())["validation"]["participants"]
    assert [p["id"] for p in enrolment] == ["P01", "P02"] and enrolment[0]["row"] != enrolment[1]["row"]
    res = subprocess.run([sys.executable, "-m", "bsc_qp", "report", str(out)], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    text = (out / "report.md").read_text()
    assert "The paper's hypotheses" in text and "Wilcoxon signed-rank" in text and "H1 delay: time" in text
    assert "## Post-experiment questionnaire" in text and "| validation | A | I experienced a delay" in text
    assert "| 2 | 4.00 +- 1.41 |" in text  # statement A: 3 and 5
    summary = json.loads((out / "summary.json").read_text())
    tests = summary["sources"]["human"]["studies"]["validation"]["paper_hypotheses"]
    assert tests and all(t["n"] == 2 for t in tests)
    assert (out / "questionnaire.png").is_file()
