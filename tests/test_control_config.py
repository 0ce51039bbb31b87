"""The [control] section and torque-driven runs from the command line (docs/control.md §8)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import eelsim
from eelsim import config as C
from eelsim import io as eio
from eelsim.cli import main
from eelsim.control import CPG, PD, Actuators, ComputedTorque, Heading, Passive
from eelsim.errors import ConfigError
from eelsim.runs import simulate_in_chunks


def _error(tmp_path, text) -> ConfigError:
    path = tmp_path / "c.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        C.load_config(path)
    return info.value


@pytest.mark.parametrize("text, key, shows", [
    ("[control]\ntyp = \"pd\"\n", "control.typ", ['did you mean "type"', "allowed in [control]"]),
    ("[control]\ntype = \"pid\"\n", "control.type", ['"pid"', "computed_torque", 'did you mean "pd"']),
    ("[control]\ntype = \"pd\"\nkp = -1.0\n", "control.kp", ["-1.0", "≥ 0"]),
    ("[control]\ntype = \"pd\"\nkd = 1e12\n", "control.kd", ["≤ 1e+09", "explicit RK4"]),
    ("[control]\ntorque_limit = [1.0, 2.0]\n", "control.torque_limit", ["3 values", "a list of 2"]),
    ("[control]\ntorque_limit = -1.0\n", "control.torque_limit", ["-1.0", "≥ 0"]),
    ("[control]\npassive = {modules = [13]}\n", "control.passive.modules", ["1 … robot.n_modules = 12", "[13]"]),
    ("[control]\npassive = {modules = [2], stifness = 1.0}\n", "control.passive.stifness", ['did you mean']),
    ("[control]\npassive = 3\n", "control.passive", ["expected a table"]),
    ("[control]\ntype = \"pd\"\noutput = \"motor\"\n[modules]\nlegs = false\n", "control.output", ["needs the legs"]),
    ("[control]\ntype = \"pd\"\n[simulation]\nmethod = \"RK45\"\n", "simulation.method", ['"rk4" only']),
    ("[control]\nwaypoint = [1.0]\n", "control.waypoint", ["[x, y]"]),
    ("[control]\nsteer = \"left\"\n", "control.steer", ['"left"', "heading"]),
    ("[control]\ntorque_limit = [0.0, 0.0, 0.0]\n", "control.torque_limit", ["0 (no limit) or 3 values > 0"]),
    ("[control]\ntype = \"pd\"\nkp = [[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]\n", "control.kp",
     ["robot.n_modules = 12", "a list of 2"]),
])
def test_control_keys_are_refused_with_their_path(tmp_path, text, key, shows):
    err = _error(tmp_path, text)
    assert err.key == key and str(err).startswith(f"{key}:"), str(err)
    for s in shows:
        assert s in str(err), (s, str(err))
    assert "\n" not in str(err)


def test_controllers_from_config():
    model = eelsim.paper_model()
    gait = eelsim.TravellingWave()
    cfg = C.load_config(None)
    assert C.driver_from_config(cfg, model, gait) == (gait, None)  # the paper: prescribed motion
    cfg = C.load_config(None, {"control": {"type": "computed_torque", "torque_limit": 2.0, "steer": "heading",
                                           "heading": 2.8, "passive": {"modules": [11, 12], "stiffness": 1.0}}})
    ctrl, act = C.driver_from_config(cfg, model, gait)
    assert isinstance(ctrl, Heading) and isinstance(ctrl.inner, ComputedTorque)
    assert ctrl.output == "motor" and ctrl.heading == 2.8 and ctrl.inner.kp == 100.0  # the type's default gains
    assert act.torque_limit.tolist() == [2.0] * 3 and act.passive.modules == (11, 12)
    ctrl, _ = C.driver_from_config(C.load_config(None, {"control": {"type": "cpg", "output": "joint"}}), model, gait)
    assert isinstance(ctrl, CPG) and ctrl.output == "joint" and ctrl.kp == 20.0
    # the preset round-trips and leaves the gains to the type
    text = C.preset_text()
    assert "passive = {modules = [], stiffness = 0.0, damping = 0.0}" in text and "\nkp =" not in text


def test_cli_torque_driven_run_reports_control(tmp_path, capsys):
    cfg = tmp_path / "pd.toml"
    cfg.write_text("[simulation]\nduration = 3.0\n[output]\ncheckpoint_every = 1.0\n"
                   "[control]\ntype = \"pd\"\ntorque_limit = 1.0\npassive = {modules = [12], stiffness = 0.5}\n",
                   encoding="utf-8")
    out = tmp_path / "out"
    assert main(["simulate", str(cfg), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["control_output"] == "motor" and summary["torque_limit"] == 1.0
    assert 0 < summary["saturated_fraction"] < 1 and summary["peak_applied_torque"] <= 1.0 + 1e-12
    assert summary["max_tracking_error"] > 0
    assert (out / "control.png").stat().st_size > 10_000
    r = eio.load_results(out / "results.npz")
    assert r.applied_torques.shape == r.commanded_torques.shape == (len(r.time), 12, 3)
    assert np.all(r.applied_torques[:, 11] == 0.0)


def test_chunked_torque_run_is_bit_identical(tmp_path):
    # the CLI's checkpointed path: chunks continued from the whole state (head, Θ, Θ̇, oscillators, PID)
    model, gait = eelsim.paper_model(), eelsim.TravellingWave()
    act = Actuators(torque_limit=2.0, passive=Passive([12], 0.5, 0.05))
    ctrl = Heading(CPG.from_gait(gait, model, output="motor"), heading=2.5)
    whole = eelsim.simulate(model, ctrl, 1.0, 5e-3, actuators=act, record_every=3)
    parts = simulate_in_chunks(model, ctrl, 1.0, 5e-3, tmp_path / "ck", chunk=0.3, record_every=3, actuators=act)
    for name in ("head_position", "theta", "theta_dot", "controller_state", "applied_torques", "tracking_error"):
        np.testing.assert_array_equal(getattr(parts, name), getattr(whole, name), err_msg=name)
    assert whole.controller_state.shape == (len(whole.time), 3 + 3 * 12)


def test_pd_motor_output_maps_through_the_legs_statics():
    # Γ = H^{−T} τ: the motors' virtual power equals the joints' (rotors and friction aside)
    model = eelsim.paper_model()
    r = eelsim.simulate(model, PD(eelsim.TravellingWave(), output="motor"), 0.5, 5e-3)
    tau = eelsim.simulate(model, PD(eelsim.TravellingWave()), 0.5, 5e-3)
    np.testing.assert_allclose(r.head_position, tau.head_position, rtol=0, atol=1e-9)
