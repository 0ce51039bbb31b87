"""The HTML viewer in a real browser: headless Chromium loads the page without a network, draws the
body, builds the slider and the buttons, and moving to the last frame moves the body."""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest

import eelsim
from eelsim import io as eio

# plotly and chromium are peers: skipped where absent, except in CI (EELSIM_REQUIRE_PEERS=1), where a
# missing one fails with what to install
REQUIRE = bool(os.environ.get("EELSIM_REQUIRE_PEERS"))
if REQUIRE:
    import plotly  # noqa: F401
else:
    pytest.importorskip("plotly")

from eelsim.viz.view import BODY_COLORS, DIV_ID, view, view_html  # noqa: E402

CHROMIUM = shutil.which("chromium")
FLAGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-gpu",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]
BUDGET = "--virtual-time-budget=5000"  # [ms] of virtual time for plotly to draw (WebGL through SwiftShader)


@pytest.fixture(scope="module")
def chromium():
    if CHROMIUM is None:
        msg = "chromium is not installed (Debian: apt-get install -y --no-install-recommends chromium)"
        if REQUIRE:
            pytest.fail(msg)
        pytest.skip(msg)
    return CHROMIUM


@pytest.fixture(scope="module")
def swim():
    """A 2 s 3-D swim (yaw and pitch waves) of a 3-module robot."""
    model = eelsim.paper_model(3)
    gait = eelsim.GaitSum((eelsim.TravellingWave(ramp_time=0.1),
                           eelsim.TravellingWave(amplitude=0.05, ramp_time=0.1, axis="pitch")))
    return eio.result_arrays(eelsim.simulate(model, gait, 2.0, 0.02), model)


def _run(chromium, tmp_path, page, *args):
    profile = tmp_path / f"profile-{page.stem}"
    cmd = [chromium, *FLAGS, f"--user-data-dir={profile}", *args, page.resolve().as_uri()]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def _screenshot(chromium, tmp_path, page):
    from PIL import Image

    png = tmp_path / f"{page.stem}.png"
    _run(chromium, tmp_path, page, f"--screenshot={png}", "--window-size=1000,800", BUDGET)
    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def _body(img):
    """Pixels of the modules' blues (lit or shaded: clearly bluer than red; the page's greys, text and
    the red path are not)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (b - r > 60) & (b > 110) & (b >= g)


def test_the_page_is_self_contained(swim, tmp_path):
    html = view_html(swim, frames=8)
    assert "<script src" not in html.lower()  # no script from elsewhere: opens without a network
    assert "Plotly.newPlot" in html and f'id="{DIV_ID}"' in html
    assert html.count('"name":"') >= 8  # the frames


def test_view_rejects_bad_arguments(swim, tmp_path):
    with pytest.raises(ValueError, match=r"out: expected a file name ending in \.html"):
        view(swim, tmp_path / "x.png")
    with pytest.raises(ValueError, match="frames: expected an integer ≥ 2, got 1"):
        view(swim, tmp_path / "x.html", frames=1)


def test_chromium_draws_the_body_and_the_slider_moves_it(swim, tmp_path, chromium):
    page = view(swim, tmp_path / "swim.html", frames=8)
    dom = _run(chromium, tmp_path, page, "--dump-dom", BUDGET)
    assert f'id="{DIV_ID}"' in dom and "<canvas" in dom and 'class="gl-container"' in dom  # the 3-D scene
    assert 'class="slider-container"' in dom and dom.count('class="slider-tick-rect"') == 8  # one step a frame
    assert 'class="updatemenu-container"' in dom and "play" in dom and "pause" in dom
    first = _screenshot(chromium, tmp_path, page)
    body0 = _body(first)
    # the blues of the body are drawn (a 1000 × 800 window: the body covers thousands of pixels)
    assert body0.sum() > 2000, body0.sum()
    assert _body(np.array([[[int(BODY_COLORS[1][i:i + 2], 16) for i in (1, 3, 5)]]])).all()  # the colour test
    # the same page moved to its last frame on load, as the slider's last step does
    last = tmp_path / "last.html"
    move = (f"<script>(function go() {{ var gd = document.getElementById('{DIV_ID}');"
            " if (!gd || !gd._fullLayout || !gd._transitionData) { return setTimeout(go, 50); }"
            " Plotly.animate(gd, ['7'], {mode: 'immediate', frame: {duration: 0, redraw: true},"
            " transition: {duration: 0}}); })();</script></body>")
    last.write_text(page.read_text(encoding="utf-8").replace("</body>", move), encoding="utf-8")
    dom = _run(chromium, tmp_path, last, "--dump-dom", BUDGET)
    assert "t = 2.00 s" in dom  # the slider shows the last frame's time
    body1 = _body(_screenshot(chromium, tmp_path, last))
    assert body1.sum() > 2000
    moved = np.sum(body0 ^ body1)
    # the body's pixels are not where they were: 7.6 % of them moved here (two renders of one page
    # differ in 0 pixels: SwiftShader is deterministic, so any difference is the motion)
    assert moved > 0.05 * body0.sum(), (moved, body0.sum())
