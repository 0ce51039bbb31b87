"""Issue 22, item 6: failures whose cause is known get one line naming it, never "internal error"."""

from __future__ import annotations

import re

import numpy as np
import pytest

from eelsim import cli
from eelsim.io import load_arrays


def _run(capsys, *argv):
    status = cli.main(list(argv))
    return status, capsys.readouterr().err.strip().splitlines()


def test_toml_nested_beyond_the_parser_names_the_file(tmp_path, capsys):
    f = tmp_path / "deep.toml"
    f.write_text("a = " + "[" * 900 + "]" * 900 + "\n")
    status, err = _run(capsys, "config", str(f))
    assert status == 2 and err == [f"eelsim: error: {f}: malformed TOML: arrays or tables nested too deeply for "
                                   "the parser"]


@pytest.mark.parametrize("entry, where", [
    ('key = "robot.n_modules"\nvalues = [2, BIG]', "parameters[0] (robot.n_modules).values[1]"),
    ('key = "gait.period"\nrange = [1.0, BIG]\nnum = 3', "parameters[0] (gait.period).range"),
])
def test_a_400_digit_integer_in_a_sweep_names_its_place(tmp_path, capsys, entry, where):
    f = tmp_path / "s.toml"
    f.write_text("duration = 0.1\n[[parameters]]\n" + entry.replace("BIG", str(10**400)) + "\n")
    status, err = _run(capsys, "sweep", str(f), "--out", str(tmp_path / "study"))
    assert status == 2 and len(err) == 1 and err[0] == (f"eelsim: error: {where}: expected "
                                                        f"{'an integer' if 'values' in where else 'a finite number'}"
                                                        " of at most 30 digits, got an integer of 401 digits"), err
    assert not (tmp_path / "study").exists()


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    (d / "c.toml").write_text("[robot]\nn_modules = 3\n[simulation]\nduration = 0.1\n")
    assert cli.main(["simulate", str(d / "c.toml"), "--out", str(d / "run"), "--no-figures", "--quiet"]) == 0
    return dict(np.load(d / "run" / "results.npz"))


@pytest.mark.parametrize("name, index, value, message", [
    ("time", 3, np.nan, "time: sample 3 is not finite"),
    ("time", 5, 0.0, "time: not increasing at sample 5"),
    ("theta", (7, 1, 2), np.inf, "theta: sample 7 (t = 0.035 s) is not finite"),
    ("head_orientation", (2, 0), np.nan, "head_orientation: sample 2 (t = 0.01 s) is not finite"),
])
def test_a_results_file_with_non_finite_times_or_angles_is_refused(tmp_path, capsys, results, name, index, value,
                                                                   message):
    tampered = dict(results)
    tampered[name] = results[name].copy()
    tampered[name][index] = value
    f = tmp_path / "bad.npz"
    np.savez(f, **tampered)
    with pytest.raises(ValueError, match=rf"^{f}: {message}$".replace("(", r"\(").replace(")", r"\)")):
        load_arrays(f)
    status, err = _run(capsys, "plot", str(f), "--out", str(tmp_path / "figs"))
    assert status == 1 and err == [f"eelsim: error: {f}: {message}"] and not (tmp_path / "figs").exists()


@pytest.mark.parametrize("name, code", [("eel\x01", "U+0001"), ("eel\uffff", "U+FFFF"), ("a\ud800b", "U+D800")])
def test_a_urdf_name_xml_cannot_hold_is_refused(name, code):
    import eelsim
    from eelsim.export import to_urdf

    with pytest.raises(ValueError, match=rf"^name: .* holds {re.escape(code)}, a character XML 1.0 cannot hold"):
        to_urdf(eelsim.paper_model(2), name=name)


def test_bodies_lighter_than_mujocos_minimum_are_refused_naming_the_body(monkeypatch):
    """1 nm bodies (3e-24 kg): MuJoCo itself refuses the MJCF (shown with the check switched off)."""
    import eelsim
    from eelsim.export import mjcf

    tiny = eelsim.build_model([1e-9] * 3, 1e-9, 1e-9)
    with pytest.raises(ValueError, match=r"^body b0: mass 3\.\d+e-24 kg, .* MuJoCo refuses moving bodies below 1e-15"):
        eelsim.export.to_mjcf(tiny)
    mujoco = pytest.importorskip("mujoco")
    monkeypatch.setattr(mjcf, "MUJOCO_MINVAL", 0.0)
    with pytest.raises(ValueError, match="mass and inertia of moving bodies must be larger than mjMINVAL"):
        mujoco.MjModel.from_xml_string(eelsim.export.to_mjcf(tiny))
    assert mujoco.MjModel.from_xml_string(eelsim.export.to_mjcf(eelsim.paper_model(3))).nbody == 5


# --- a study database eelsim did not write, or a damaged one, is not opened read-write -----------------

SWEEP = 'duration = 0.1\n[[parameters]]\nkey = "gait.period"\nvalues = [2.0]\n'


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("study")
    (d / "s.toml").write_text(SWEEP)
    assert cli.main(["sweep", str(d / "s.toml"), "--out", str(d / "out"), "--workers", "1", "--quiet",
                     "--no-figures"]) == 0
    return d / "s.toml", (d / "out" / "runs.sqlite").read_bytes()


def _study_with(tmp_path, db: bytes):
    out = tmp_path / "out"
    out.mkdir()
    (out / "runs.sqlite").write_bytes(db)
    return out


@pytest.mark.parametrize("case", ["garbage", "directory", "trigger", "view", "damaged"])
def test_a_foreign_or_damaged_study_database_is_refused_naming_it(tmp_path, capsys, study, case):
    import sqlite3

    sweep, good = study
    out = tmp_path / "out"
    if case == "garbage":
        _study_with(tmp_path, b"not a database at all, " * 10)
    elif case == "directory":
        (out / "runs.sqlite").mkdir(parents=True)
    elif case in ("trigger", "view"):
        _study_with(tmp_path, good)
        db = sqlite3.connect(out / "runs.sqlite")
        db.execute("CREATE TRIGGER t AFTER INSERT ON runs BEGIN DELETE FROM runs; END" if case == "trigger"
                   else "CREATE VIEW v AS SELECT * FROM runs")
        db.commit()
        db.close()
    else:  # the b-tree header of the last page overwritten
        bad = bytearray(good)
        page = int.from_bytes(good[16:18], "big")
        assert len(good) >= 2 * page
        bad[len(good) - page:len(good) - page + 12] = b"\xff" * 12
        _study_with(tmp_path, bytes(bad))
    before = None if case == "directory" else (out / "runs.sqlite").read_bytes()
    status, err = _run(capsys, "sweep", str(sweep), "--out", str(out), "--resume", "--workers", "1", "--quiet")
    assert status == 2 and len(err) == 1 and str(out / "runs.sqlite") in err[0] and "internal error" not in err[0], err
    expected = {"garbage": "is not a SQLite database", "directory": "is not a regular file",
                "trigger": "holds objects a study does not create (trigger t)",
                "view": "holds objects a study does not create (view v)"}
    if case in expected:
        assert expected[case] in err[0], err
    else:
        assert "damaged" in err[0] or "cannot open the study database" in err[0], err
    if before is not None:
        assert (out / "runs.sqlite").read_bytes() == before  # not opened read-write
