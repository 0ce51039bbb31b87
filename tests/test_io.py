"""Result files, atomic writing, checkpoints and figures."""

import json
from dataclasses import fields

import numpy as np
import pytest

import eelsim
from eelsim import io as eio
from eelsim import runs as eruns
from eelsim.config import load_config
from eelsim.runs import chunked
from eelsim.viz.plots import save_figures

DT = 1 / 128  # a power of two: every sample time t0 + i dt is exact, so chunked runs are bit-identical


@pytest.fixture(scope="module")
def small():
    """A 0.1 s swim of a 3-module robot in water with legs (motor arrays present)."""
    model = eelsim.paper_model(3)
    result = eelsim.simulate(model, eelsim.TravellingWave(ramp_time=0.05), 0.1, 0.01)
    return model, result


@pytest.fixture(scope="module")
def vacuum():
    return eelsim.paper_model(fluid=None, leg_length=None), eelsim.TravellingWave(ramp_time=0.2)


def _files(d):
    return sorted(p.name for p in d.iterdir())


def _same_result(a, b):
    for f in fields(eelsim.SimulationResult):
        if f.name in ("info", "extras"):
            continue
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert (x is None) == (y is None), f.name
        if x is not None:
            assert x.shape == y.shape, f.name
            np.testing.assert_array_equal(x, y, err_msg=f.name)


# --- results files -----------------------------------------------------------------------------

def test_save_load_round_trip(tmp_path, small):
    model, result = small
    cfg = load_config(None)
    files = eio.save_results(result, model, cfg, tmp_path / "run", summary={"mean_speed": 0.1, "settled": None})
    assert sorted(files) == ["config.json", "head.csv", "results.npz", "summary.json"]
    assert _files(tmp_path / "run") == sorted(files)  # no temporaries left
    data = eio.load_arrays(files["results.npz"])
    for key in eio.RESULT_KEYS:
        # no check given here, and a prescribed swim has no torque-driven series
        assert (key.name in data) == (not key.name.startswith("workspace_") and key.name not in eio.TORQUE_KEYS), \
            key.name
    for name in ("time", "head_position", "theta", "wrenches", "body_rotations", "motor_torques", "motor_rates"):
        np.testing.assert_array_equal(data[name], getattr(result, name), err_msg=name)
    np.testing.assert_array_equal(data["motor_power"], result.motor_torques * result.motor_rates)
    np.testing.assert_array_equal(data["lengths"], model.lengths)
    assert data["theta"].shape == (11, 3, 3) and data["fluid_wrenches"].shape == (11, 4, 6)
    meta = json.loads(files["config.json"].read_text())
    assert meta["config"] == cfg and meta["numpy_version"] == np.__version__ and "eelsim_version" in meta
    assert json.loads(files["summary.json"].read_text()) == {"mean_speed": 0.1, "settled": None}


def test_workspace_margins_round_trip(tmp_path, small):
    from eelsim.robot.gait_check import check_gait

    model, result = small
    report = check_gait(model, eelsim.TravellingWave(ramp_time=0.05), 0.1, dt=0.02)
    eio.save_results(result, model, None, tmp_path, workspace=report)
    data = eio.load_arrays(tmp_path / "results.npz")
    np.testing.assert_array_equal(data["workspace_time"], report.time)
    np.testing.assert_array_equal(data["workspace_margin"], report.margin)
    assert data["workspace_margin"].shape == (6, 3)
    arrays = eio.result_arrays(result, model, workspace=report)
    np.savez(tmp_path / "bad.npz", **{**arrays, "workspace_margin": report.margin[:, :2]})
    with pytest.raises(ValueError, match=r"workspace_margin: expected shape \(6, 3\)"):
        eio.load_arrays(tmp_path / "bad.npz")


def test_head_csv_columns_and_world_velocity(tmp_path, small):
    model, result = small
    eio.save_results(result, model, None, tmp_path)
    text = (tmp_path / "head.csv").read_text()
    assert text.splitlines()[0] == "time,x,y,z,qx,qy,qz,qw,vx,vy,vz,speed"
    table = np.loadtxt(tmp_path / "head.csv", delimiter=",", skiprows=1)
    assert table.shape == (11, 12)
    v = result.head_velocity_world
    np.testing.assert_allclose(table[:, 8:11], v, rtol=1e-11, atol=1e-14)  # written with 12 digits
    np.testing.assert_allclose(table[:, 11], np.linalg.norm(v, axis=1), rtol=1e-11, atol=1e-14)


def test_results_table_documents_every_key():
    table = eio.results_table()
    assert all(f"`{k.name}`" in table for k in eio.RESULT_KEYS)


def test_load_results_rejects_bad_files(tmp_path, small):
    model, result = small
    arrays = eio.result_arrays(result, model)
    missing = {k: v for k, v in arrays.items() if k != "theta_dot"}
    np.savez(tmp_path / "missing.npz", **missing)
    with pytest.raises(ValueError, match=r"missing\.npz: theta_dot: required array missing"):
        eio.load_arrays(tmp_path / "missing.npz")
    np.savez(tmp_path / "shape.npz", **{**arrays, "wrenches": arrays["wrenches"][:, :2]})
    with pytest.raises(ValueError, match=r"wrenches: expected shape \(11, 3, 6\)"):
        eio.load_arrays(tmp_path / "shape.npz")
    np.savez(tmp_path / "version.npz", **{**arrays, "format_version": np.array(99)})
    with pytest.raises(ValueError, match=r"format_version: expected one of \[1, 2\], got 99"):
        eio.load_arrays(tmp_path / "version.npz")
    np.savez(tmp_path / "dtype.npz", **{**arrays, "theta": arrays["theta"].astype(np.float32)})
    with pytest.raises(ValueError, match=r"theta: expected float64, got float32"):
        eio.load_arrays(tmp_path / "dtype.npz")
    empty = {k: (v[:0] if v.ndim and v.shape[0] == arrays["time"].shape[0] else v) for k, v in arrays.items()}
    np.savez(tmp_path / "empty.npz", **empty)
    with pytest.raises(ValueError, match=r"empty\.npz: holds 0 samples"):
        eio.load_arrays(tmp_path / "empty.npz")
    np.savez(tmp_path / "pickle.npz", **{**arrays, "theta": np.array([{"a": 1}], dtype=object)}, allow_pickle=True)
    with pytest.raises(ValueError, match=r"theta: holds Python objects"):
        eio.load_arrays(tmp_path / "pickle.npz")
    (tmp_path / "text.npz").write_text("time,x\n")
    with pytest.raises(ValueError, match=r"text\.npz: not an \.npz results file"):
        eio.load_arrays(tmp_path / "text.npz")
    with pytest.raises(FileNotFoundError, match="results file not found"):
        eio.load_arrays(tmp_path / "nothing.npz")


def test_a_huge_unknown_or_oversized_key_is_never_decompressed(tmp_path, small):
    # 512 MiB of zeros compress to ≈0.5 MB: an unknown key is skipped and a known key of the wrong
    # shape refused from its header alone, so neither is ever inflated
    model, result = small
    arrays = eio.result_arrays(result, model)
    huge = np.zeros((2**26,))  # calloc'd: compressing it reads the shared zero page, no resident memory
    for name, extra in (("unknown.npz", {"junk": huge}), ("oversized.npz", {"wrenches": huge})):
        with open(tmp_path / name, "wb") as fh:
            np.savez_compressed(fh, **{**arrays, **extra})
    del huge
    assert eio.load_arrays(tmp_path / "unknown.npz").keys() == eio.load_arrays(
        tmp_path / "unknown.npz", mmap=True).keys()
    with pytest.raises(ValueError, match=r"oversized\.npz: wrenches: expected shape \(11, 3, 6\) "
                                         r"\(= \('N', 'n', 6\)\), got \(67108864,\)"):
        eio.load_arrays(tmp_path / "oversized.npz")
    # a header that claims more samples than its member holds is refused before reading
    import zipfile
    with zipfile.ZipFile(tmp_path / "liar.npz", "w") as zf:
        with zf.open("time.npy", "w") as fh:
            np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    with pytest.raises(ValueError, match=r"liar\.npz: time: the member holds 128 bytes, fewer than"):
        eio.load_arrays(tmp_path / "liar.npz")


def test_version_1_compressed_files_still_load(tmp_path, small):
    model, result = small
    arrays = {**eio.result_arrays(result, model), "format_version": np.array(1)}
    np.savez_compressed(tmp_path / "v1.npz", **arrays)
    back = eio.load_results(tmp_path / "v1.npz", mmap=True)  # compressed members are read, not mapped
    np.testing.assert_array_equal(back.wrenches, result.wrenches)


def test_mmap_load_equals_read_load(tmp_path, small):
    model, result = small
    eio.save_results(result, model, None, tmp_path)
    mapped = eio.load_arrays(tmp_path / "results.npz", mmap=True)
    assert isinstance(mapped["theta"], np.memmap) and not mapped["theta"].flags.writeable
    read = eio.load_arrays(tmp_path / "results.npz")
    assert mapped.keys() == read.keys()
    for k in read:
        np.testing.assert_array_equal(mapped[k], read[k], err_msg=k)


# --- atomic writing ----------------------------------------------------------------------------

def _half_write_then_fail(fh, *args, **kwargs):
    part = b"PK\x03\x04 half an archive"
    fh.write(part.decode() if hasattr(fh, "getvalue") and not hasattr(fh, "getbuffer") else part)
    raise OSError(28, "No space left on device")


@pytest.mark.parametrize("target", ["write_npz", "_head_csv"])  # first file, then the second
def test_failed_save_leaves_no_partial_or_temp_file(tmp_path, small, monkeypatch, target):
    model, result = small
    (tmp_path / "results.npz").write_bytes(b"old results")  # a previous run's file must survive intact
    failing = _half_write_then_fail if target == "write_npz" else (lambda arrays: _half_write_then_fail)
    monkeypatch.setattr(eio.results, target, failing)
    with pytest.raises(OSError, match="No space left"):
        eio.save_results(result, model, None, tmp_path)
    assert _files(tmp_path) == ["results.npz"]
    assert (tmp_path / "results.npz").read_bytes() == b"old results"


def test_interrupted_write_cleans_temporaries(tmp_path):
    def interrupted(fh):
        fh.write(b"partial")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        eio.write_atomic(tmp_path, {"a.txt": lambda fh: fh.write(b"complete"), "b.txt": interrupted})
    assert _files(tmp_path) == []


# --- checkpoints -------------------------------------------------------------------------------

def test_chunked_run_equals_uninterrupted_bit_for_bit(tmp_path, vacuum):
    model, gait = vacuum
    full = eelsim.simulate(model, gait, 0.5, DT)
    chunked = eruns.simulate_in_chunks(model, gait, 0.5, DT, tmp_path / "ck.npz", chunk=0.25)
    assert full.time.size == chunked.time.size == 65  # the boundary sample is not duplicated
    _same_result(full, chunked)
    previous, meta = eio.load_checkpoint(tmp_path / "ck.npz")
    assert meta["steps"] == 64
    _same_result(full, previous)


def test_resume_after_interruption_equals_uninterrupted(tmp_path, vacuum, monkeypatch):
    model, gait = vacuum
    full = eelsim.simulate(model, gait, 0.5, DT, record_every=3)
    calls = []
    real = chunked.simulate

    def interrupt_second_chunk(*args, **kwargs):
        calls.append(kwargs["start_step"])
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(chunked, "simulate", interrupt_second_chunk)
    ck = tmp_path / "ck.npz"
    with pytest.raises(KeyboardInterrupt):
        eruns.simulate_in_chunks(model, gait, 0.5, DT, ck, chunk=0.2, record_every=3, fingerprint="a")
    monkeypatch.setattr(chunked, "simulate", real)
    _, meta = eio.load_checkpoint(ck)
    assert meta["steps"] == 24  # 0.2 s rounded down to a multiple of record_every = 3 steps
    resumed = eruns.simulate_in_chunks(model, gait, 0.5, DT, ck, chunk=0.2, record_every=3, fingerprint="a",
                                     resume=True)
    _same_result(full, resumed)


def test_resume_refuses_another_runs_checkpoint(tmp_path, vacuum):
    model, gait = vacuum
    ck = tmp_path / "ck.npz"
    eruns.simulate_in_chunks(model, gait, 0.125, DT, ck, chunk=0.0625, fingerprint="a")
    with pytest.raises(ValueError, match=r"another run \(fingerprint = 'a', this run has 'b'\)"):
        eruns.simulate_in_chunks(model, gait, 0.25, DT, ck, fingerprint="b", resume=True)
    with pytest.raises(ValueError, match=r"another run \(dt = 0\.0078125"):
        eruns.simulate_in_chunks(model, gait, 0.25, 2 * DT, ck, fingerprint="a", resume=True)


@pytest.mark.parametrize("kw, error, match", [
    (dict(chunk=0.0), ValueError, r"^chunk: expected a finite number > 0 \[s\], got 0\.0"),
    (dict(chunk="5"), ValueError, r"^chunk: expected a finite number > 0 \[s\], got '5'"),
    (dict(record_every=0), ValueError, r"^record_every: expected an integer ≥ 1, got 0"),
    (dict(duration=0.1, dt=0.03), ValueError, r"^dt: duration 0\.1 s is not a whole number of steps of 0\.03 s"),
    (dict(method="euler"), ValueError, r"^method: expected one of \['rk4'"),
])
def test_chunked_run_validates_its_options_as_simulate_does(tmp_path, vacuum, kw, error, match):
    model, gait = vacuum
    args = dict(duration=0.125, dt=DT, chunk=0.0625) | kw
    ck = tmp_path / "ck.npz"
    with pytest.raises(error, match=match):
        eruns.simulate_in_chunks(model, gait, args.pop("duration"), args.pop("dt"), ck, **args)
    assert not ck.exists()  # refused before any work


@pytest.mark.parametrize("backend", ["auto", "reference"])
def test_decimal_dt_chunks_are_bit_identical(tmp_path, vacuum, backend):
    # dt = 5 ms is not a power of two: t0 + i dt of a chunk restarted at its last time would differ from
    # i dt in the last bit for some steps; simulate(start_step=...) keeps the single run's step count
    model, gait = vacuum
    full = eelsim.simulate(model, gait, 0.6, 0.005, backend=backend)
    chunked = eruns.simulate_in_chunks(model, gait, 0.6, 0.005, tmp_path / "ck.npz", chunk=0.235, backend=backend)
    for name in ("time", "head_position", "head_orientation", "head_twist", "wrenches", "body_positions"):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(full, name), err_msg=name)


# --- figures -----------------------------------------------------------------------------------

def test_save_figures_from_result_and_from_file(tmp_path, small):
    model, result = small
    # with the model, the workspace margins are computed from the recorded Θ (11 samples ≤ MARGIN_POINTS)
    paths = save_figures(result, tmp_path / "a", model=model, snapshots=3, dpi=40)
    names = sorted(p.name for p in paths)
    assert names == ["head_trajectory.png", "head_velocity.png", "joint_angles.png", "joint_moments.png",
                     "motor_power.png", "motor_torques.png", "snapshots.png", "workspace_margin.png"]
    assert _files(tmp_path / "a") == names
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)
    # from a results file: no geometry, so no margin figure unless the file has the margins
    eio.save_results(result, model, None, tmp_path / "b")
    data = eio.load_arrays(tmp_path / "b" / "results.npz")
    assert "workspace_margin.png" not in {p.name for p in save_figures(data, tmp_path / "c", dpi=40)}
    data.pop("motor_torques")
    again = save_figures(data, tmp_path / "b", snapshots=0, dpi=40)
    assert sorted(p.name for p in again) == ["head_trajectory.png", "head_velocity.png", "joint_angles.png",
                                             "joint_moments.png"]


def test_motor_and_margin_figures_content(small):
    from eelsim.analysis.metrics import workspace_margin_series
    from eelsim.viz import plots

    model, result = small
    d = eio.result_arrays(result, model)
    fig = plots.motor_torque_figure(d)
    axes = fig.get_axes()
    # side by side; the planar swim's roll shaft carries rounding only (≈1e-31 N m), said and not drawn
    assert np.abs(result.motor_torques[..., 2]).max() <= 1e-12 * np.abs(result.motor_torques).max()
    assert [ax.get_title() for ax in axes] == ["motor 1 (crank, leg 1)", "motor 2 (crank, leg 2)"]
    assert "(rounding), not drawn: motor 3 (roll shaft)" in fig.get_suptitle()
    assert all(len(ax.get_lines()) == 3 for ax in axes)  # one curve per module
    np.testing.assert_array_equal(axes[1].get_lines()[2].get_ydata(), result.motor_torques[:, 2, 1])
    top, bottom = plots.motor_power_figure(d).get_axes()
    np.testing.assert_allclose(top.get_lines()[0].get_ydata(), result.motor_power[:, 0].sum(-1), rtol=1e-15)
    np.testing.assert_allclose(bottom.get_lines()[0].get_ydata(), result.motor_power.sum(axis=(1, 2)), rtol=1e-14)
    t, m = workspace_margin_series(model.modules, result.time, result.theta, max_points=4)
    ax, = plots.workspace_margin_figure({**d, "workspace_time": t, "workspace_margin": m}).get_axes()
    assert len(ax.get_lines()) == 4 and "min" in ax.get_title()  # 3 modules and the boundary m = 1


def test_a_saved_swim_loads_back_as_a_result_with_the_same_analyses(tmp_path):
    # save → load_results → energy_budget, swim_summary and the figures, against the in-memory swim:
    # the energy books bit for bit (every array is stored as float64)
    from eelsim.analysis.energy import energy_budget

    model = eelsim.paper_model(3, fluid="lighthill")
    gait = eelsim.TravellingWave(ramp_time=0.5)
    swim = eelsim.simulate(model, gait, 1.0, 0.01)
    eio.save_results(swim, model, None, tmp_path)
    back = eio.load_results(tmp_path / "results.npz")
    assert isinstance(back, eelsim.SimulationResult)
    assert back.info["model_fingerprint"] == model.fingerprint == swim.info["model_fingerprint"]
    assert back.info["dt"] == 0.01 and back.info["record_every"] == 1
    np.testing.assert_array_equal(back.extras["lengths"], model.lengths)
    a, b = energy_budget(model, swim, gait=gait), energy_budget(model, back, gait=gait)
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name
    sa, sb = eelsim.swim_summary(swim, 0.5), eelsim.swim_summary(back, 0.5)
    assert sa.keys() == sb.keys()
    for k in sa:
        np.testing.assert_array_equal(np.asarray(sa[k], dtype=object), np.asarray(sb[k], dtype=object), err_msg=k)
    drawn = {p.name for p in save_figures(back, tmp_path / "figs", dpi=30)}
    assert {"head_trajectory.png", "motor_torques.png", "snapshots.png"} <= drawn
    assert eio.load_arrays(tmp_path / "results.npz").keys() >= {"time", "lengths", "dt"}


def test_head_csv_is_the_text_of_numpys_savetxt(tmp_path, small):
    import io

    model, result = small
    eio.save_results(result, model, None, tmp_path)
    v = result.head_velocity_world
    table = np.column_stack([result.time, result.head_position, result.head_orientation, v, np.linalg.norm(v, axis=1)])
    ref = io.StringIO()
    np.savetxt(ref, table, delimiter=",", fmt="%.12g", comments="", header="time,x,y,z,qx,qy,qz,qw,vx,vy,vz,speed")
    assert (tmp_path / "head.csv").read_text() == ref.getvalue()
