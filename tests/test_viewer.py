"""viewer.html: self-contained, and driven in headless Chromium through selenium."""

from __future__ import annotations

import json
import re
import shutil
import time

import numpy as np
import pytest

from scissorfab.atomic import write_text
from scissorfab.viz.drawing import interpolated_pins
from scissorfab.core.model.examples import hoberman_ring
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.viz.deployment import with_envelope_curves
from scissorfab.viz.viewer import viewer_html

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--window-size=1000,760")


@pytest.fixture(scope="module")
def ring():
    s = hoberman_ring(12)
    dep = simulate(s, samples=101)
    return with_envelope_curves(s, dep), dep


@pytest.fixture(scope="module")
def jammed():
    s = hoberman_ring(12, straight=True)
    dep = simulate(s, samples=101)
    assert dep.times[-1] < 0.5
    return s, dep


def embedded_data(html: str) -> dict:
    m = re.search(r"const DATA = (.*?);\n", html)
    return json.loads(m.group(1))


# -- without a browser ---------------------------------------------------------------

def test_viewer_is_one_file_that_loads_nothing(ring):
    s, dep = ring
    html = viewer_html(s, dep)
    assert not re.search(r"<(script|link|img|iframe)[^>]*\s(src|href)=\"(?!data:)", html)
    assert not re.search(r"url\(|@import|fetch\(|XMLHttpRequest", html)
    assert set(re.findall(r"https?://[^\"' ]+", html)) == {"http://www.w3.org/2000/svg"}


def test_viewer_embeds_every_sample_of_the_deployment(ring):
    s, dep = ring
    data = embedded_data(viewer_html(s, dep, title="ring </script> & co"))
    assert len(data["times"]) == len(dep.times)
    assert np.allclose(data["angles"], dep.angles, atol=1e-7)
    assert np.allclose(data["offsets"], dep.offsets, atol=1e-4)
    assert np.allclose(data["dmax"], dep.deflections.max(axis=1), rtol=1e-3, atol=1e-20)
    assert data["ids"] == list(s.topology.ids)
    assert data["title"] == "ring </script> & co"


# -- in Chromium -----------------------------------------------------------------------

def _browser_paths():
    chromium = next((p for p in map(shutil.which, ("chromium", "chromium-browser",
                                                   "google-chrome")) if p), None)
    driver = shutil.which("chromedriver")
    return chromium, driver


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    webdriver = pytest.importorskip(
        "selenium.webdriver", reason="selenium is not installed (pip install selenium)")
    chromium, chromedriver = _browser_paths()
    if chromium is None or chromedriver is None:
        pytest.skip("needs chromium and chromedriver (Debian: apt-get install chromium "
                    "chromium-driver)")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=chromedriver), options=options)
    yield driver
    driver.quit()


def open_page(browser, tmp_path, structure, dep):
    path = write_text(tmp_path / "viewer.html", viewer_html(structure, dep))
    browser.get(path.resolve().as_uri())
    browser.get_log("browser")  # start each page with an empty log
    return path


def arm_points(browser) -> np.ndarray:
    """World points of every arm's drawn path, in arm order; shape (A, 3, 2)."""
    ds = browser.execute_script(
        "return [...document.querySelectorAll('path.arm')]"
        ".sort((a, b) => a.dataset.arm - b.dataset.arm).map(p => p.getAttribute('d'));")
    return np.array([re.findall(r"(-?[\d.]+) (-?[\d.]+)", d) for d in ds], float)


def set_slider(browser, value: int) -> None:
    browser.execute_script(
        "const s = document.getElementById('t'); s.value = arguments[0];"
        "s.dispatchEvent(new Event('input', {bubbles: true}));", str(value))


def text_of(browser, element_id: str) -> str:
    return browser.execute_script(f"return document.getElementById('{element_id}').textContent;")


def severe(browser) -> list:
    return [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]


@pytest.mark.external
def test_slider_moves_the_arms_to_the_simulated_pose(browser, ring, tmp_path):
    s, dep = ring
    open_page(browser, tmp_path, s, dep)
    start = arm_points(browser)
    assert start.shape == s.pins.shape
    assert np.allclose(start, interpolated_pins(dep, s.pins, 0.0), atol=2e-3)
    set_slider(browser, 637)
    moved = arm_points(browser)
    assert np.abs(moved - start).max() > 10.0
    # between samples the page interpolates as the Python side does
    assert np.allclose(moved, interpolated_pins(dep, s.pins, 0.637), atol=2e-3)
    assert text_of(browser, "tval") == "0.637"
    assert text_of(browser, "defl").startswith("D_max(t) = ")
    assert browser.execute_script(
        "return performance.getEntriesByType('resource').length;") == 0
    assert severe(browser) == []


@pytest.mark.external
def test_hover_names_the_arm_under_the_pointer(browser, ring, tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains

    s, dep = ring
    open_page(browser, tmp_path, s, dep)
    set_slider(browser, 500)
    pose = interpolated_pins(dep, s.pins, 0.5)
    for arm in (5, 16):
        target = (pose[arm, 1] + pose[arm, 2]) / 2  # middle of the o-r beam
        x, y = browser.execute_script(
            "const m = document.getElementById('world').getScreenCTM();"
            "const p = new DOMPoint(arguments[0], arguments[1]).matrixTransform(m);"
            "return [p.x, p.y];", float(target[0]), float(target[1]))
        actions = ActionChains(browser)
        actions.w3c_actions.pointer_action.move_to_location(int(round(x)), int(round(y)))
        actions.perform()
        assert text_of(browser, "part").startswith(s.topology.ids[arm] + " ")
        hot = browser.execute_script(
            "return [...document.querySelectorAll('path.arm.hot')].map(p => p.dataset.id);")
        assert hot == [s.topology.ids[arm]]
    assert severe(browser) == []


@pytest.mark.external
def test_play_runs_and_pause_stops(browser, ring, tmp_path):
    from selenium.webdriver.support.ui import WebDriverWait

    s, dep = ring
    open_page(browser, tmp_path, s, dep)
    button = browser.find_element("id", "play")
    button.click()
    assert button.text == "Pause"
    WebDriverWait(browser, 20).until(lambda b: float(text_of(b, "tval")) > 0.05)
    button.click()
    assert button.text == "Play"
    held = text_of(browser, "tval")
    time.sleep(0.3)
    assert text_of(browser, "tval") == held
    assert severe(browser) == []


@pytest.mark.external
def test_a_jammed_deployment_ends_the_slider_where_the_simulation_stopped(
        browser, jammed, tmp_path):
    s, dep = jammed
    open_page(browser, tmp_path, s, dep)
    set_slider(browser, 1000)
    assert float(text_of(browser, "tval")) == pytest.approx(dep.times[-1], abs=1e-3)
    assert np.allclose(arm_points(browser), dep.arm_pins(s.pins, len(dep.times) - 1),
                       atol=2e-3)
    assert "simulation stops at t = " in text_of(browser, "summary")
    assert "worst:" in text_of(browser, "defl")
    assert severe(browser) == []


@pytest.mark.external
def test_the_console_check_sees_a_page_error(browser, ring, tmp_path):
    """The log that the tests above find empty does report an uncaught error."""
    s, dep = ring
    open_page(browser, tmp_path, s, dep)
    browser.execute_script("setTimeout(() => { throw new Error('planted'); }, 0);")
    time.sleep(0.2)
    assert any("planted" in e["message"] for e in severe(browser))
