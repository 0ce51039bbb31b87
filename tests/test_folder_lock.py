"""Issue 22, the lock of an output folder: a folder a live eelsim process writes is refused to every other
writer, --force included, naming the holder; the lock file is never deleted by --force; forked workers do
not keep it; two processes racing on one folder never both run."""

from __future__ import annotations

import json
import os
import random
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from eelsim import cli
from eelsim.errors import FolderBusyError
from eelsim.io import load_arrays
from eelsim.io.folderlock import LOCK_NAME, close_inherited, lock_folder

SMALL = "[robot]\nn_modules = 3\n[simulation]\nduration = 0.5\n[output]\nfigures = false\ncheckpoint_every = 0.1\n"


def _run(capsys, *argv):
    status = cli.main(list(argv))
    _, err = capsys.readouterr()
    return status, err.strip().splitlines()


@pytest.fixture
def cfg(tmp_path):
    p = tmp_path / "small.toml"
    p.write_text(SMALL)
    return p


def test_a_live_run_folder_is_refused_to_force_and_resume(tmp_path, capsys, cfg):
    out = tmp_path / "run"
    assert _run(capsys, "simulate", str(cfg), "--out", str(out), "--quiet")[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    with lock_folder(out, command="eelsim simulate (the live run)"):
        for extra in (["--force"], ["--resume"], []):
            status, err = _run(capsys, "simulate", str(cfg), "--out", str(out), "--quiet", *extra)
            assert status == 1 and len(err) == 1, err
            assert err[0].startswith(f"eelsim: error: output.dir: {out} is being written by pid {os.getpid()} on "
                                     f"{socket.gethostname()} ('eelsim simulate (the live run)', since "), err
        status, err = _run(capsys, "plot", str(out / "results.npz"))  # not into a live run's folder either
        assert status == 1 and "is being written by" in err[0]
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.name != LOCK_NAME} == \
        {k: v for k, v in before.items() if k != LOCK_NAME}
    assert _run(capsys, "simulate", str(cfg), "--out", str(out), "--quiet", "--force")[0] == 0  # released: fine
    assert (out / LOCK_NAME).is_file()  # --force never deletes the lock


def test_the_lock_names_its_holder_and_is_refused_through_a_symlink(tmp_path):
    d = tmp_path / "study"
    with lock_folder(d, command="eelsim sweep s.toml --out study") as lock:
        held = json.loads((d / LOCK_NAME).read_text())
        assert held["pid"] == os.getpid() and held["command"] == "eelsim sweep s.toml --out study"
        with pytest.raises(FolderBusyError, match=r"is being written by pid \d+ .*'eelsim sweep s.toml --out study'"):
            lock_folder(d)
        assert lock.fd >= 0
    e = tmp_path / "linked"
    e.mkdir()
    (e / LOCK_NAME).symlink_to(tmp_path / "elsewhere")
    with pytest.raises(FolderBusyError, match=r"cannot open the lock .*a symlink there is refused"):
        lock_folder(e)
    assert not (tmp_path / "elsewhere").exists()


def test_a_folder_the_lock_created_and_nothing_used_is_removed(tmp_path):
    d = tmp_path / "a" / "b"
    with lock_folder(d):
        assert (d / LOCK_NAME).is_file()
    assert not d.exists()
    with lock_folder(d):
        (d / "kept.txt").write_text("x")
    assert sorted(p.name for p in d.iterdir()) == [LOCK_NAME, "kept.txt"]


def test_a_forked_child_does_not_keep_the_parents_lock(tmp_path):
    d = tmp_path / "run"
    lock = lock_folder(d)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: as a sweep's pool worker does
        close_inherited()
        os.close(r)
        os.write(w, b"x")
        time.sleep(3)
        os._exit(0)
    try:
        os.close(w)
        assert os.read(r, 1) == b"x"
        lock.release()
        with lock_folder(d):  # the child is alive, and holds nothing
            pass
    finally:
        os.kill(pid, 9)
        os.waitpid(pid, 0)


def test_a_sweep_folder_is_locked_too(tmp_path, capsys):
    sweep = tmp_path / "s.toml"
    sweep.write_text('duration = 0.1\n[[parameters]]\nkey = "gait.period"\nvalues = [2.0]\n')
    out = tmp_path / "study"
    with lock_folder(out, command="another driver"):
        status, err = _run(capsys, "sweep", str(sweep), "--out", str(out), "--force", "--workers", "1")
    assert status == 1 and "is being written by" in err[0] and "another driver" in err[0], err
    assert not out.exists()  # the refused sweep wrote nothing; the folder our lock made went with it


_RACER = r"""
import sys, time
time.sleep(float(sys.argv[3]))
from eelsim.cli import main
sys.exit(main(["simulate", sys.argv[1], "--out", sys.argv[2], "--quiet", "--force"]))
"""


def test_two_processes_racing_on_one_folder_never_both_run(tmp_path, cfg):
    """20 races of two `simulate --force` on one folder, random delays: a refused one names the folder and
    the holder; whatever the interleaving, the folder then holds one whole run (results and summary)."""
    out = tmp_path / "run"
    rng = random.Random(7)
    refused = 0
    for _ in range(20):
        procs = [subprocess.Popen([sys.executable, "-c", _RACER, str(cfg), str(out), f"{rng.uniform(0, 0.6):.3f}"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
        res = [(p.returncode, *p.communicate(timeout=120)) for p in procs]
        res = [(p.returncode, o, e) for p, (_, o, e) in zip(procs, res, strict=True)]
        ok = [r for r in res if r[0] == 0]
        assert ok, res
        for status, _, err in res:
            if status != 0:
                refused += 1
                assert status == 1 and "is being written by pid" in err and str(out) in err, err
        arrays = load_arrays(out / "results.npz")
        assert arrays["time"].shape == (101,) and np.all(np.diff(arrays["time"]) > 0)
        assert json.loads((out / "summary.json").read_text())["duration"] == pytest.approx(0.5)
    assert refused >= 1  # the races did overlap at least once


# --- what --force may delete: only files the manifest says eelsim wrote -----------------------------

def test_force_never_replaces_a_users_file_of_an_eelsim_name(tmp_path, capsys, cfg):
    """A --no-figures run, then the user's own head_trajectory.png in the folder: a --force run with figures
    would write over it, so it is refused (before: replaced); the user's file and the run are kept."""
    out = tmp_path / "run"
    assert _run(capsys, "simulate", str(cfg), "--out", str(out), "--quiet")[0] == 0
    (out / "head_trajectory.png").write_bytes(b"my own figure")
    fig = tmp_path / "figs.toml"
    fig.write_text(SMALL.replace("figures = false", "figures = true"))
    status, err = _run(capsys, "simulate", str(fig), "--out", str(out), "--quiet", "--force")
    assert status == 2 and err == [f"eelsim: error: output.dir: {out} holds files that eelsim did not write but "
                                   "would replace (head_trajectory.png); move them or choose another --out"]
    assert (out / "head_trajectory.png").read_bytes() == b"my own figure" and (out / "results.npz").is_file()


def test_an_unreadable_manifest_stops_force_from_guessing(tmp_path, capsys, cfg):
    out = tmp_path / "run"
    assert _run(capsys, "simulate", str(cfg), "--out", str(out), "--quiet")[0] == 0
    (out / ".eelsim-manifest.json").write_text("{ not json")
    before = sorted(p.name for p in out.iterdir())
    status, err = _run(capsys, "simulate", str(cfg), "--out", str(out), "--quiet", "--force")
    assert status == 2 and len(err) == 1 and "is unreadable, so eelsim cannot tell its files from yours" in err[0]
    assert sorted(p.name for p in out.iterdir()) == before


def test_sweep_force_never_deletes_study_names_of_a_folder_without_a_study(tmp_path, capsys):
    sweep = tmp_path / "s.toml"
    sweep.write_text('duration = 0.1\n[[parameters]]\nkey = "gait.period"\nvalues = [2.0]\n')
    out = tmp_path / "mine"
    out.mkdir()
    for name in ("results.csv", "best.toml", "history.csv"):
        (out / name).write_text(f"my {name}\n")
    status, err = _run(capsys, "sweep", str(sweep), "--out", str(out), "--force", "--workers", "1")
    assert status == 2 and len(err) == 1 and "holds files that eelsim did not write but would replace" in err[0]
    assert all((out / n).read_text() == f"my {n}\n" for n in ("results.csv", "best.toml", "history.csv"))


_SWEEPER = r"""
import sys, time
time.sleep(float(sys.argv[3]))
from eelsim.cli import main
sys.exit(main(["sweep", sys.argv[1], "--out", sys.argv[2], "--force", "--workers", "1", "--no-figures"]))
"""


def test_two_processes_racing_on_one_study_folder_never_mix_their_studies(tmp_path):
    """20 races of two `sweep --force` of different studies (2 and 3 runs) on one folder, random delays:
    a refused driver names the holder; the folder then holds one whole study — its database, its CSV and
    its digest all of the same study, never rows of both."""
    import csv
    import sqlite3

    studies = {}
    for name, values in (("a", "[2.0, 2.5]"), ("b", "[2.0, 3.0, 3.5]")):
        studies[name] = tmp_path / f"{name}.toml"
        studies[name].write_text(f'duration = 0.1\n[[parameters]]\nkey = "gait.period"\nvalues = {values}\n')
    out = tmp_path / "study"
    rng = random.Random(11)
    refused = 0
    for _ in range(20):
        procs = [subprocess.Popen([sys.executable, "-c", _SWEEPER, str(studies[s]), str(out),
                                   f"{rng.uniform(0, 0.8):.3f}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True) for s in ("a", "b")]
        res = [(p, *p.communicate(timeout=180)) for p in procs]
        ok = [p for p, _, _ in res if p.returncode == 0]
        assert ok, [(p.returncode, e) for p, _, e in res]
        for p, _, err in res:
            if p.returncode != 0:
                refused += 1
                assert p.returncode == 1 and "is being written by pid" in err and str(out) in err, err
        with sqlite3.connect(out / "runs.sqlite") as db:
            ids = sorted(r[0] for r in db.execute("SELECT run_id FROM runs"))
            periods = sorted(r[0] for r in db.execute('SELECT "gait.period" FROM runs'))
        with open(out / "results.csv", newline="") as fh:
            rows = list(csv.DictReader(fh))
        assert periods in ([2.0, 2.5], [2.0, 3.0, 3.5]), periods  # one study, whole
        assert sorted(r["run_id"] for r in rows) == ids and all(r["status"] == "ok" for r in rows)
    assert refused >= 1
