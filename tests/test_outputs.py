"""Issue 22, single-file outputs: what eelsim export / animate / view may write, and what a controller's
samples keep. Each case: the fault (an existing file, a link, a FIFO, the input itself, an empty path, a
file appearing meanwhile), then the one-line refusal and the file left exactly as it was."""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest

import eelsim
import eelsim.export
from eelsim import cli
from eelsim.io.atomic import TEMP, write_bytes
from eelsim.io.folderlock import LOCK_NAME
from eelsim.io.outputs import OutputExistsError, check_output
from eelsim.runs.rundir import MANIFEST


def _run(capsys, *argv):
    status = cli.main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err.strip().splitlines()


def _no_temporaries(folder):
    return [p.name for p in folder.iterdir() if TEMP.match(p.name)] == []


def test_export_does_not_replace_a_file_without_force(tmp_path, capsys):
    out = tmp_path / "mine.urdf"
    out.write_text("my own robot\n")
    status, _, err = _run(capsys, "export", "--out", str(out))
    assert status == 2 and len(err) == 1 and err[0] == f"eelsim: error: --out: {out} exists; pass --force to replace it"
    assert out.read_text() == "my own robot\n"
    status, stdout, _ = _run(capsys, "export", "--out", str(out), "--force")
    assert status == 0 and out.read_text().startswith("<?xml") and "<robot" in out.read_text()
    assert _no_temporaries(tmp_path)


def test_export_refuses_to_write_over_its_own_config(tmp_path, capsys):
    cfg = tmp_path / "robot.toml"
    cfg.write_text("[robot]\nn_modules = 4\n")
    for option in ("--out", "--mjcf"):
        target = tmp_path / "robot.toml" if option == "--out" else tmp_path / "robot.xml"
        if option == "--mjcf":
            os.link(cfg, target)  # the same file under an MJCF name
        status, _, err = _run(capsys, "export", str(cfg), "--format", "urdf", option, str(target), "--force") \
            if option == "--out" else _run(capsys, "export", str(cfg), option, str(target), "--force")
        assert status == 2 and len(err) == 1 and "is also the command's input" in err[0] and option in err[0], err
    assert cfg.read_text() == "[robot]\nn_modules = 4\n"


@pytest.mark.parametrize("kind", ["symlink", "dangling symlink", "fifo", "directory"])
def test_export_never_follows_nor_replaces_what_is_not_a_regular_file(tmp_path, capsys, kind):
    target, out = tmp_path / "target.urdf", tmp_path / "eel.urdf"
    target.write_text("the link's target\n")
    if kind == "symlink":
        out.symlink_to(target)
    elif kind == "dangling symlink":
        out.symlink_to(tmp_path / "nowhere.urdf")
    elif kind == "fifo":
        os.mkfifo(out)
    else:
        out.mkdir()
    status, _, err = _run(capsys, "export", "--out", str(out), "--force")
    expected = {"symlink": "a symbolic link", "dangling symlink": "a symbolic link", "fifo": "a FIFO",
                "directory": "a directory"}[kind]
    assert status == 2 and len(err) == 1 and f"--out: {out} is {expected}" in err[0], err
    assert target.read_text() == "the link's target\n"
    assert out.is_symlink() if "symlink" in kind else (out.is_fifo() if kind == "fifo" else out.is_dir())
    assert _no_temporaries(tmp_path)


def test_export_writes_to_standard_output_with_a_dash(capsys):
    status, out, err = _run(capsys, "export", "--format", "mjcf", "--out", "-")
    assert status == 0 and err == [] and out.startswith("<mujoco") and out.rstrip().endswith("</mujoco>")
    assert out == eelsim.export.to_mjcf(eelsim.paper_model(), timestep=5e-3)
    status, _, err = _run(capsys, "export", "--out", "-")
    assert status == 2 and "--format" in err[0] and "standard output" in err[0]


def test_export_mjcf_needs_an_mjcf_name(tmp_path, capsys):
    status, _, err = _run(capsys, "export", "--mjcf", str(tmp_path / "run.npz"))
    assert status == 2 and err == [f"eelsim: error: --mjcf: expected a file name ending in .xml or .mjcf, got "
                                   f"{str(tmp_path / 'run.npz')!r}"]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv", [["simulate", "--out", ""], ["export", "--out", " "], ["export", "--mjcf", ""],
                                  ["compare-fluids", "--out", ""]])
def test_an_empty_output_path_is_refused_by_every_command(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    status, _, err = _run(capsys, *argv)
    assert status == 2 and len(err) == 1 and err[0].startswith(f"eelsim: error: {argv[1]}: expected a path"), err
    assert list(tmp_path.iterdir()) == []


def test_an_empty_output_dir_in_a_config_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text('[output]\ndir = ""\n')
    status, _, err = _run(capsys, "simulate", "c.toml", "--quiet")
    assert status == 2 and err == ["eelsim: error: output.dir: expected a folder name, got ''"]
    assert [p.name for p in tmp_path.iterdir()] == ["c.toml"]


def test_a_file_appearing_meanwhile_is_never_overwritten(tmp_path):
    """replace=False publishes with os.link: a file created after the check is kept, the temporary removed."""
    out = tmp_path / "eel.html"
    assert check_output(out, replace=False) == out  # free at the check
    out.write_text("another writer's page\n")  # … then another writer gets there first
    with pytest.raises(OutputExistsError, match=r"eel\.html exists; pass --force to replace it"):
        write_bytes(out, b"ours", replace=False)
    assert out.read_text() == "another writer's page\n" and _no_temporaries(tmp_path)
    assert write_bytes(tmp_path / "new.html", b"ours", replace=False).read_bytes() == b"ours"


def test_the_api_writers_refuse_links_and_keep_files_without_replace(tmp_path):
    model = eelsim.paper_model(3)
    target = tmp_path / "elsewhere.xml"
    target.write_text("keep me\n")
    link = tmp_path / "eel.xml"
    link.symlink_to(target)
    with pytest.raises(ValueError, match=r"is a symbolic link; expected a regular file name"):
        eelsim.export.write_mjcf(model, link)
    assert target.read_text() == "keep me\n" and link.is_symlink()
    with pytest.raises(OutputExistsError):
        eelsim.export.write_urdf(model, target, replace=False)
    assert target.read_text() == "keep me\n"
    assert eelsim.export.write_urdf(model, target).read_text().startswith("<?xml")  # replace=True: the default


@pytest.mark.parametrize("command, suffix", [("view", ".html"), ("animate", ".gif")])
def test_view_and_animate_refuse_their_own_input_and_links(tmp_path, capsys, command, suffix):
    results = tmp_path / f"swim{suffix}"  # the input under the output's suffix, so only the identity is refused
    results.write_bytes(b"not read: refused before")
    status, _, err = _run(capsys, command, str(results), "--out", str(results), "--force")
    assert status == 2 and len(err) == 1 and "is also the command's input" in err[0], err
    link = tmp_path / f"page{suffix}"
    link.symlink_to(tmp_path / "elsewhere")
    status, _, err = _run(capsys, command, str(results), "--out", str(link), "--force")
    assert status == 2 and "is a symbolic link" in err[0] and not (tmp_path / "elsewhere").exists()
    assert results.read_bytes() == b"not read: refused before"


class _OneBuffer(eelsim.control.Controller):
    """The built-in PD's torques, returned as users often do: one output array, rewritten in place at every
    call (or, with ``fresh``, a new array each time)."""

    def __init__(self, gait, fresh):
        self.pd, self.fresh, self.buf = eelsim.control.PD(gait), fresh, None

    def reference(self, t, state, model):
        return self.pd.reference(t, state, model)

    def torques(self, t, state):
        tau = np.array(self.pd.torques(t, state))
        if self.fresh:
            return tau
        if self.buf is None:
            self.buf = np.empty_like(tau)
        self.buf[:] = tau
        return self.buf


def test_samples_keep_what_a_controller_returned_at_each_step():
    """A controller that returns one buffer rewritten in place: every sample of commanded_torques was the
    last value returned before; now each keeps its own, bit for bit those of a controller returning fresh
    arrays."""
    model, wave = eelsim.paper_model(4), eelsim.TravellingWave()
    a = eelsim.simulate(model, _OneBuffer(wave, fresh=False), 0.1, 5e-3)
    b = eelsim.simulate(model, _OneBuffer(wave, fresh=True), 0.1, 5e-3)
    assert a.info["loop"] == "python"
    assert np.array_equal(a.commanded_torques, b.commanded_torques)
    assert len(np.unique(a.commanded_torques[:, 0, 2])) == len(a.time)  # each sample its own (aliased: one value)
    assert np.array_equal(a.head_position, b.head_position)


# --- animate: reported written only when the encoder succeeded and the file reads back whole ---------

@pytest.fixture(scope="module")
def swim_results(tmp_path_factory):
    d = tmp_path_factory.mktemp("swim")
    (d / "c.toml").write_text("[robot]\nn_modules = 3\n[simulation]\nduration = 0.2\n")
    assert cli.main(["simulate", str(d / "c.toml"), "--out", str(d / "run"), "--no-figures", "--quiet"]) == 0
    return d / "run" / "results.npz"


def _fake_ffmpeg(tmp_path, monkeypatch, body):
    pytest.importorskip("imageio_ffmpeg")
    import imageio_ffmpeg

    exe = tmp_path / "ffmpeg"
    exe.write_text("#!/bin/sh\ncat > /dev/null\nfor out; do :; done\n" + body)  # $out: the last argument
    exe.chmod(0o755)
    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", lambda: str(exe))


def test_an_encoder_failure_is_an_error_not_a_written_file(tmp_path, capsys, monkeypatch, swim_results):
    """ffmpeg on a full disk: its trailer fails, it exits 1 (the old code said "wrote animation")."""
    _fake_ffmpeg(tmp_path, monkeypatch, 'printf "\\000\\000\\000\\030ftypisom" > "$out"\n'
                 'echo "Error writing trailer of $out: No space left on device" >&2\nexit 1\n')
    out = tmp_path / "videos" / "swim.mp4"
    status, stdout, err = _run(capsys, "animate", str(swim_results), "--out", str(out), "--frames", "3", "--quiet")
    assert status == 1 and len(err) == 1 and stdout == "", (stdout, err)
    assert err[0].startswith(f"eelsim: error: {out}: ffmpeg failed (exit 1): Error writing trailer") and \
        err[0].endswith("No space left on device"), err
    assert not out.exists() and _no_temporaries(out.parent)


def test_a_truncated_encoding_is_refused(tmp_path, monkeypatch, swim_results):
    """ffmpeg exits 0 but the file is cut short (an mdat box of 1000 bytes holding 8): not published."""
    from eelsim.viz.animate import AnimationError, animate

    _fake_ffmpeg(tmp_path, monkeypatch, 'printf "\\000\\000\\000\\030ftypisom\\000\\000\\002\\000isomiso2'
                 '\\000\\000\\003\\350mdat12345678" > "$out"\nexit 0\n')
    out = tmp_path / "swim.mp4"
    with pytest.raises(AnimationError, match=r"does not read back as a whole MP4 \(boxes \['ftyp', 'mdat'\]"):
        animate(swim_results, out, frames=3, progress=False)
    assert not out.exists() and _no_temporaries(tmp_path)


def test_a_killed_animates_temporary_is_removed_by_the_next(tmp_path, swim_results):
    from eelsim.io.atomic import temp_name
    from eelsim.viz.animate import animate

    dead = subprocess.Popen(["true"])
    dead.wait()
    left = tmp_path / temp_name("swim.gif").replace(f"-{os.getpid()}.", f"-{dead.pid}.")
    left.write_bytes(b"half a gif")
    assert TEMP.match(left.name)
    animate(swim_results, tmp_path / "swim.gif", frames=3, progress=False)
    assert not left.exists() and (tmp_path / "swim.gif").read_bytes()[:6] == b"GIF89a"


def test_plot_does_not_replace_a_users_file_of_a_figures_name(tmp_path, capsys, swim_results):
    out = tmp_path / "figs"
    out.mkdir()
    mine = out / "head_trajectory.png"
    mine.write_bytes(b"my own figure")
    status, _, err = _run(capsys, "plot", str(swim_results), "--out", str(out))
    assert status == 2 and len(err) == 1, err
    assert "eelsim did not write but would replace (head_trajectory.png)" in err[0] and "--force" in err[0]
    assert mine.read_bytes() == b"my own figure"
    assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME, "head_trajectory.png"]  # the lock stays: it is free
    # what plot writes it lists, so it may redraw it; --force takes the user's file too
    status, _, _ = _run(capsys, "plot", str(swim_results), "--out", str(out), "--force")
    assert status == 0 and mine.read_bytes().startswith(b"\x89PNG")
    listed = set(json.loads((out / MANIFEST).read_text())["files"])
    assert {"head_trajectory.png", "joint_angles.png"} <= listed
    before = {p.name for p in out.iterdir()}
    assert _run(capsys, "plot", str(swim_results), "--out", str(out))[0] == 0  # its own figures: redrawn
    assert {p.name for p in out.iterdir()} == before and _no_temporaries(out)


def test_plot_into_the_runs_own_folder_redraws_and_lists_its_figures(tmp_path, capsys, swim_results):
    run = tmp_path / "run"
    for p in swim_results.parent.iterdir():
        if p.is_file():
            (run / p.name).parent.mkdir(exist_ok=True)
            (run / p.name).write_bytes(p.read_bytes())
    assert _run(capsys, "plot", str(run / "results.npz"))[0] == 0  # the --no-figures run had none
    listed = set(json.loads((run / MANIFEST).read_text())["files"])
    assert "results.npz" in listed and "head_trajectory.png" in listed
    assert _run(capsys, "plot", str(run / "results.npz"))[0] == 0


def test_compare_fluids_does_not_replace_a_users_files(tmp_path, capsys):
    out = tmp_path / "cmp"
    out.mkdir()
    (out / "compare_fluids.csv").write_text("mine\n")
    argv = ["compare-fluids", "--models", "morison", "--duration", "6", "--dt", "0.02", "--out", str(out)]
    status, stdout, err = _run(capsys, *argv)
    assert status == 2 and len(err) == 1 and "(compare_fluids.csv)" in err[0] and stdout == ""  # before the swims
    assert (out / "compare_fluids.csv").read_text() == "mine\n"
    assert _run(capsys, *argv, "--force")[0] == 0
    assert (out / "compare_fluids.csv").read_text().startswith("model,")
    assert set(json.loads((out / MANIFEST).read_text())["files"]) == {"compare_fluids.csv", "compare_fluids.json",
                                                                     "compare_fluids.png"}
    assert _run(capsys, *argv)[0] == 0  # its own files, listed: replaced
