"""Regenerate the example pictures in docs/: ``python docs/make_pictures.py``.

Two reference structures of ``scissorfab.core.model.examples``: a Hoberman ring of 12
angulated units (closed, an exact mechanism) and a lazy tong of 8 units (open). Neither
comes from a design, so their envelope polylines at t = 0 and t = 1 stand in for the
source and target curves. The deflection plot compares the ring with the same ring of
straight arms, which is not a mechanism and jams early. The viewer screenshot needs
selenium, chromium and chromedriver; it is skipped without them.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

from scissorfab.core.model.examples import hoberman_ring, lazy_tong
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.atomic import atomic_path, write_bytes, write_text
from scissorfab.viz import (deflection_svg, deployment_gif, deployment_svg, viewer_html,
                            with_envelope_curves)

DOCS = Path(__file__).resolve().parent
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1000,720")


def screenshot(html: str, out: Path, *, t_slider: int, pose) -> bool:
    """Screenshot of the viewer at slider value ``t_slider``, pointer on world ``pose``."""
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
        from selenium.webdriver.common.action_chains import ActionChains
    except ImportError:
        return False
    chromium, driver_path = shutil.which("chromium"), shutil.which("chromedriver")
    if not (chromium and driver_path):
        return False
    with tempfile.TemporaryDirectory() as tmp:
        page = write_text(Path(tmp) / "viewer.html", html)
        options = webdriver.ChromeOptions()
        options.binary_location = chromium
        for flag in FLAGS + (f"--user-data-dir={tmp}/profile",):
            options.add_argument(flag)
        driver = webdriver.Chrome(service=Service(executable_path=driver_path), options=options)
        try:
            driver.get(page.as_uri())
            driver.execute_script("const s = document.getElementById('t'); "
                                  "s.value = arguments[0]; s.dispatchEvent(new Event('input'));",
                                  str(t_slider))
            x, y = driver.execute_script(
                "const m = document.getElementById('world').getScreenCTM();"
                "const p = new DOMPoint(arguments[0], arguments[1]).matrixTransform(m);"
                "return [p.x, p.y];", *map(float, pose))
            actions = ActionChains(driver)
            actions.w3c_actions.pointer_action.move_to_location(int(x), int(y))
            actions.perform()
            with atomic_path(out) as tmp_png:
                driver.save_screenshot(str(tmp_png))
        finally:
            driver.quit()
    return True


def main() -> int:
    ring = hoberman_ring(12)
    ring_dep = simulate(ring, samples=101)
    ring = with_envelope_curves(ring, ring_dep)
    tong = lazy_tong(8)
    tong_dep = simulate(tong, samples=101)
    tong = with_envelope_curves(tong, tong_dep)
    straight = hoberman_ring(12, straight=True)
    straight_dep = simulate(straight, samples=101)

    written = [
        write_text(DOCS / "hoberman-deployment.svg",
                   deployment_svg(ring, ring_dep, title="Hoberman ring, 12 units")),
        write_bytes(DOCS / "hoberman-deployment.gif", deployment_gif(ring, ring_dep)),
        write_text(DOCS / "hoberman-deflection.svg",
                   deflection_svg(ring_dep, before=straight_dep,
                                  labels=("straight arms", "angulated arms"),
                                  title="Hoberman ring: straight against angulated arms")),
        write_text(DOCS / "lazy-tong-deployment.svg",
                   deployment_svg(tong, tong_dep, title="Lazy tong, 8 units")),
        write_bytes(DOCS / "lazy-tong-deployment.gif", deployment_gif(tong, tong_dep)),
    ]
    from scissorfab.viz.drawing import interpolated_pins

    pose = interpolated_pins(ring_dep, ring.pins, 0.5)
    shot = DOCS / "hoberman-viewer.png"
    if screenshot(viewer_html(ring, ring_dep, title="Hoberman ring"), shot, t_slider=500,
                  pose=(pose[5, 1] + pose[5, 2]) / 2):
        written.append(shot)
    else:
        print("viewer screenshot skipped: needs selenium, chromium and chromedriver",
              file=sys.stderr)
    for path in written:
        print(f"{path.relative_to(DOCS.parent)}  {path.stat().st_size} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
