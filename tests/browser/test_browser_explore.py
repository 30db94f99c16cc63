"""``cruise-smc explore`` in a real browser (Debian's chromium under Playwright), offline.

The test starts the server as a subprocess on a free port, loads the page recording every
request (all must go to that server), moves a slider, clicks a start in the phase plane and
reads the run's event count and outcomes from the page (against ``cs.simulate``), turns the
digital implementation on, downloads the events CSV, the sweep TOML (which the sweep loader
must accept) and the PNG of the view, types values the explorer refuses (``-5`` grid points,
``abc`` as the horizon) and reads the message naming each, enters an invalid torque and reads
the Theorem 5 message, then stops the server with SIGINT and checks its exit status 0. The
window is 1400 px wide, and the page must fit in it (every plot inside it). Screenshots go to
``docs/_build/screenshots/`` (or ``$CRUISE_SMC_SCREENSHOTS``) as ``explore-*.png``.

It reuses the docs browser test's Playwright fixture and its skip rule (skipped without
chromium or Playwright, a failure under ``CRUISE_SMC_REQUIRE_BROWSER=1``); without Bokeh it is
skipped the same way.
"""

from __future__ import annotations

import csv
import io
import math
import os
import queue
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import test_browser as docs_browser

import cruise_smc as cs
from cruise_smc import digital as dg
from cruise_smc.cli.simulate import write_events_csv
from cruise_smc.sweepconfig import load_config

browser = docs_browser.browser  # the same module-scoped Playwright fixture
SHOTS = docs_browser.SHOTS
#: A server and chromium: the slow tier, with the docs browser test.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def server() -> Iterator[dict[str, Any]]:
    """``cruise-smc explore --port 0 --no-browser``: its URL and process."""
    try:
        import bokeh  # noqa: F401
    except ImportError:
        docs_browser._unavailable("bokeh is not installed (pip install -e '.[explore]')")
    proc = subprocess.Popen(
        [sys.executable, "-m", "cruise_smc.cli", "explore", "--port", "0", "--no-browser"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "BOKEH_RESOURCES": "cdn"},  # overridden: the app serves its JS
    )
    lines: queue.Queue[str] = queue.Queue()
    assert proc.stdout is not None
    out = proc.stdout
    readers = [threading.Thread(target=lambda: [lines.put(x) for x in out], daemon=True)]
    log: list[str] = []  # the server's log (stderr), drained so that it never blocks
    assert proc.stderr is not None
    err = proc.stderr
    readers.append(threading.Thread(target=lambda: log.extend(err), daemon=True))
    for reader in readers:
        reader.start()
    try:
        first = lines.get(timeout=120)
    except queue.Empty:
        proc.kill()
        pytest.fail("cruise-smc explore printed no URL within 120 s")
    assert "serving the phase-plane explorer at http://127.0.0.1:" in first, first
    url = first.split(" at ")[1].split()[0]
    state = {"url": url, "proc": proc, "log": log}
    try:
        yield state
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(30)
        for reader in readers:  # both pipes at their end once the server has exited
            reader.join(30)
        out.close()
        err.close()


def _outcomes(page: Any) -> dict[str, str]:
    cells = page.locator("table.outcomes td.outcome")
    return {
        cells.nth(i).get_attribute("data-key"): cells.nth(i).get_attribute("data-value")
        for i in range(cells.count())
    }


def _assert_fits(page: Any, width: int) -> None:
    """The page is no wider than ``width`` px and every plot ends inside it."""
    assert page.evaluate("document.documentElement.scrollWidth") <= width
    canvases = page.locator("canvas")
    for i in range(canvases.count()):
        box = canvases.nth(i).bounding_box()
        if box is not None:
            assert box["x"] + box["width"] <= width, (i, box)


def test_explorer_in_chromium(server: dict[str, Any], browser: Any, tmp_path: Path) -> None:
    url: str = server["url"]
    base = url.rstrip("/")
    requests: list[str] = []
    errors: list[str] = []
    # A 1400 px wide window: the whole page must fit in it (no plot cut off at the right).
    context = browser.new_context(viewport={"width": 1400, "height": 1000}, accept_downloads=True)
    context.set_default_timeout(60_000)

    def route(r: Any) -> None:  # anything not from the local server is refused (and reported)
        if r.request.url.startswith((base + "/", "data:", "blob:")):
            r.continue_()
        else:
            r.abort("blockedbyclient")

    context.route("**/*", route)
    page = context.new_page()
    page.on("request", lambda req: requests.append(req.url))
    page.on("websocket", lambda ws: requests.append(ws.url))
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    SHOTS.mkdir(parents=True, exist_ok=True)
    try:
        page.goto(url, wait_until="load")
        status = page.locator("span.status")
        status.wait_for()
        assert "300\N{MULTIPLICATION SIGN}300 basins" in status.inner_text()
        assert "Theorem 5 holds" in page.locator("span.theorem5-ok").inner_text()
        page.screenshot(path=SHOTS / "explore-start.png")
        _assert_fits(page, 1400)

        # Move the beta slider (the third) to the left: the map is recomputed.
        handle = page.locator(".noUi-handle").nth(2)
        box = handle.bounding_box()
        page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        page.mouse.down()
        page.mouse.move(box["x"] - 25, box["y"] + box["height"] / 2, steps=5)
        page.mouse.up()
        title = page.locator(".bk-slider-title").nth(2)
        page.wait_for_function(
            "(t) => !t.innerText.endsWith(': 1')", arg=title.element_handle(), timeout=30_000
        )
        shown_beta = float(title.inner_text().rsplit(":", 1)[1])
        assert 0.3 < shown_beta < 1.0

        # Click a start in the upper left of the phase plane (the first, largest canvas).
        canvas = page.locator("canvas").first
        cb = canvas.bounding_box()
        page.mouse.click(cb["x"] + 0.22 * cb["width"], cb["y"] + 0.3 * cb["height"])
        table = page.locator("table.outcomes")
        table.wait_for()
        b, alpha, beta, d, target, t_end, tol = map(
            float, table.get_attribute("data-params").split()
        )
        x1, x2 = map(float, table.get_attribute("data-x0").split())
        assert beta == pytest.approx(shown_beta, abs=0.006)  # the slider's value is in use
        assert -3 < x1 < 0 < x2 < 3, (x1, x2)
        ref = cs.simulate(
            cs.Axis(b, alpha, beta, d), (x1, x2), t_end, target=target, settle_tol=tol or None
        )
        assert int(table.get_attribute("data-events")) == len(ref)
        shown = _outcomes(page)
        for key, value in ref.summary().items():
            if key in shown and key != "status":
                got, want = float(shown[key]), float(value)
                assert (math.isnan(got) and math.isnan(want)) or got == want, (key, got, want)
        assert shown["status"] == ref.status
        assert ref.time_to_cruise > 0 and ref.n_switches > 0
        page.screenshot(path=SHOTS / "explore-trajectory.png")

        # Exports: the events CSV (as cruise-smc simulate --csv writes them) and the TOML.
        with page.expect_download() as dl:
            page.get_by_role("button", name="events CSV").click()
        got_csv = Path(dl.value.path()).read_text(encoding="utf-8")
        write_events_csv(ref, tmp_path / "ref.csv")
        assert got_csv == (tmp_path / "ref.csv").read_text(encoding="utf-8")
        assert len(list(csv.reader(io.StringIO(got_csv)))) == len(ref) + 1
        with page.expect_download() as dl:
            page.get_by_role("button", name="sweep TOML").click()
        dl.value.save_as(tmp_path / "sweep.toml")
        cfg = load_config(tmp_path / "sweep.toml")
        assert cfg.engine == "exact" and cfg.spec["beta"] == beta and cfg.spec["b"] == b
        with page.expect_download() as dl:
            page.get_by_role("button", name="PNG of the view").click()
        dl.value.save_as(SHOTS / "explore-view.png")  # the PNG export itself
        png = (SHOTS / "explore-view.png").read_bytes()
        assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 10_000

        # The digital implementation drawn over the run.
        page.get_by_role("button", name="digital implementation").click()
        note = page.get_by_text("digital run (dashed):")
        note.wait_for()
        dref = dg.simulate(
            cs.Axis(b, alpha, beta, d),
            (x1, x2),
            float(ref.t[-1]),
            target=target,
            counts_per_rev=dg.ECP_COUNTS,
        )
        assert f"{len(dref)} samples" in note.inner_text()
        page.screenshot(path=SHOTS / "explore-digital.png")
        _assert_fits(page, 1400)  # with a run and its digital twin in the time plots

        # A value the explorer refuses is said, naming the box, instead of being clamped or
        # dropped; the text stays as typed, and a good value brings the plots back.
        for label, bad, said, good in (
            (
                "grid points per side",
                "-5",
                "the grid needs at least 2 points per side, got -5",
                "300",
            ),
            ("horizon t_end (s)", "abc", "horizon t_end (s): 'abc' is not a number", "10"),
        ):
            box = page.get_by_label(label, exact=True)
            box.fill(bad)
            box.press("Enter")
            shown = page.locator("div.theorem5").get_by_text(said)
            shown.wait_for()
            assert box.input_value() == bad
            assert not page.locator("table.outcomes").is_visible()
            if bad == "-5":
                page.screenshot(path=SHOTS / "explore-refused.png")
            box.fill(good)
            box.press("Enter")
            table.wait_for()
            assert _outcomes(page)["status"] == ref.status  # the same run, recomputed

        # An invalid parameter in physical units: the Theorem 5 message instead of the plots.
        page.get_by_role("button", name="physical units").click()
        torque = page.get_by_label("torque (N m)", exact=True)
        torque.fill("0.01")
        torque.press("Enter")
        message = page.locator("div.theorem5").get_by_text("Theorem 5 requires")
        message.wait_for()
        assert "torque > damping*cruise_speed + |disturbance|" in message.inner_text()
        assert not page.locator("table.outcomes").is_visible()
        page.screenshot(path=SHOTS / "explore-theorem5.png")
    finally:
        context.close()
    outside = [u for u in requests if not u.startswith((base + "/", "ws" + base[4:] + "/"))]
    outside = [u for u in outside if not u.startswith(("data:", "blob:"))]
    assert not outside, f"requests not to the local server: {outside}"
    assert any("/static/js/bokeh" in u for u in requests), requests
    assert not errors, errors
    assert not [x for x in server["log"] if "Traceback" in x or "ERROR" in x], server["log"]

    proc: subprocess.Popen[str] = server["proc"]
    proc.send_signal(signal.SIGINT)
    assert proc.wait(60) == 0
