"""The command line: short swims, redraws, config printing, exit codes and one-line errors."""

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import eelsim
from eelsim import config as C
from eelsim import io as eio
from eelsim.cli import main
from eelsim.errors import SimulationDivergedError
from eelsim.runs import chunked

# 3 modules in water, legs on; dt a power of two so that the chunked CLI run is bit-identical to simulate()
SMALL = """
[robot]
n_modules = 3
[gait]
ramp_time = 0.1
[simulation]
duration = 0.25
dt = 0.0078125
[output]
snapshots = 3
dpi = 40
checkpoint_every = 0.125
"""


@pytest.fixture
def small_cfg(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    return path


def _single_error_line(err: str, start: str):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("eelsim: error: " + start), err
    assert "Traceback" not in err


def test_simulate_writes_results_figures_and_summary(tmp_path, small_cfg, capsys):
    out = tmp_path / "out"
    assert main(["simulate", str(small_cfg), "--out", str(out), "--workspace-report"]) == 0
    stdout = capsys.readouterr().out
    assert "mean speed over the last period (displacement / T): " in stdout and " m/s" in stdout
    assert "peak joint moment max |n_k|: " in stdout and "wrote 12 files" in stdout
    assert "peak motor torque max |Γ|: " in stdout and "energy drawn by the motors" in stdout
    assert "motors, all 3 modules; motors 1 / 2 / 3:" in stdout and "  module 3: peak |Γ| " in stdout
    # the small robot's yaw wave of A = 0.2 stays inside up to beyond 10 × A (2.5 × 0.8096 / 0.2, see OUTSIDE)
    assert "largest amplitude scale inside the workspace (gait check; capped at 10): 10" in stdout
    names = sorted(p.name for p in out.iterdir())
    assert names == [".eelsim-manifest.json", ".eelsim.lock", "config.json", "head.csv", "head_trajectory.png",
                     "head_velocity.png", "joint_angles.png", "joint_moments.png", "motor_power.png",
                     "motor_torques.png", "results.npz", "snapshots.png", "summary.json", "workspace_margin.png"]
    # the manifest lists every file of the run (what --force may delete), the checkpoint gone
    assert json.loads((out / ".eelsim-manifest.json").read_text())["files"] == names[2:]
    cfg = C.load_config(small_cfg)
    direct = eelsim.simulate(C.model_from_config(cfg), C.gait_from_config(cfg), 0.25, 0.0078125)
    data = eio.load_arrays(out / "results.npz")
    for name in ("time", "head_position", "wrenches", "motor_torques", "motor_power"):
        np.testing.assert_array_equal(data[name], getattr(direct, name), err_msg=name)
    assert data["workspace_margin"].shape == (26, 3)  # the check: every 0.01 s over [0, 0.25] s
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["motor_peak_torque"]) == 3 and summary["motor_energy_drawn"] > 0
    assert summary["workspace_max_amplitude_scale"] == 10.0


def test_quiet_no_figures_and_overrides(tmp_path, small_cfg, capsys):
    out = tmp_path / "q"
    assert main(["simulate", str(small_cfg), "--out", str(out), "--quiet", "--no-figures", "--duration", "0.125"]) == 0
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""
    assert sorted(p.name for p in out.iterdir()) == [".eelsim-manifest.json", ".eelsim.lock", "config.json", "head.csv",
                                                     "results.npz", "summary.json"]
    assert eio.load_arrays(out / "results.npz")["time"][-1] == 0.125


def test_plot_redraws_figures(tmp_path, small_cfg, capsys):
    out = tmp_path / "run"
    assert main(["simulate", str(small_cfg), "--out", str(out), "--quiet", "--no-figures", "--workspace-report"]) == 0
    assert main(["plot", str(out / "results.npz"), "--out", str(tmp_path / "figs"), "--dpi", "40"]) == 0
    assert "wrote 8 figures" in capsys.readouterr().out  # the margins of the check are in results.npz
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in (tmp_path / "figs").iterdir()
               if not p.name.startswith("."))  # the lock and the manifest


def test_interrupt_then_resume_equals_uninterrupted(tmp_path, small_cfg, monkeypatch, capsys):
    out = tmp_path / "run"
    real = chunked.simulate
    calls = []

    def interrupt_second_chunk(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(chunked, "simulate", interrupt_second_chunk)
    assert main(["simulate", str(small_cfg), "--out", str(out), "--quiet"]) == 130
    _single_error_line(capsys.readouterr().err, f"interrupted by SIGINT; to continue: eelsim simulate {small_cfg} "
                                                f"--out {out} --quiet --resume")
    assert (out / "checkpoint" / "meta.json").exists() and not (out / "results.npz").exists()
    monkeypatch.setattr(chunked, "simulate", real)
    assert main(["simulate", str(small_cfg), "--out", str(out), "--quiet", "--no-figures"]) == 2  # not silently redone
    assert "holds another run" in capsys.readouterr().err
    assert main(["simulate", str(small_cfg), "--out", str(out), "--quiet", "--no-figures", "--resume"]) == 0
    assert not (out / "checkpoint").exists()
    cfg = C.load_config(small_cfg)
    direct = eelsim.simulate(C.model_from_config(cfg), C.gait_from_config(cfg), 0.25, 0.0078125)
    np.testing.assert_array_equal(eio.load_arrays(out / "results.npz")["head_position"], direct.head_position)


def test_config_prints_preset_and_resolved(tmp_path, small_cfg, capsys):
    assert main(["config"]) == 0
    text = capsys.readouterr().out
    assert text == C.preset_text() and "# assumed:" in text
    assert main(["config", str(small_cfg)]) == 0
    assert C.resolve_config(tomllib.loads(capsys.readouterr().out)) == C.load_config(small_cfg)


@pytest.mark.parametrize("argv, status, start", [
    (["simulate", "{bad}"], 2, "fluid.C2: expected a finite number ≥ 0 and ≤ 1000, got -1.0"),
    (["simulate", "{missing}"], 2, "{missing}: config file not found"),
    (["simulate", "--dt", "fast"], 2, "argument --dt: invalid float value: 'fast'"),
    (["simulate", "--bogus"], 2, "unrecognized arguments: --bogus"),
    (["simulate", "--duration", "-1"], 2, "simulation.duration: expected a finite number > 0 [s], got -1.0"),
    ([], 2, "no command given"),
    (["plot", "{missing}"], 1, "{missing}: results file not found"),
    (["plot", "{bad}"], 1, "{bad}: not an .npz results file"),
])
def test_errors_are_one_line_with_status(tmp_path, capsys, argv, status, start):
    bad, missing = tmp_path / "bad.toml", tmp_path / "missing.toml"
    bad.write_text("[fluid]\nC2 = -1.0\n")
    subst = {"{bad}": str(bad), "{missing}": str(missing)}
    argv = [subst.get(a, a) for a in argv]
    for k, v in subst.items():
        start = start.replace(k, v)
    assert main(argv) == status
    _single_error_line(capsys.readouterr().err, start)


def test_runtime_failures_exit_1(tmp_path, small_cfg, monkeypatch, capsys):
    def diverge(*args, **kwargs):
        raise SimulationDivergedError("simulation diverged at t = 0.1 s: head_velocity is not finite",
                                      time=0.1, quantity="head_velocity")

    monkeypatch.setattr(chunked, "simulate", diverge)
    assert main(["simulate", str(small_cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    _single_error_line(capsys.readouterr().err, "simulation diverged at t = 0.1 s")

    def bug(*args, **kwargs):
        raise RuntimeError("unexpected\nstate")

    monkeypatch.setattr(chunked, "simulate", bug)
    assert main(["simulate", str(small_cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    _single_error_line(capsys.readouterr().err, "internal error (RuntimeError: unexpected state)")
    with pytest.raises(RuntimeError):
        main(["--debug", "simulate", str(small_cfg), "--out", str(tmp_path / "o"), "--quiet"])


def _run(*args, cwd):
    src = str(Path(eelsim.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "eelsim", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)


def test_python_dash_m_runs_and_fails_cleanly(tmp_path, small_cfg):
    ok = _run("simulate", str(small_cfg), "--duration", "0.125", "--quiet", "--no-figures", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "eelsim-out" / "results.npz").exists()  # default output directory, relative to cwd
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation]\ndt = nan\n")
    fail = _run("simulate", str(bad), cwd=tmp_path)
    assert fail.returncode == 2 and fail.stdout == ""
    _single_error_line(fail.stderr, "simulation.dt: expected a finite number > 0 [s], got nan")


# --- the workspace check ---------------------------------------------------------------------------

# the small robot's yaw wave with A = 2.5 rad: module 1 crosses the leg singularity ψ = π/2 at t ≈ 0.09 s;
# the largest amplitude scale inside over [0, 0.25] s is 0.8096
OUTSIDE = SMALL.replace("ramp_time = 0.1", "ramp_time = 0.1\namplitude = 2.5")


def test_check_gait_inside_exits_0(small_cfg, capsys):
    assert main(["check-gait", str(small_cfg)]) == 0
    out = capsys.readouterr().out
    assert "inside" in out.splitlines()[0] and "26 samples" in out
    assert out.endswith("largest amplitude scale that stays inside: at least 10 (no failure found up to 10 times "
                        "the amplitudes)\n")


def test_check_gait_outside_exits_1_naming_module_leg_time_and_scale(tmp_path, capsys):
    cfg = tmp_path / "out.toml"
    cfg.write_text(OUTSIDE)
    assert main(["check-gait", str(cfg)]) == 1
    captured = capsys.readouterr()
    assert captured.err == ""  # a result, not an error
    out = captured.out
    assert "LEAVES the workspace: 1 of 3 modules" in out  # report.summary() of eelsim.robot.gait_check
    assert "module 1, leg 1: leg singularity" in out and "at t = 0.09 s" in out
    assert "largest amplitude scale that stays inside: 0.8096 (gait.amplitude ≤ 2.024 rad, now 2.5)" in out
    assert main(["check-gait", str(cfg), "--duration", "0.05"]) == 0  # before the crossing
    assert "t ∈ [0, 0.05] s" in capsys.readouterr().out


def test_simulate_refuses_a_gait_outside_the_workspace(tmp_path, capsys):
    cfg = tmp_path / "out.toml"
    cfg.write_text(OUTSIDE)
    out = tmp_path / "never"
    assert main(["simulate", str(cfg), "--out", str(out)]) == 1
    captured = capsys.readouterr()
    _single_error_line(captured.err, "the gait leaves the workspace: module 1, leg 1 (singularity) at t = 0.09 s; "
                                     "largest amplitude scale that stays inside: 0.8096 (gait.amplitude ≤ 2.024 rad")
    assert captured.out == "" and not out.exists()  # nothing simulated, nothing written


def test_no_check_and_no_legs_skip_the_check(tmp_path, small_cfg, monkeypatch, capsys):
    import eelsim.robot.gait_check as ws

    calls = []
    monkeypatch.setattr(ws, "check_gait", lambda *a, **k: calls.append(1))
    assert main(["simulate", str(small_cfg), "--out", str(tmp_path / "a"), "--quiet", "--no-figures", "--no-check",
                 "--duration", "0.0625"]) == 0
    legless = tmp_path / "legless.toml"
    legless.write_text(SMALL + "[modules]\nlegs = false\n")
    assert main(["simulate", str(legless), "--out", str(tmp_path / "b"), "--quiet", "--duration", "0.0625"]) == 0
    assert calls == []
    assert "workspace_margin" not in eio.load_arrays(tmp_path / "a" / "results.npz")
    assert sorted(p.name for p in (tmp_path / "b").iterdir() if p.suffix == ".png") == [
        "head_trajectory.png", "head_velocity.png", "joint_angles.png", "joint_moments.png", "snapshots.png"]
    capsys.readouterr()
    assert main(["check-gait", str(legless)]) == 2
    _single_error_line(capsys.readouterr().err, "modules.legs: is false, so the model has no legs")


def test_without_checkpoints(tmp_path, small_cfg, capsys):
    cfg = tmp_path / "nock.toml"
    cfg.write_text(SMALL.replace("checkpoint_every = 0.125", "checkpoint_every = 0.0"))
    out = tmp_path / "o"
    assert main(["simulate", str(cfg), "--out", str(out), "--no-figures"]) == 0  # progress bar on, no warning
    assert "checkpoint.npz" not in {p.name for p in out.iterdir()}
    capsys.readouterr()
    assert main(["simulate", str(cfg), "--out", str(out), "--resume"]) == 2
    _single_error_line(capsys.readouterr().err, "--resume: needs checkpoints, but output.checkpoint_every = 0")


def test_compare_fluids_writes_table_and_figure(tmp_path, capsys):
    # two periods of the paper's gait at a coarse step: the command's plumbing, not the physics
    # (which tests/test_fluid_power.py checks)
    out = tmp_path / "cf"
    assert main(["compare-fluids", "--models", "morison", "kirchhoff", "--duration", "6", "--dt", "0.02",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "morison" in text and "kirchhoff" in text and "net_cost_of_transport" in text
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [  # not the lock, the manifest
        "compare_fluids.csv", "compare_fluids.json", "compare_fluids.png"]
    rows = json.loads((out / "compare_fluids.json").read_text())["rows"]
    assert [r["model"] for r in rows] == ["morison", "kirchhoff"]
    assert all(np.isfinite(r["mean_motor_power"]) and r["settled_speed"] > 0 for r in rows)


def test_compare_fluids_rejects_an_unknown_model(capsys):
    assert main(["compare-fluids", "--models", "foo"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown fluid model 'foo'" in err[0]


# --- export ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("args, fmt", [
    (["--format", "urdf", "--out", "eel.urdf"], "urdf"),
    (["--out", "eel.urdf"], "urdf"),  # the format from the suffix
    (["--out", "eel.xml"], "mjcf"),
    (["--format", "mjcf", "--out", "eel.txt"], "mjcf"),  # an explicit format wins over any suffix
    (["--mjcf", "eel.xml", "--mujoco-fluid"], "mjcf"),  # the alias of --format mjcf --out FILE
])
def test_export_writes_either_format(tmp_path, small_cfg, capsys, args, fmt):
    from eelsim import export

    args = [str(tmp_path / a) if a.startswith("eel.") else a for a in args]
    assert main(["export", str(small_cfg), *args]) == 0
    path = Path(args[-1] if args[-1] != "--mujoco-fluid" else args[-2])
    assert capsys.readouterr().out == f"wrote {fmt.upper()}: {path}\n"
    model = C.model_from_config(C.load_config(small_cfg))
    expect = export.to_urdf(model) if fmt == "urdf" else \
        export.to_mjcf(model, fluid="--mujoco-fluid" in args, timestep=0.0078125)
    assert path.read_text() == expect
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["small.toml", path.name])  # no temporary left


@pytest.mark.parametrize("argv, start", [
    (["export", "--format", "sdf", "--out", "{out}"], "argument --format: invalid choice: 'sdf'"),
    (["export", "--out", "{dir}/eel.txt"], "--format: expected one of mjcf, urdf; it cannot be told from --out"),
    (["export"], "--out: expected the file to write"),
    (["export", "--mjcf", "{out}", "--out", "{out}"], "--mjcf: an alias of --format mjcf --out FILE, so it excludes"),
    (["export", "--mjcf", "{out}", "--format", "urdf"], "--format: 'urdf' contradicts --mjcf"),
    (["export", "--out", "{dir}/eel.urdf", "--mujoco-fluid"], "--mujoco-fluid: only for --format mjcf"),
])
def test_export_usage_errors_exit_2_naming_the_argument(tmp_path, capsys, argv, start):
    subst = {"{out}": str(tmp_path / "eel.xml")}
    argv = [subst.get(a, a.replace("{dir}", str(tmp_path))) for a in argv]
    assert main(argv) == 2
    _single_error_line(capsys.readouterr().err, start)
    assert list(tmp_path.iterdir()) == []  # nothing written
