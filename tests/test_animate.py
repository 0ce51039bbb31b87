"""``eelsim animate`` and ``eelsim view`` on a short 3-D swim: the files, their frames and size caps,
and the command line's one-line errors."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from PIL import Image

from eelsim import io as eio
from eelsim.cli import main
from eelsim.viz.animate import animate

# 3 modules in water with legs, a yaw and a pitch wave: a 3-D swim of 0.5 s (64 samples)
SMALL_3D = """
[robot]
n_modules = 3
[gait]
ramp_time = 0.1
[[gait.waves]]
axis = "yaw"
[[gait.waves]]
axis = "pitch"
amplitude = 0.05
[simulation]
duration = 0.5
dt = 0.0078125
[output]
figures = false
checkpoint_every = 0
"""


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    d = tmp_path_factory.mktemp("swim3d")
    (d / "g.toml").write_text(SMALL_3D)
    assert main(["simulate", str(d / "g.toml"), "--out", str(d / "run"), "--quiet"]) == 0
    return d / "run" / "results.npz"


def _one_error(err, start):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("eelsim: error: " + start), err


def test_animate_writes_a_gif_of_the_swim(results, tmp_path, capsys):
    out = tmp_path / "swim.gif"
    assert main(["animate", str(results), "--out", str(out), "--frames", "5", "--quiet"]) == 0
    assert "wrote animation: " in capsys.readouterr().out
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 5
        duration = im.info["duration"]
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
    # the frames are the 3-D swim at 5 times: successive frames differ (the body moves, the clock runs)
    assert all(np.any(a != b) for a, b in zip(frames, frames[1:], strict=False))
    assert frames[0].shape[0] % 16 == 0 and frames[0].shape[1] % 16 == 0
    # real time by default: 5 frames over 0.5 s = 8 fps, 125 ms a frame (GIF keeps 10 ms steps)
    assert abs(duration - 125) <= 5
    assert [p.name for p in tmp_path.iterdir()] == ["swim.gif"]  # no temporaries left


def test_animate_keeps_the_gif_under_its_size_cap(results, tmp_path):
    full = animate(results, tmp_path / "full.gif", frames=20, progress=False).stat().st_size
    cap = 0.4 * full / 1e6
    small = animate(results, tmp_path / "small.gif", frames=20, max_mb=cap, progress=False)
    assert small.stat().st_size <= cap * 1e6 < full
    with Image.open(small) as im:
        assert im.n_frames >= 2 and (im.size[0] < 800 or im.n_frames < 20)  # lower resolution or fewer frames


@pytest.mark.skipif(importlib.util.find_spec("imageio_ffmpeg") is None, reason="imageio-ffmpeg (eelsim[video])")
def test_animate_writes_an_mp4(results, tmp_path):
    import imageio_ffmpeg

    out = animate(results, tmp_path / "swim.mp4", frames=6, progress=False)
    assert out.read_bytes()[4:8] == b"ftyp"  # an MP4 container
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == 6


def test_view_writes_a_self_contained_page(results, tmp_path, capsys):
    pytest.importorskip("plotly")
    out = tmp_path / "swim.html"
    assert main(["view", str(results), "--out", str(out), "--frames", "4"]) == 0
    assert "wrote viewer: " in capsys.readouterr().out
    html = out.read_text(encoding="utf-8")
    assert "<script src" not in html.lower() and "Plotly.newPlot" in html
    assert main(["view", str(results), "--out", str(out)]) == 2  # exists: refused without --force
    _one_error(capsys.readouterr().err, f"--out: {out} exists; pass --force to replace it")
    assert main(["view", str(results), "--out", str(out), "--force", "--frames", "3"]) == 0


@pytest.mark.parametrize("argv, start", [
    (["animate", "{res}", "--out", "{tmp}/a.png"], "--out: expected a file name ending in .gif or .mp4"),
    (["animate", "{res}", "--out", "{tmp}/a.gif", "--frames", "1"], "--frames: expected an integer ≥ 2, got 1"),
    (["animate", "{res}", "--out", "{tmp}/a.gif", "--max-mb", "0"], "--max-mb: expected a finite number"),
    (["animate", "{res}", "--out", "{tmp}/a.gif", "--fps", "-1"], "--fps: expected a number of frames per second"),
    (["animate", "{res}", "--out", "{tmp}/a.gif", "--max-mb", "nan"], "--max-mb: expected a finite number"),
    (["view", "{res}", "--out", "{tmp}/a.gif"], "--out: expected a file name ending in .html or .htm"),
    (["view", "{res}", "--out", "{tmp}"], "--out: expected a file name ending in .html"),
    (["animate", "{res}"], "the following arguments are required: --out"),
])
def test_usage_errors_are_one_line_with_status_2(results, tmp_path, capsys, argv, start):
    argv = [a.format(res=results, tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    _one_error(capsys.readouterr().err, start)
    assert not any(tmp_path.iterdir())  # nothing written


@pytest.mark.parametrize("cmd, suffix", [("animate", "gif"), ("view", "html")])
def test_a_missing_or_bad_results_file_is_one_line_with_status_1(tmp_path, capsys, cmd, suffix):
    if cmd == "view":
        pytest.importorskip("plotly")
    missing = tmp_path / "none.npz"
    assert main([cmd, str(missing), "--out", str(tmp_path / f"x.{suffix}")]) == 1
    _one_error(capsys.readouterr().err, f"{missing}: results file not found")
    bad = tmp_path / "bad.npz"
    bad.write_text("not a zip")
    assert main([cmd, str(bad), "--out", str(tmp_path / f"x.{suffix}")]) == 1
    _one_error(capsys.readouterr().err, f"{bad}: not an .npz results file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.npz"]


def test_the_animation_places_the_body_from_the_recorded_kinematics(results):
    # what the animation and the viewer draw: the mesh at the recorded poses (to rounding, 1e-13 m)
    from eelsim.viz.figures import body_mesh

    d = eio.load_arrays(results)
    mesh = body_mesh(d)
    R, p = mesh.poses(len(d["time"]) - 1)
    np.testing.assert_allclose(p, d["body_positions"][-1], atol=1e-13)
    np.testing.assert_allclose(R, d["body_rotations"][-1], atol=1e-13)


def test_save_frame_writes_one_frame_as_png(results, tmp_path):
    from eelsim.viz.animate import save_frame

    out = save_frame(results, tmp_path / "f.png", time=0.25, dpi=40)
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size == (400, 224)  # 10 × 5.6 in at 40 dpi
