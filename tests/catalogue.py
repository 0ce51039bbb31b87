"""The catalogue of swims: every fluid, every motion law, gravity and ballast, every built-in controller
with joint and motor output, limits and passive modules, on both backends where they differ.

Each case is short (≤ 1 s of swim) and records its final state and a few series. The stored values
(tests/data/catalogue.npz) were recorded by this script on the tree before the compiled engine's
redesign (issue 21, commit 05b9fa5); tests/test_catalogue.py re-runs every case and requires the same
numbers to 1e-12 of each quantity's scale (swims without saturation) or 1e-9 (saturated swims, whose
two correct loops drift apart by rounding, docs/control.md §6). They are regression values, not truth.

    python tests/catalogue.py --record tests/data/catalogue.npz [--only NAME ...]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

import eelsim
from eelsim import control

GaitSequence = eelsim.GaitSequence

# quantities compared, and the relative bound of each case kind
FIELDS = ("final_state", "head_position", "theta", "head_acceleration", "applied_torques", "motor_torques")
TIGHT, SATURATED = 1e-12, 1e-9
# a computed-torque swim whose law moved from the Python loop to the compiled one (issue 21): the two loops
# agree to 2e-12 of the head acceleration's scale on the plain wave too (tests/test_laws.py shows it)
LOOPS = 5e-12


def _wave(**kw):
    return eelsim.TravellingWave(**kw)


def _spatial():
    return eelsim.GaitSum((_wave(), _wave(axis="pitch", amplitude=0.1, period=2.0, phase=0.7),
                           _wave(axis="roll", amplitude=0.05, period=2.5, wavelength=1.0)))


def _sampled(n):
    t = np.linspace(0.0, 1.5, 31)
    th = np.zeros((t.size, n, 3))
    k = np.arange(1, n + 1)
    th[:, :, 2] = 0.05 * np.sin(2 * np.pi * (t[:, None] / 1.5 - k[None, :] / 6)) * np.minimum(t[:, None] / 0.5, 1) ** 3
    th[:, :, 1] = 0.02 * np.cos(2 * np.pi * t[:, None] / 1.5) * (t[:, None] / 1.5) ** 2
    return eelsim.SampledGait(t, th)


def _turn_offset():
    return eelsim.GaitSum((_wave(), eelsim.JointOffset("yaw", 0.05, ramp_time=0.5)))


def _sequence():
    return GaitSequence([(0.0, _wave()), (0.3, _turn_offset()),
                         (0.6, eelsim.GaitSum((_wave(), eelsim.JointOffset("pitch", 0.04, modules=(2, 3, 5),
                                                                            start=0.5, ramp_time=0.2))))],
                        blend=0.2)


def _function_gait(n):
    law = _wave()

    def fn(t):
        m = law.evaluate(t, eelsim.paper_model(n, leg_length=None))
        return m.theta, m.theta_dot, m.theta_ddot

    return eelsim.FunctionGait(fn)


class MyPD(control.PD):
    """A subclass that changes nothing it computes (stays on the compiled loop from issue 21 on)."""


def cases():
    """name → (model factory, driver factory, simulate kwargs, bound)."""
    pm = eelsim.paper_model
    wave = _wave
    out = {}
    # prescribed: every fluid, every motion law, gravity and ballast
    for fluid in ("morison", "kirchhoff", "lighthill"):
        out[f"wave_{fluid}"] = (lambda f=fluid: pm(fluid=f), wave, {}, TIGHT)
    out["wave_vacuum"] = (lambda: pm(fluid=None), wave, {}, TIGHT)
    out["wave_no_legs"] = (lambda: pm(leg_length=None), wave, {}, TIGHT)
    out["wave_6_modules"] = (lambda: pm(6), lambda: wave(amplitude=0.15, ramp_time=0.5), {}, TIGHT)
    out["spatial_sum"] = (lambda: pm(leg_length=None), _spatial, {}, TIGHT)
    out["pitch_wave"] = (pm, lambda: wave(axis="pitch", amplitude=0.1), {}, TIGHT)
    out["turn_offset"] = (pm, _turn_offset, {}, TIGHT)
    out["dive_offset_modules"] = (pm, lambda: eelsim.GaitSum((wave(), eelsim.JointOffset(
        "pitch", 0.05, modules=(1, 4, 7), start=0.2, ramp_time=0.3, stop=0.6))), {}, TIGHT)
    out["roll_offset"] = (lambda: pm(leg_length=None), lambda: eelsim.JointOffset("roll", 0.1, ramp_time=0.4), {},
                          TIGHT)
    out["asymmetric"] = (pm, lambda: eelsim.AsymmetricWave(asymmetry=0.4), {}, TIGHT)
    out["sequence"] = (pm, _sequence, {}, TIGHT)
    out["turn_bias"] = (pm, lambda: control.TurnBias(wave(), 0.05, start=0.1, ramp_time=0.5), {}, TIGHT)
    out["sampled"] = (lambda: pm(leg_length=None), lambda: _sampled(12), {}, TIGHT)
    out["function_gait"] = (lambda: pm(6, leg_length=None), lambda: _function_gait(6), {}, TIGHT)
    out["gravity_ballast"] = (lambda: pm(gravity=9.81, ballast_mass=0.05, ballast_offset=(0.0, -0.01)), _spatial,
                              {}, TIGHT)
    out["gravity_heavy"] = (lambda: pm(gravity=9.81, body_density=1050.0), wave, {}, TIGHT)
    out["wave_reference"] = (lambda: pm(6), lambda: wave(ramp_time=0.5), {"duration": 0.3, "backend": "reference"},
                             TIGHT)
    out["sequence_reference"] = (lambda: pm(6), _sequence, {"duration": 0.3, "backend": "reference"}, TIGHT)
    # torque-driven: every built-in controller, joint and motor output, limits, passive modules
    for output in ("joint", "motor"):
        out[f"pd_{output}"] = (pm, lambda o=output: control.PD(wave(), output=o), {}, TIGHT)
        out[f"ct_{output}"] = (pm, lambda o=output: control.ComputedTorque(wave(), output=o), {}, TIGHT)
        out[f"cpg_{output}"] = (pm, lambda o=output: control.CPG(output=o), {}, TIGHT)
    out["ct_own_model"] = (pm, lambda: control.ComputedTorque(wave(), model=pm(C1=0.02)), {}, LOOPS)
    out["heading_pd"] = (pm, lambda: control.Heading(control.PD(wave()), heading=3.0, kp=0.3, ki=0.05), {}, TIGHT)
    out["heading_cpg_waypoint"] = (pm, lambda: control.Heading(control.CPG(), waypoint=(-2.0, 1.0)), {}, TIGHT)
    out["heading_ct_motor"] = (pm, lambda: control.Heading(control.ComputedTorque(wave(), output="motor"),
                                                           heading=3.3), {}, TIGHT)
    out["pd_turn_bias"] = (pm, lambda: control.PD(control.TurnBias(wave(), 0.05, ramp_time=0.5)), {}, TIGHT)
    out["pd_sequence"] = (pm, lambda: control.PD(_sequence()), {}, TIGHT)
    out["pd_asymmetric_motor"] = (pm, lambda: control.PD(eelsim.AsymmetricWave(asymmetry=0.3), output="motor"), {},
                                  TIGHT)
    out["ct_offset"] = (pm, lambda: control.ComputedTorque(_turn_offset()), {}, LOOPS)
    out["pd_sampled"] = (lambda: pm(leg_length=None), lambda: control.PD(_sampled(12)), {}, TIGHT)
    out["pd_subclass"] = (pm, lambda: MyPD(wave()), {}, TIGHT)
    out["pd_gravity"] = (lambda: pm(gravity=9.81, ballast_mass=0.05), lambda: control.PD(wave(), output="motor"),
                         {}, TIGHT)
    out["pd_torque_limit"] = (pm, lambda: control.PD(wave(), kp=60.0), {
        "actuators": control.Actuators(torque_limit=0.05)}, SATURATED)
    out["pd_motor_limits"] = (pm, lambda: control.PD(wave(), kp=60.0, output="motor"), {
        "actuators": control.Actuators(torque_limit=0.5, speed_limit=(2.0, 2.0, 3.0))}, SATURATED)
    out["ct_motor_limited"] = (pm, lambda: control.ComputedTorque(wave(), output="motor"), {
        "actuators": control.Actuators(torque_limit=0.05)}, SATURATED)
    out["pd_passive"] = (pm, lambda: control.PD(wave()), {
        "actuators": control.Actuators(passive=control.Passive((10, 11, 12), stiffness=2.0, damping=0.1))}, TIGHT)
    out["cpg_passive_motor"] = (pm, lambda: control.CPG(output="motor"), {
        "actuators": control.Actuators(passive=control.Passive((12,), stiffness=(0.0, 1.0, 1.5)))}, TIGHT)
    out["pd_rotors"] = (_rotors, lambda: control.PD(wave(), output="motor"), {}, TIGHT)
    out["ct_rotors"] = (_rotors, lambda: control.ComputedTorque(wave(), output="motor"), {}, TIGHT)
    out["pd_reference"] = (lambda: pm(6), lambda: control.PD(wave(ramp_time=0.5), output="motor"),
                           {"duration": 0.3, "backend": "reference"}, TIGHT)
    return out


def _rotors():
    m = eelsim.paper_model()
    return m.replace(modules=eelsim.module_geometries(m.n_modules, rotor_inertia=(2e-5, 1e-5, 3e-5),
                                                      viscous_friction=(2e-3, 1e-3, 3e-3), coulomb_friction=1e-3))


def run(name, spec):
    """The case's recorded quantities (a dict of arrays)."""
    model_fn, driver_fn, kw, _ = spec
    kw = {"duration": 1.0, "dt": 5e-3, **kw}
    res = eelsim.simulate(model_fn(), driver_fn(), **kw)
    state = np.asarray(res.final_state, dtype=float)
    if res.stop_dissipation is not None:  # the joint stops (on by default since the catalogue was recorded) add
        # their dissipated energy to the state: none of these swims touches a stop, so it is 0 and the rest as it was
        if np.any(res.stop_torques != 0.0) or res.stop_dissipation[-1] != 0.0:
            raise AssertionError(f"{name}: the swim touched a joint stop (the catalogue's cases must not)")
        state = state[:-1]
    out = {"final_state": state, "head_position": res.head_position[::20],
           "theta": res.theta[::20], "head_acceleration": res.head_acceleration[::20]}
    for key in ("applied_torques", "motor_torques"):
        value = getattr(res, key, None)
        if value is not None:
            out[key] = np.asarray(value)[::20]
    return out


def record(path, only=()):
    data = {}
    if only and os.path.exists(path):
        with np.load(path) as old:
            data = dict(old)
    for name, spec in cases().items():
        if only and name not in only:
            continue
        for key, value in run(name, spec).items():
            data[f"{name}/{key}"] = value
        print(name, file=sys.stderr)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), suffix=".npz")
    os.close(fd)
    np.savez(tmp, **data)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", required=True)
    ap.add_argument("--only", nargs="*", default=())
    args = ap.parse_args()
    record(args.record, set(args.only))
