"""Long runs stay bounded and safe: bounds before work, incremental checkpoints, signals, orphans and
the no-overwrite rule of the output directory (issue 9)."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_cli import SMALL as CLI_SMALL

import eelsim
from eelsim import io as eio
from eelsim import runs as eruns
from eelsim.cli import main
from eelsim.io import checkpoints
from eelsim.io.atomic import remove_orphans, temp_name
from eelsim.io.npz import Pieces, read_headers, write_npz
from eelsim.runs import chunked
from eelsim.sim import resources

SRC = str(Path(eelsim.__file__).resolve().parents[1])
# the small robot of the CLI tests (3 modules, 0.25 s, a checkpoint every 0.125 s), without figures
SMALL = CLI_SMALL.replace("snapshots = 3\ndpi = 40\n", "figures = false\n")
assert "figures = false" in SMALL


@pytest.fixture(scope="module")
def vacuum():
    return eelsim.paper_model(fluid=None, leg_length=None), eelsim.TravellingWave(ramp_time=0.2)


@pytest.fixture(scope="module")
def small():
    model = eelsim.paper_model(3)
    return model, eelsim.simulate(model, eelsim.TravellingWave(ramp_time=0.05), 0.1, 0.01)


def _one_line(err: str, start: str):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("eelsim: error: " + start), err


def _interrupt_at(monkeypatch, call: int):
    """Make the chunked runs' simulate raise KeyboardInterrupt at its ``call``-th call; returns the real one."""
    real, calls = chunked.simulate, []

    def interrupting(*args, **kwargs):
        calls.append(1)
        if len(calls) == call:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(chunked, "simulate", interrupting)
    return real


def _tree(path: Path) -> list[str]:
    return sorted(str(p.relative_to(path)) for p in path.rglob("*")) if path.exists() else []


# --- bounds before work ---------------------------------------------------------------------------

@pytest.mark.parametrize("argv, toml, start", [
    (["--dt", "1e-300"], "", "simulation.duration: 20 s at simulation.dt = 1e-300 s is 2e+301 steps, more than the "
                             "cap of 1e+09 steps"),
    (["--duration", "1e300", "--no-check"], "", "simulation.duration: 1e+300 s at simulation.dt = 0.005 s is 2e+302 "
                                                "steps, more than the cap of 1e+09 steps"),
    (["--duration", "20", "--dt", "1e-8"], "", "simulation.duration: 20 s at simulation.dt = 1e-08 s is 2e+09 steps"),
    ([], "[robot]\nn_modules = 1e19\n", "robot.n_modules: expected an integer"),
    ([], "[robot]\nn_modules = 10000000000000000000\n", "robot.n_modules: expected an integer ≥ 1 and ≤ 1000"),
    ([], "[robot]\nn_modules = 1001\n", "robot.n_modules: expected an integer ≥ 1 and ≤ 1000"),
    ([], "[output]\ncheckpoint_every = 1e-9\n", "output.checkpoint_every: expected 0 (no checkpoints) or ≥ 0.1 s"),
    ([], "[simulation]\nrecord_every = 1e19\n", "simulation.record_every: expected an integer"),
    # 1e8 samples at every step, no checkpoints: 6184 B each (5248 recorded + 8 index + 288 motor power
    # + 640 for head.csv) = 618 GB of memory, refused with the numbers
    (["--duration", "500000", "--record-every", "1"], "[output]\ncheckpoint_every = 0\n",
     "simulation.record_every: the run would record 100000001 samples of 6184 bytes = 618 GB"),
])
def test_absurd_values_are_refused_in_one_line_naming_the_key_and_nothing_is_written(tmp_path, capsys, argv, toml,
                                                                                      start):
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml)
    out = tmp_path / "out"
    assert main(["simulate", str(cfg), "--out", str(out), *argv]) == 2
    _one_line(capsys.readouterr().err, start)
    assert not out.exists()


def test_the_disk_bound_names_the_output_directory(tmp_path, capsys, monkeypatch):
    from eelsim.runs import swim

    monkeypatch.setattr(swim, "free_disk", lambda path: 10**6)  # 1 MB free
    assert main(["simulate", "--out", str(tmp_path / "o"), "--no-check"]) == 2
    _one_line(capsys.readouterr().err, "output.dir: the run writes ≈0.0452 GB (4001 samples, results and checkpoints)"
                                       f" but {tmp_path / 'o'} has 0.001 GB free")


def test_the_memory_bound_honours_the_address_space_limit(tmp_path):
    # ulimit -v 3 GB: 1000 s at dt = 1 ms recording every step, without checkpoints, needs 6.2 GB
    # (6184 B a sample) and is refused, with the process's own limit in the message
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (3 * 2**30, resource.RLIM_INFINITY)); "
            "from eelsim.cli import main; sys.exit(main(sys.argv[1:]))")
    cfg = tmp_path / "c.toml"
    cfg.write_text("[output]\ncheckpoint_every = 0\n")
    run = subprocess.run([sys.executable, "-c", code, "simulate", str(cfg), "--duration", "1000", "--dt", "1e-3",
                          "--record-every", "1", "--out", str(tmp_path / "o")], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": SRC}, timeout=120)
    assert run.returncode == 2, run.stderr
    _one_line(run.stderr, "simulation.record_every: the run would record 1000001 samples of 6184 bytes = 6.18 GB, "
                          "more than the ")
    avail = float(run.stderr.split("more than the ")[1].split(" GB")[0])
    assert avail < 3.3  # the limit's 3.2 GB less what the interpreter already maps, not the machine's 24 GB


def test_api_refuses_steps_and_memory_before_allocating(vacuum):
    model, gait = vacuum
    with pytest.raises(eelsim.errors.ResourceError, match=r"^duration: 20 s at dt = 1e-300 s is 2e\+301 steps"):
        eelsim.simulate(model, gait, 20.0, 1e-300)
    with pytest.raises(eelsim.errors.ResourceError, match=r"^record_every: the run would record 500000001 samples"):
        eelsim.simulate(model, gait, 5e5, 1e-3)


# --- incremental checkpoints ----------------------------------------------------------------------

@pytest.mark.parametrize("record_every", [1, 2, 7])
def test_resume_is_bit_identical_for_any_record_rate(tmp_path, vacuum, monkeypatch, record_every):
    model, gait = vacuum
    full = eelsim.simulate(model, gait, 0.5, 2**-7, record_every=record_every)
    real = _interrupt_at(monkeypatch, 3)
    ck = tmp_path / "ck"
    with pytest.raises(KeyboardInterrupt):
        eruns.simulate_in_chunks(model, gait, 0.5, 2**-7, ck, chunk=0.1, record_every=record_every)
    monkeypatch.setattr(chunked, "simulate", real)
    assert eio.Checkpoint.open(ck).parts == 2
    resumed = eruns.simulate_in_chunks(model, gait, 0.5, 2**-7, ck, chunk=0.1, record_every=record_every, resume=True)
    for name, value in full.series().items():
        np.testing.assert_array_equal(getattr(resumed, name), value, err_msg=name)



def test_a_chunk_that_fails_to_write_in_the_background_stops_the_run_and_resumes(tmp_path, vacuum, monkeypatch):
    """Chunks are written by a writer thread while the next one computes: a write error (a full disk)
    surfaces from the run, the checkpoint keeps exactly the chunks written before it, whole, and a
    resume then equals the uninterrupted swim bit for bit."""
    model, gait = vacuum
    full = eelsim.simulate(model, gait, 0.5, 2**-7)
    real, calls = checkpoints.write_npz, []

    def failing(fh, arrays):
        calls.append(1)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real(fh, arrays)

    monkeypatch.setattr(checkpoints, "write_npz", failing)
    ck = tmp_path / "ck"
    with pytest.raises(OSError, match="No space left"):
        eruns.run_in_chunks(model, gait, 0.5, 2**-7, ck, chunk=0.1)
    monkeypatch.setattr(checkpoints, "write_npz", real)
    assert eio.Checkpoint.open(ck).parts == 2 and not list(ck.glob(".*.tmp"))
    resumed = eruns.simulate_in_chunks(model, gait, 0.5, 2**-7, ck, chunk=0.1, resume=True)
    for name, value in full.series().items():
        np.testing.assert_array_equal(getattr(resumed, name), value, err_msg=name)


def test_a_write_error_behind_another_error_is_noted_not_lost(tmp_path, vacuum, monkeypatch):
    """Chunk 2 fails to write in the background while chunk 3 raises: the run's error carries a note of
    the write's, and the checkpoint holds chunk 1, whole."""
    model, gait = vacuum
    real_write, real_sim, writes, sims = checkpoints.write_npz, chunked.simulate, [], []

    def failing_write(fh, arrays):
        writes.append(1)
        if len(writes) == 2:
            raise OSError(28, "No space left on device")
        return real_write(fh, arrays)

    def failing_sim(*args, **kwargs):
        sims.append(1)
        if len(sims) == 3:
            raise RuntimeError("the third chunk diverged")
        return real_sim(*args, **kwargs)

    monkeypatch.setattr(checkpoints, "write_npz", failing_write)
    monkeypatch.setattr(chunked, "simulate", failing_sim)
    ck = tmp_path / "ck"
    with pytest.raises(RuntimeError, match="third chunk diverged") as info:
        eruns.run_in_chunks(model, gait, 0.5, 2**-7, ck, chunk=0.1)
    assert any("No space left on device" in note for note in getattr(info.value, "__notes__", ()))
    assert eio.Checkpoint.open(ck).parts == 1 and not list(ck.glob(".*.tmp"))

def test_each_checkpoint_writes_only_its_new_samples(tmp_path, vacuum):
    model, gait = vacuum
    ck = eruns.run_in_chunks(model, gait, 0.5, 2**-7, tmp_path / "ck", chunk=0.125)
    parts = sorted((tmp_path / "ck").glob("part-*.npz"))
    assert [read_headers(p)["time"].shape for p in parts] == [(17,), (16,), (16,), (16,)]  # 65 samples, no repeat
    assert ck.samples == 65 and ck.steps == 64
    meta = json.loads((tmp_path / "ck" / "meta.json").read_text())
    assert meta["parts"] == 4 and len(json.dumps(meta)) < 400  # meta.json does not grow with the run


def test_a_version_1_checkpoint_is_converted_and_resumed(tmp_path, vacuum):
    model, gait = vacuum
    full = eelsim.simulate(model, gait, 0.5, 2**-7)
    first = eelsim.simulate(model, gait, 0.25, 2**-7)
    legacy = tmp_path / "checkpoint.npz"
    meta = {"dt": 2**-7, "method": "rk4", "record_every": 1, "fingerprint": "f", "n_modules": 12, "steps": 32}
    np.savez(legacy, **first.series(), _meta=np.array(json.dumps(meta)))
    resumed = eruns.simulate_in_chunks(model, gait, 0.5, 2**-7, tmp_path / "checkpoint", fingerprint="f", resume=True)
    np.testing.assert_array_equal(resumed.head_position, full.head_position)
    assert not legacy.exists() and (tmp_path / "checkpoint" / "meta.json").exists()


def test_streamed_npz_equals_numpys(tmp_path):
    a = np.arange(24.0).reshape(4, 3, 2)
    with open(tmp_path / "s.npz", "wb") as fh:
        write_npz(fh, {"a": Pieces(a.shape, a.dtype, lambda: (a[:1], a[1:3], a[3:])), "b": np.array("text")})
    with np.load(tmp_path / "s.npz") as npz:
        np.testing.assert_array_equal(npz["a"], a)
        assert str(npz["b"]) == "text"
    with open(tmp_path / "bad.npz", "wb") as fh, pytest.raises(ValueError, match="the blocks hold 3 rows"):
        write_npz(fh, {"a": Pieces(a.shape, a.dtype, lambda: (a[:3],))})


def test_sample_bytes_match_a_recorded_sample(small):
    model, result = small
    per = sum(v.nbytes for v in result.series().values()) / result.time.size
    assert per == resources.sample_bytes(model.n_modules, bool(model.modules))
    arrays = eio.result_arrays(result, model)
    file_per = sum(arrays[k].nbytes for k in arrays if arrays[k].shape[:1] == result.time.shape) / result.time.size
    assert file_per == resources.file_sample_bytes(model.n_modules, True)


# --- the output directory -------------------------------------------------------------------------

def test_no_silent_overwrite_and_force_deletes_only_eelsims_files(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SMALL.replace("figures = false", "figures = true\ndpi = 30"))
    out = tmp_path / "out"
    assert main(["simulate", str(cfg), "--out", str(out), "--quiet"]) == 0
    (out / "notes.txt").write_text("mine")
    (out / "old_figure.png").write_text("an earlier run's, listed in its manifest")
    manifest = json.loads((out / ".eelsim-manifest.json").read_text())
    (out / ".eelsim-manifest.json").write_text(json.dumps({"files": manifest["files"] + ["old_figure.png"]}))
    assert main(["simulate", str(cfg), "--out", str(out), "--quiet"]) == 2
    _one_line(capsys.readouterr().err, f"output.dir: {out} holds another run (config.json, head.csv, "
                                       "head_trajectory.png")
    assert main(["simulate", str(cfg), "--out", str(out), "--quiet", "--no-figures", "--force"]) == 0
    assert _tree(out) == [".eelsim-manifest.json", ".eelsim.lock", "config.json", "head.csv", "notes.txt",
                          "results.npz", "summary.json"]
    capsys.readouterr()
    assert main(["simulate", str(cfg), "--out", str(out), "--quiet", "--resume"]) == 0  # finished: nothing to resume
    assert capsys.readouterr().out == f"{out}: the run is already finished (results.npz); nothing to resume\n"


def test_unwritable_out_fails_before_simulating_and_a_failure_leaves_no_empty_folder(tmp_path, capsys, monkeypatch):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SMALL)
    (tmp_path / "file").write_text("")
    called = []
    monkeypatch.setattr(chunked, "simulate", lambda *a, **k: called.append(1))
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "file" / "out"), "--quiet", "--no-check"]) == 1
    _one_line(capsys.readouterr().err, f"output.dir: cannot write into {tmp_path / 'file' / 'out'}")
    assert called == []

    def diverge(*args, **kwargs):
        raise eelsim.errors.SimulationDivergedError("diverged at t = 0.1 s", time=0.1, quantity="state")

    monkeypatch.setattr(chunked, "simulate", diverge)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    assert not (tmp_path / "o").exists()  # not even the checkpoint's empty directory


def test_orphans_of_a_dead_process_are_removed_and_live_ones_kept(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    orphan = tmp_path / f".results.npz.{int(dead.stdout)}.0123abcd.tmp"
    orphan.write_text("half")
    mine = tmp_path / temp_name("results.npz")
    mine.write_text("being written")
    other = tmp_path / ".notes.txt.swp"
    other.write_text("not ours")
    remote = tmp_path / f".results.npz.another-machine-{int(dead.stdout)}.0123abcd.tmp"  # a shared folder
    remote.write_text("being written elsewhere")
    local = tmp_path / temp_name("head.csv").replace(f"-{os.getpid()}.", f"-{int(dead.stdout)}.")
    local.write_text("half")
    assert sorted(remove_orphans(tmp_path)) == sorted([orphan, local])
    assert mine.exists() and other.exists() and remote.exists()


# --- signals --------------------------------------------------------------------------------------

def _start(out: Path, *extra):
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    cmd = [sys.executable, "-m", "eelsim", "simulate", "--duration", "600", "--dt", "1e-3", "--no-figures",
           "--quiet", "--out", str(out), *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_for_parts(out: Path, proc, parts: int, timeout: float = 120.0):
    meta = out / "checkpoint" / "meta.json"
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            pytest.fail(f"the run ended early: {proc.communicate()}")
        try:
            if json.loads(meta.read_text())["parts"] >= parts:
                return
        except (FileNotFoundError, ValueError, KeyError):
            pass
        time.sleep(0.05)
    proc.kill()
    proc.communicate()
    pytest.fail("no checkpoint appeared")


def _temporaries(out: Path) -> list[str]:
    return [p for p in _tree(out) if p.endswith(".tmp")]


def test_sigterm_checkpoints_prints_the_resume_command_and_exits_143(tmp_path):
    out = tmp_path / "run"
    proc = _start(out)
    _wait_for_parts(out, proc, 2)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, stderr
    lines = stderr.strip().splitlines()
    assert lines[-1] == ("eelsim: error: interrupted by SIGTERM; to continue: eelsim simulate --duration 600 "
                         f"--dt 1e-3 --no-figures --quiet --out {out} --resume")
    assert _temporaries(out) == [] and not (out / "results.npz").exists()
    ck = eio.Checkpoint.open(out / "checkpoint")
    assert ck.parts >= 2 and ck.steps == 5000 * ck.parts  # stopped at a checkpoint (5 s each)
    # resumable: the checkpoint continues the one long run exactly (the first 20 s against the API)
    part = ck.result()
    direct = eelsim.simulate(eelsim.paper_model(), eelsim.TravellingWave(), 10.0, 1e-3, record_every=5)
    np.testing.assert_array_equal(part.head_position[:direct.time.size], direct.head_position)


def test_sigkill_at_a_random_instant_leaves_no_orphan_after_the_next_run(tmp_path):
    rng = random.Random(9)
    out = tmp_path / "run"
    for _ in range(2):
        proc = _start(out, "--resume")
        _wait_for_parts(out, proc, 1 + len(list((out / "checkpoint").glob("part-*.npz"))))
        time.sleep(rng.uniform(0.0, 0.3))  # somewhere inside the next chunk or its writes
        proc.kill()
        proc.communicate()  # closes its pipes
    # the next run in that folder continues and cleans up whatever the kills left; it runs to 30 s, or
    # past the checkpoint when the killed runs got further (a 5 s chunk takes ≈0.1 s on an idle machine,
    # so the kills' sleeps of up to 0.3 s can land beyond 30 s)
    reached = eio.Checkpoint.open(out / "checkpoint").steps * 1e-3
    duration = max(30, 5 * (int(reached // 5) + 2))
    proc = _start(out, "--resume", "--duration", str(duration))
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    assert _temporaries(out) == [] and not (out / "checkpoint").exists()
    data = eio.load_arrays(out / "results.npz", mmap=True)
    assert data["time"].shape == (200 * duration + 1,) and data["time"][-1] == float(duration)


# --- small ones -----------------------------------------------------------------------------------

def test_the_compile_notice_fires_once_and_only_for_the_fast_path():
    import numba

    from eelsim.fast.runtime.notice import compile_notice

    def ours(x):
        return x + 1

    def theirs(x):
        return x + 2

    ours.__module__ = "eelsim.fast.kernels.passes"  # as the fast path's own functions (numba caches nothing here)
    seen = []
    with compile_notice(seen.append):
        numba.njit(theirs)(1)
        assert seen == []  # another package's compilation says nothing
        numba.njit(ours)(1)
        numba.njit(ours)(2.0)
    assert len(seen) == 1


def test_no_resume_hint_without_a_checkpoint(tmp_path, capsys, monkeypatch):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SMALL)

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(chunked, "simulate", interrupt)  # in the first chunk: nothing to resume
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 130
    _one_line(capsys.readouterr().err, "interrupted by SIGINT")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv, start", [
    (["--duration", "-1"], "--duration: expected a finite number > 0 [s], got -1.0"),
    (["--duration", "1", "--dt", "0.3"], "--dt: duration 1.0 s is not a whole number of steps of 0.3 s"),
    (["--workers", "0"], "--workers: expected an integer ≥ 1, got 0"),
    (["--models", "foam"], "--models: unknown fluid model 'foam'"),
])
def test_compare_fluids_usage_errors_exit_2(capsys, argv, start):
    assert main(["compare-fluids", *argv]) == 2
    _one_line(capsys.readouterr().err, start)


def test_compare_fluids_swims_the_robot_of_a_config(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[robot]\nn_modules = 4\n[gait]\nperiod = 1.0\nramp_time = 0.5\n")
    out = tmp_path / "cf"
    assert main(["compare-fluids", str(cfg), "--models", "morison", "kirchhoff", "--duration", "3", "--dt", "0.01",
                 "--out", str(out)]) == 0
    rows = json.loads((out / "compare_fluids.json").read_text())["rows"]
    assert [r["model"] for r in rows] == ["morison", "kirchhoff"]
    assert len(rows[0]["period_speed"]) == 3  # the config's period (1 s), not the paper's 3 s


# --- what the review found (nothing of the user's is deleted, readers never write, …) -------------

def test_force_never_deletes_files_eelsim_did_not_write(tmp_path, capsys):
    out = tmp_path / "mine"
    (out / "checkpoint").mkdir(parents=True)
    (out / "checkpoint" / "weights.pt").write_text("precious")
    (out / "config.json").write_text('{"mine": 1}')
    for extra in ([], ["--force"]):
        assert main(["simulate", "--out", str(out), "--quiet", "--no-check", "--duration", "0.1", *extra]) == 2
        _one_line(capsys.readouterr().err, f"output.dir: {out} holds files that eelsim did not write but would "
                                           "replace (checkpoint, config.json)")
    assert (out / "checkpoint" / "weights.pt").read_text() == "precious"
    assert (out / "config.json").read_text() == '{"mine": 1}'


def test_a_checkpoint_path_holding_other_files_is_refused_not_emptied(tmp_path, vacuum):
    model, gait = vacuum
    (tmp_path / "thesis").mkdir()
    (tmp_path / "thesis" / "thesis.tex").write_text("years of work")
    with pytest.raises(ValueError, match=r"holds files that are not an eelsim checkpoint's \(thesis\.tex\); "
                                         "nothing was deleted"):
        eruns.simulate_in_chunks(model, gait, 0.125, 2**-7, tmp_path / "thesis", chunk=0.0625)
    assert (tmp_path / "thesis" / "thesis.tex").read_text() == "years of work"


def test_readers_never_change_a_checkpoint_and_a_second_writer_is_refused(tmp_path, vacuum, monkeypatch):
    model, gait = vacuum
    ck = tmp_path / "ck"
    seen = []
    real = checkpoints.Checkpoint._write_meta

    def read_between_part_and_meta(self):
        if self.parts >= 2:  # the new part is on disk, meta.json does not list it yet
            seen.append(len(eio.load_checkpoint(ck)[0].time))
            with pytest.raises(ValueError, match="another eelsim run is writing this checkpoint now"):
                eruns.simulate_in_chunks(model, gait, 0.25, 2**-7, ck, chunk=0.0625, resume=True)
        real(self)

    monkeypatch.setattr(checkpoints.Checkpoint, "_write_meta", read_between_part_and_meta)
    done = eruns.simulate_in_chunks(model, gait, 0.25, 2**-7, ck, chunk=0.0625)
    assert seen == [9, 17, 25] and done.time.size == 33  # every part survived the readers


def test_a_failed_version_1_conversion_keeps_the_version_1_file(tmp_path, vacuum, monkeypatch):
    model, gait = vacuum
    first = eelsim.simulate(model, gait, 0.25, 2**-7)
    legacy = tmp_path / "checkpoint.npz"
    meta = {"dt": 2**-7, "method": "rk4", "record_every": 1, "fingerprint": "f", "n_modules": 12, "steps": 32}
    np.savez(legacy, **first.series(), _meta=np.array(json.dumps(meta)))
    before = legacy.read_bytes()

    def disk_full(self, part, steps):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(checkpoints.Checkpoint, "append", disk_full)
    with pytest.raises(OSError, match="No space left"):
        eruns.simulate_in_chunks(model, gait, 0.5, 2**-7, tmp_path / "checkpoint", fingerprint="f", resume=True)
    assert legacy.read_bytes() == before and not (tmp_path / "checkpoint" / "meta.json").exists()


def test_memory_mapped_results_are_aligned_and_analysed_like_the_in_memory_ones(tmp_path, small):
    model, result = small
    eio.save_results(result, model, None, tmp_path)
    mapped = eio.load_results(tmp_path / "results.npz", mmap=True)
    assert all(getattr(mapped, k).flags.aligned for k in ("time", "theta", "wrenches", "body_twists"))
    a, b = eelsim.energy_budget(model, result), eelsim.energy_budget(model, mapped)
    np.testing.assert_array_equal(a.joint_work, b.joint_work)


def test_extending_a_checkpoint_that_ends_off_the_record_grid_is_refused(tmp_path, vacuum):
    model, gait = vacuum
    eruns.simulate_in_chunks(model, gait, 5 * 2**-7, 2**-7, tmp_path / "ck", chunk=0.5, record_every=2)
    with pytest.raises(ValueError, match=r"ends at step 5, the end of a shorter run and not a multiple of "
                                         r"record_every = 2"):
        eruns.simulate_in_chunks(model, gait, 10 * 2**-7, 2**-7, tmp_path / "ck", chunk=0.5, record_every=2,
                               resume=True)


def test_a_signal_during_the_last_chunk_still_stops_before_assembly(tmp_path, vacuum):
    model, gait = vacuum
    with pytest.raises(eelsim.errors.Interrupted) as info:
        eruns.run_in_chunks(model, gait, 0.25, 2**-7, tmp_path / "ck", chunk=0.125, should_stop=lambda: "SIGTERM")
    assert info.value.signal == "SIGTERM" and info.value.steps == 16  # the first chunk, checkpointed
    ck = eruns.run_in_chunks(model, gait, 0.25, 2**-7, tmp_path / "ck", chunk=0.125, resume=True)
    assert ck.steps == 32


def test_the_resume_command_drops_force(tmp_path, capsys, monkeypatch):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SMALL)
    _interrupt_at(monkeypatch, 2)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "o"), "--quiet", "--force"]) == 130
    _one_line(capsys.readouterr().err, f"interrupted by SIGINT; to continue: eelsim simulate {cfg} --out "
                                       f"{tmp_path / 'o'} --quiet --resume")


@pytest.mark.parametrize("kw, error, match", [
    (dict(models=[None]), TypeError, r"^models\[0\]: expected an EelModel"),
    (dict(threads=0), ValueError, r"^threads: expected an integer ≥ 1, got 0"),
    (dict(threads="x"), ValueError, r"^threads: expected an integer ≥ 1, got 'x'"),
])
def test_simulate_batch_names_bad_members_and_threads(kw, error, match):
    args = dict(models=eelsim.paper_model(3, leg_length=None), gaits=eelsim.TravellingWave(), duration=0.05,
                dt=5e-3) | kw
    with pytest.raises(error, match=match):
        eelsim.simulate_batch(**args)


class _FakeDispatcher:
    def __init__(self, module, name):
        def f():
            pass

        f.__module__, f.__name__ = module, name
        self.py_func = f


def test_the_compile_progress_warns_once_then_informs_at_most_5_s_apart(caplog, monkeypatch):
    # the real heartbeat on a 50 ms schedule (its 4.5 s one, shrunk), driven by fake compile events
    import logging
    import time

    from eelsim.fast.runtime import notice

    monkeypatch.setattr(notice, "EVERY", 0.05)
    monkeypatch.setattr(notice, "_EARLY", 0.0)
    progress = notice._Progress()
    caplog.set_level(logging.INFO, logger="eelsim.compile")
    theirs = _FakeDispatcher("scipy.something", "f")
    progress.on_start(theirs)  # another package's compilation: nothing
    progress.on_end(theirs)
    assert caplog.records == [] and progress.depth == 0
    outer, inner = _FakeDispatcher("eelsim.fast.loops.prescribed", "run"), _FakeDispatcher("eelsim.fast.kernels.x", "y")
    progress.on_start(outer)
    progress.on_start(inner)  # nested: one burst, one heartbeat thread
    time.sleep(0.32)
    progress.on_end(inner)
    progress.on_end(outer)
    time.sleep(0.15)
    done = len(caplog.records)
    time.sleep(0.15)
    assert len(caplog.records) == done  # the heartbeat stopped with the burst
    first, *beats = caplog.records
    assert first.levelno == logging.WARNING and first.getMessage().startswith("compiling the fast path: once per")
    assert "cached in" in first.getMessage()
    assert all(b.levelno == logging.INFO and b.getMessage().startswith("still compiling the fast path: ")
               for b in beats)
    assert 4 <= len(beats) <= 7 and "(now kernels.x.y)" in beats[0].getMessage()
    stamps = [r.created for r in caplog.records]
    assert max(b - a for a, b in zip(stamps, stamps[1:], strict=False)) < 0.05 + 0.04  # one EVERY apart, ± jitter
    progress.on_start(outer)  # a later burst: INFO again, no second WARNING
    time.sleep(0.08)
    progress.on_end(outer)
    assert sum(r.levelno == logging.WARNING for r in caplog.records) == 1 and len(caplog.records) > done


def test_the_cli_shows_the_compile_progress_unless_quiet(tmp_path, capsys):
    import logging

    from eelsim.fast.runtime import notice

    cfg = tmp_path / "c.toml"
    cfg.write_text(SMALL)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "a"), "--no-figures"]) == 0
    assert notice.log.getEffectiveLevel() == logging.INFO
    capsys.readouterr()
    notice.log.warning("compiling the fast path: test")
    notice.log.info("still compiling the fast path: 5 s so far (now test)")
    err = capsys.readouterr().err
    assert "eelsim: WARNING: compiling the fast path: test" in err
    assert "eelsim: INFO: still compiling the fast path: 5 s so far" in err
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "b"), "--no-figures", "--quiet"]) == 0
    assert notice.log.getEffectiveLevel() == logging.ERROR
