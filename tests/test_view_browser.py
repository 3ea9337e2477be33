"""The viewer page in a real browser: headless Chromium from Debian's packages (``chromium``,
``chromium-driver``; ``.ci/run`` installs them), driven by Selenium through ``/usr/bin/chromedriver``
(never Selenium Manager). Pages are loaded from files (``file://``); no test opens a network connection,
and the page is checked to have requested nothing.

One browser for the module. The tests move the page's own slider, read back what the page drew
(``window.stlplanView.state()``) and compare it with the result files' trajectories, hover a robot, time
the frames of a 50-robot page, and take a screenshot."""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from stlplan.result import save_result
from stlplan.view import write_html
from test_view import circle_result, circle_scenario, runs_doc

CHROMIUM, DRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-default-apps", "--disable-extensions", "--window-size=1400,1000"]
#: the 50-robot page: the slowest frame may take this long to draw [ms]
FRAME_MS = 50.0


@pytest.fixture(scope="module")
def browser():
    missing = [p for p in (CHROMIUM, DRIVER) if not os.path.exists(p)]
    if missing:
        pytest.skip(f"headless Chromium not found ({', '.join(missing)}): apt-get install chromium chromium-driver")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.skip("selenium is not installed: pip install -e '.[test]'")
    profile = tempfile.mkdtemp(prefix="stlplan-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in FLAGS + [f"--user-data-dir={profile}"]:
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"performance": "ALL", "browser": "ALL"})
    drv = webdriver.Chrome(service=Service(DRIVER), options=opts)  # an explicit driver: no Selenium Manager
    drv.set_script_timeout(60)
    yield drv
    drv.quit()
    shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """A 3-robot page (box, disc and single-integrator robots, a moving obstacle, spec regions) with two
    results side by side and executed runs; a 50-robot page."""
    d = tmp_path_factory.mktemp("view")
    sc = circle_scenario(3)
    a, b = circle_result(sc), circle_result(sc, phase=0.3, omega=2 * math.pi / 40, planner="stlcbot+smooth")
    ra, rb, runs = d / "a.json", d / "b.json", d / "runs.json"
    save_result(a, ra)
    save_result(b, rb)
    runs.write_text(json.dumps(runs_doc(sc, a, 8, result_name="a.json", step=0.1)))
    write_html(sc, [ra, rb], d / "three.html", runs=[runs])
    big = circle_scenario(50, spec=None)
    write_html(big, [circle_result(big)], d / "fifty.html")
    return {"three": d / "three.html", "fifty": d / "fifty.html", "results": [a, b], "sc": sc}


def load(browser, path: Path):
    for kind in ("performance", "browser"):  # what the browser did before this page
        browser.get_log(kind)
    browser.get(path.resolve().as_uri())
    browser.execute_script("return document.readyState")
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == [], errors


def slide(browser, t: float) -> dict:
    """Move the page's slider to ``t`` as a person would (its value, then its input event)."""
    return browser.execute_script(
        "var s = document.getElementById('time'); s.value = arguments[0];"
        "s.dispatchEvent(new Event('input', {bubbles: true})); return stlplanView.state();", t)


def test_slider_moves_every_panel_to_the_result_files_positions(browser, pages):
    load(browser, pages["three"])
    st = browser.execute_script("return stlplanView.state()")
    assert st["t"] == 0 and st["t_end"] == pytest.approx(60.0) and len(st["panels"]) == 2
    assert [p["label"] for p in st["panels"]] == ["stlcbot", "stlcbot+smooth"]
    for t in (0.0, 7.33, 30.05, 59.99, 60.0):
        st = slide(browser, t)
        assert st["t"] == pytest.approx(t)  # one slider for both panels
        assert np.allclose(st["moving"], [ob.position(t) for ob in pages["sc"].dynamic_obstacles], atol=1e-9)
        for panel, res in zip(st["panels"], pages["results"]):
            for rob, tr in zip(panel["robots"], res.trajectories):
                assert rob["name"] == tr.robot
                x, y = np.interp(t, tr.t, tr.x), np.interp(t, tr.t, tr.y)
                assert abs(rob["x"] - x) < 1.5e-3 and abs(rob["y"] - y) < 1.5e-3, (t, tr.robot, rob, x, y)
                if tr.theta is not None:
                    th = float(np.interp(t, tr.t, np.unwrap(tr.theta)))
                    assert abs(math.remainder(rob["theta"] - th, 2 * math.pi)) < 2e-3
                    assert rob["v"] == pytest.approx(float(np.interp(t, tr.t, tr.v)), abs=2e-3)
                else:
                    assert rob["theta"] is None and rob["omega"] is None
    # the page requested nothing: no resource entries, and the browser's network log saw the page alone
    assert browser.execute_script("return performance.getEntriesByType('resource').length") == 0
    urls = [json.loads(e["message"])["message"].get("params", {}).get("request", {}).get("url", "")
            for e in browser.get_log("performance")]
    urls = [u for u in urls if u]
    assert urls == [pages["three"].resolve().as_uri()], urls


def test_hover_shows_the_state_and_clearance(browser, pages):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    load(browser, pages["three"])
    st = slide(browser, 12.5)
    rob = st["panels"][1]["robots"][1]  # amr-01 in the second panel
    canvas = browser.find_elements(By.CSS_SELECTOR, "canvas.map")[1]
    w, h = canvas.size["width"], canvas.size["height"]
    ActionChains(browser).move_to_element_with_offset(canvas, int(round(rob["px"] - w / 2)),
                                                      int(round(rob["py"] - h / 2))).perform()
    tip = browser.find_element(By.ID, "tip")
    assert tip.is_displayed() and tip.get_attribute("data-robot") == "amr-01"
    text = tip.text
    assert text.startswith("amr-01  (stlcbot+smooth; unicycle, disc 0.2 m)")
    assert f"x      {rob['x']:.3f} m" in text and f"y      {rob['y']:.3f} m" in text
    assert f"v      {rob['v']:.3f} m/s" in text and "omega  " in text and "rad/s" in text
    assert f"clearance  {rob['clear_robots']:.3f} m to robots, {rob['clear_obstacles']:.3f} m to obstacles" in text
    ActionChains(browser).move_to_element_with_offset(canvas, -w // 2 + 2, -h // 2 + 2).perform()  # a corner
    assert not tip.is_displayed()


def test_play_advances_the_time(browser, pages):
    from selenium.webdriver.common.by import By

    load(browser, pages["three"])
    browser.execute_script("document.getElementById('speed').value = '10';"
                           "document.getElementById('speed').dispatchEvent(new Event('change'));")
    browser.find_element(By.ID, "play").click()
    time.sleep(0.6)
    st = browser.execute_script("return stlplanView.state()")
    browser.find_element(By.ID, "play").click()
    assert st["playing"] and 1.0 < st["t"] < 60.0, st["t"]


def test_fifty_robots_draw_within_the_frame_budget_and_a_screenshot(browser, pages, tmp_path):
    load(browser, pages["fifty"])
    stats = browser.execute_script(
        "stlplanView.setFlush(true); stlplanView.resetStats();"  # flush: each frame read back, so it is drawn
        "var s = document.getElementById('time');"
        "for (var k = 0; k <= 60; k++) { s.value = String(k); s.dispatchEvent(new Event('input')); }"
        "return stlplanView.frameStats();")
    assert stats["frames"] == 61 and stats["flush"]
    assert stats["max_ms"] < FRAME_MS, stats
    # playing (requestAnimationFrame, the frames painted as they come) at 10x for a second
    browser.execute_script("stlplanView.resetStats(); var s = document.getElementById('speed'); s.value = '10';"
                           "s.dispatchEvent(new Event('change')); stlplanView.setTime(0); stlplanView.play(true);")
    time.sleep(1.0)
    played = browser.execute_script("stlplanView.play(false); return stlplanView.frameStats();")
    assert played["frames"] >= 10 and played["max_ms"] < FRAME_MS, played
    print(f"\n50 robots, slider steps: {stats['frames']} frames, max {stats['max_ms']:.1f} ms, median "
          f"{stats['median_ms']:.1f} ms; playing: {played['frames']} frames, max {played['max_ms']:.1f} ms, "
          f"median {played['median_ms']:.1f} ms")
    st = slide(browser, 20.0)
    assert len(st["panels"][0]["robots"]) == 50
    png = tmp_path / "fifty.png"
    assert browser.save_screenshot(str(png)) and png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
