"""Nothing lost when a swim fails mid-run (issue 23, item 2): the error carries the samples recorded
before the failing step (``err.result``), and ``eelsim simulate`` writes them, with a summary whose
status names the failure, then exits 1.

The failing swims: the paper's robot under PD with motor output and a 1 N m torque limit (module 10's
yaw runs into the legs' parallelogram singularity at t = 4.1225 s), a stiff PD that diverges, and a
controller that raises.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import eelsim
from eelsim.cli import main
from eelsim.control import PD, Actuators, Controller
from eelsim.errors import EelsimError, SimulationDivergedError, SingularityError
from eelsim.io import load_results

DT = 5e-3


@pytest.fixture(scope="module")
def model():
    return eelsim.paper_model()


@pytest.fixture(scope="module")
def gait(model):
    return eelsim.TravellingWave()


def _fail(fn, *a, **k):
    with pytest.raises(EelsimError) as exc:
        fn(*a, **k)
    return exc.value


def _same(a, b, n=None):
    """Every series of result b equals a's first n samples, bit for bit."""
    sa, sb = a.series(), b.series()
    assert sa.keys() == sb.keys()
    for name in sa:
        if sa[name] is None:
            assert sb[name] is None, name
            continue
        x, y = np.asarray(sa[name]), np.asarray(sb[name])
        if x.ndim and x.shape[0] == len(a.time):
            x = x[:n]
        np.testing.assert_array_equal(y, x, err_msg=name)


@pytest.fixture(scope="module")
def singular(model, gait):
    """The PD swim with a 1 N m limit, failed, per (backend, record_every): (controller, actuators, error)."""
    ctl, act, done = PD(gait, output="motor"), Actuators(torque_limit=1.0, stops=None), {}  # no stops to hold it

    def get(backend, every):
        if (backend, every) not in done:
            done[backend, every] = _fail(eelsim.simulate, model, ctl, 5.0, DT, actuators=act, record_every=every,
                                         backend=backend)
        return ctl, act, done[backend, every]

    return get


@pytest.mark.parametrize("backend, every", [("fast", 1), ("fast", 7), ("reference", 7)])
def test_a_leg_singularity_keeps_the_samples_before_the_failing_step(model, singular, backend, every):
    ctl, act, err = singular(backend, every)
    assert isinstance(err, SingularityError) and err.time == pytest.approx(4.1225)
    part = err.result
    step = math.floor(err.time / DT + 1e-9)  # 824: its second stage, at 4.1225 s, fails
    # every recorded step before the failing one: the last is the last multiple of record_every below it
    assert len(part.time) == (step - 1) // every + 1
    assert part.time[-1] == pytest.approx(((step - 1) // every) * every * DT, abs=1e-12)
    # the partial result is the run that stops there, bit for bit
    whole = eelsim.simulate(model, ctl, part.time[-1], DT, actuators=act, record_every=every, backend=backend)
    _same(whole, part)
    assert part.info["controller"] == whole.info["controller"] and part.info["loop"] == whole.info["loop"]


def test_the_compiled_and_the_reference_partial_results_agree(singular):
    fast, ref = singular("fast", 7)[2].result, singular("reference", 7)[2].result
    np.testing.assert_array_equal(fast.time, ref.time)
    # the two backends' rounding, grown over 4 s of a swim near a singularity
    np.testing.assert_allclose(fast.theta, ref.theta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.head_position, ref.head_position, rtol=0, atol=1e-9)


@pytest.mark.parametrize("backend", ["fast", "reference"])
def test_a_diverging_swim_keeps_what_came_before(model, gait, backend):
    ctl = PD(gait, kp=1000.0, kd=0.0)  # unstable at dt = 20 ms: diverges at 0.08 s
    err = _fail(eelsim.simulate, model, ctl, 1.0, 0.02, backend=backend)
    assert isinstance(err, SimulationDivergedError)
    part = err.result
    assert 0 < len(part.time) and part.time[-1] < err.time
    assert np.all(np.isfinite(part.theta)) and np.all(np.isfinite(part.head_position))
    _same(eelsim.simulate(model, ctl, part.time[-1], 0.02, backend=backend), part)


class _Breaks(Controller):
    """A PD that raises once t passes ``at`` (a controller's own error, e.g. a sensor read failing)."""

    output = "joint"

    def __init__(self, gait, at):
        self.pd, self.at = PD(gait), at

    def torques(self, t, state):
        if t > self.at:
            raise ValueError(f"sensor lost at t = {t:.6g} s")
        return self.pd.torques(t, state)

    def reference(self, t, state, model):
        return self.pd.reference(t, state, model)


def test_a_controller_error_keeps_the_samples_before_it(model, gait):
    with pytest.raises(ValueError, match="sensor lost") as exc:
        eelsim.simulate(model, _Breaks(gait, 0.1), 1.0, DT)
    part = exc.value.result
    # t = 0.1 s is step 20; the first stage past it is step 20's second (t + dt/2): samples 0…19 kept
    assert len(part.time) == 20 and part.time[-1] == pytest.approx(0.095)
    _same(eelsim.simulate(model, _Breaks(gait, 9.0), part.time[-1], DT), part)


def test_a_failure_in_the_first_step_carries_no_result(model, gait):
    with pytest.raises(ValueError, match="sensor lost") as exc:
        eelsim.simulate(model, _Breaks(gait, -1.0), 1.0, DT)
    assert getattr(exc.value, "result", None) is None


# --- eelsim simulate -----------------------------------------------------------------------------

def _config(tmp_path, every):
    f = tmp_path / "pd.toml"
    f.write_text(f'[control]\ntype = "pd"\noutput = "motor"\ntorque_limit = 1.0\nstops = {{type = "none"}}\n'
                 f'[output]\ndir = "{(tmp_path / "run").as_posix()}"\ncheckpoint_every = {every}\n'
                 f'[simulation]\nduration = 6.0\n')
    return f


@pytest.mark.parametrize("every", [0, 1.0])
def test_the_cli_writes_the_partial_swim_and_exits_1(tmp_path, capsys, every):
    status = main(["simulate", str(_config(tmp_path, every)), "--quiet"])
    out, err = capsys.readouterr()
    assert status == 1
    run = tmp_path / "run"
    assert err.count("\n") == 1 and err.startswith("eelsim: error: module 10, leg 1: leg singularity")
    assert f"at t = 4.1225 s; the swim up to t = 4.115 s is in {run} (" in err and "results.npz" in err
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"].startswith("failed: SingularityError") and summary["failed_at"] == pytest.approx(4.1225)
    res = load_results(run / "results.npz")
    assert res.time[-1] == pytest.approx(4.115) and len(res.time) == 824  # steps 0…823: before the failing one
    for name in ("head.csv", "config.json", "head_trajectory.png"):
        assert (run / name).is_file(), name
    assert not (run / "checkpoint").exists()  # the results supersede it, as for a finished run


def test_a_failed_run_is_not_resumed_as_finished(tmp_path, capsys):
    cfg = _config(tmp_path, 1.0)
    assert main(["simulate", str(cfg), "--quiet"]) == 1
    capsys.readouterr()
    # --resume: the folder holds a failed run, not a finished one: refused, nothing changed
    before = (tmp_path / "run" / "results.npz").read_bytes()
    assert main(["simulate", str(cfg), "--quiet", "--resume"]) != 0
    assert "failed" in capsys.readouterr().err
    assert (tmp_path / "run" / "results.npz").read_bytes() == before
