"""eelsim.export: the Pinocchio model against our inverse dynamics, the MJCF against our kinematics
and Pinocchio's mass matrix, and ``eelsim export``.

The Pinocchio tests run in CI (pin is in the test extra); the MuJoCo tests are skipped where
mujoco (the bench/export extra) is absent.
"""

from __future__ import annotations

import importlib
import os
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import eelsim
from eelsim import export
from eelsim.cli import main
from eelsim.dynamics.kinematics import body_poses

N = 5  # modules: 3-D coupling through every joint, fast


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)))


@pytest.fixture(scope="module")
def model():
    return eelsim.paper_model(N, fluid=None, leg_length=None)


def random_state(rng, n, scale=0.4):
    """Head twist (6,), Θ, Θ̇, Θ̈ (n, 3), head position (3,) and quaternion (x, y, z, w)."""
    return (rng.normal(size=6), scale * rng.uniform(-1, 1, (n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
            rng.normal(size=3), Rotation.random(random_state=rng).as_quat())


def _peer(name):
    # skipped only where the peer is absent; CI sets EELSIM_REQUIRE_PEERS=1 so a broken install fails
    if os.environ.get("EELSIM_REQUIRE_PEERS"):
        return importlib.import_module(name)
    return pytest.importorskip(name)


def _pin():
    return _peer("pinocchio")


def _mujoco():
    return _peer("mujoco")


def pin_mass_matrix(pin, pm, q):
    data = pm.createData()
    M = pin.crba(pm, data, q)
    return np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle


# --- Pinocchio ------------------------------------------------------------------------------

def test_pinocchio_head_acceleration_equals_inverse_dynamics(model, rng):
    # crba + rnea (head acceleration 0) + 6×6 solve, as a user would; measured 7.4e-15 relative
    pin = _pin()
    pm = export.to_pinocchio(model)
    assert (pm.nq, pm.nv) == (7 + 3 * N, 6 + 3 * N)
    data = pm.createData()
    worst = 0.0
    for _ in range(10):
        nu, th, thd, thdd, pos, quat = random_state(rng, N)
        q, v = export.pinocchio_state(model, nu, th, thd, head_position=pos, head_orientation=quat)
        a = np.concatenate([np.zeros(6), thdd.ravel()])
        M = pin_mass_matrix(pin, pm, q)
        b = pin.rnea(pm, data, q, v, a)
        acc = export.classical_head_acceleration(np.linalg.solve(M[:6, :6], -b[:6]), nu)
        ref = eelsim.inverse_dynamics(model, nu, th, thd, thdd).head_acceleration
        worst = max(worst, rel(acc, ref))
    assert worst <= 1e-10, worst


def test_pinocchio_mass_and_layout(model):
    pin = _pin()
    pm = export.to_pinocchio(model)
    assert abs(pin.computeTotalMass(pm) - model.total_mass) <= 1e-12 * model.total_mass
    assert np.all(pm.gravity.vector == 0)
    names = list(pm.names)
    assert names[:5] == ["universe", "head", "m1_roll", "m1_pitch", "m1_yaw"] and names[-1] == f"m{N}_yaw"
    mass, com, _ = export.body_inertias(model)
    for k in range(N + 1):  # body k on joint 3k + 1; appendBodyToJoint adds to a zero inertia: 1 ulp
        np.testing.assert_allclose(pm.inertias[3 * k + 1].lever, com[k], rtol=1e-15, atol=0)
        assert pm.inertias[3 * k + 1].mass == mass[k]


def test_pinocchio_state_layout_and_errors(model, rng):
    nu, th, thd, _, pos, quat = random_state(rng, N)
    q, v = export.pinocchio_state(model, nu, th, thd, pos, Rotation.from_quat(quat).as_matrix())
    np.testing.assert_allclose(q[3:7] * np.sign(q[6] * quat[3]), quat, rtol=0, atol=1e-15)  # (3, 3) → xyzw
    np.testing.assert_array_equal(q[7:], th.ravel())
    np.testing.assert_array_equal(v, np.concatenate([nu, thd.ravel()]))
    q0, _ = export.pinocchio_state(model, nu, th, thd)
    np.testing.assert_array_equal(q0[:7], [0, 0, 0, 0, 0, 0, 1])
    with pytest.raises(ValueError, match=r"theta: expected shape \(5, 3\), got \(4, 3\)"):
        export.pinocchio_state(model, nu, th[:4], thd)
    with pytest.raises(ValueError, match="head_orientation: expected a unit quaternion"):
        export.pinocchio_state(model, nu, th, thd, head_orientation=[0, 0, 0, 2.0])
    with pytest.raises(TypeError, match="model: expected an eelsim.EelModel"):
        export.to_mjcf("paper")


def test_classical_head_acceleration_adds_omega_cross_v():
    a = export.classical_head_acceleration(np.zeros(6), [1.0, 0, 0, 0, 0, 2.0])
    np.testing.assert_array_equal(a, [0, 2.0, 0, 0, 0, 0])  # ω × v = 2 z × x = 2 y


def test_missing_pinocchio_names_the_extra(model, monkeypatch):
    monkeypatch.setitem(sys.modules, "pinocchio", None)  # makes `import pinocchio` raise ImportError
    with pytest.raises(ImportError, match=r'pip install "eelsim\[bench\]" \(or pip install pin\)'):
        export.to_pinocchio(model)


# --- MuJoCo ---------------------------------------------------------------------------------

def test_mjcf_bodies_masses_and_inertias(model):
    mj = _mujoco()
    mm = mj.MjModel.from_xml_string(export.to_mjcf(model))
    assert (mm.nbody, mm.nq, mm.nv, mm.nu) == (N + 2, 7 + 3 * N, 6 + 3 * N, 0)  # + the world body
    assert abs(mm.body_mass.sum() - model.total_mass) <= 1e-12 * model.total_mass
    mass, com, inertia = export.body_inertias(model)
    np.testing.assert_array_equal(mm.body_mass[1:], mass)
    np.testing.assert_array_equal(mm.body_ipos[1:], com)
    np.testing.assert_array_equal(mm.body_inertia[1:], np.diagonal(inertia, axis1=1, axis2=2))
    np.testing.assert_array_equal(mm.body_iquat[1:], np.tile([1.0, 0, 0, 0], (N + 1, 1)))
    assert np.all(mm.opt.gravity == 0) and mm.opt.timestep == 1e-3 and np.all(mm.geom_contype == 0)


def test_fullinertia_for_a_non_diagonal_inertia():
    # the symmetric eel bodies never need it: a rotated box inertia checks the branch; measured 1e-17
    mj = _mujoco()
    R = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    inertia = R @ np.diag([0.01, 0.02, 0.025]) @ R.T
    xml = (f'<mujoco><compiler inertiafromgeom="false"/><worldbody><body><freejoint/>'
           f'{export._inertial(2.0, [0.1, 0, 0], inertia)}</body></worldbody></mujoco>')
    mm = mj.MjModel.from_xml_string(xml)
    Rq = Rotation.from_quat(np.roll(mm.body_iquat[1], -1)).as_matrix()  # MuJoCo's (w, x, y, z) → scipy's
    assert np.abs(Rq @ np.diag(mm.body_inertia[1]) @ Rq.T - inertia).max() <= 1e-15


def test_mjcf_kinematics_equal_body_poses(model, rng):
    # MuJoCo composes a body's hinges in order (Rx Ry Rz, eq. 1); measured 9e-16 (xpos), 1.4e-15 (xmat)
    mj = _mujoco()
    mm = mj.MjModel.from_xml_string(export.to_mjcf(model))
    d = mj.MjData(mm)
    for _ in range(10):
        _, th, _, _, pos, quat = random_state(rng, N, scale=1.5)
        d.qpos[:] = np.concatenate([pos, np.roll(quat, 1), th.ravel()])  # MuJoCo: scalar-first
        mj.mj_kinematics(mm, d)
        R, p = body_poses(model.joint_offsets, th, Rotation.from_quat(quat).as_matrix(), pos)
        assert np.abs(d.xpos[1:] - p).max() <= 1e-12
        assert np.abs(d.xmat[1:].reshape(-1, 3, 3) - R).max() <= 1e-12
        xq = Rotation.from_matrix(R).as_quat()  # quaternions agree up to sign
        signs = np.sign(np.sum(np.roll(xq, 1, axis=1) * d.xquat[1:], axis=1, keepdims=True))
        assert np.abs(d.xquat[1:] - signs * np.roll(xq, 1, axis=1)).max() <= 1e-12


def test_mujoco_mass_matrix_equals_pinocchio(model, rng):
    # v_pin = T v_mj with T = diag(R_w0ᵀ, 1, 1): MuJoCo's free-joint linear velocity is in the world
    # frame, Pinocchio's in Σ_0 (angular velocity local in both); so M_mj = Tᵀ M_pin T. Measured 6e-16 (0.54 without T)
    mj, pin = _mujoco(), _pin()
    mm = mj.MjModel.from_xml_string(export.to_mjcf(model))
    pm = export.to_pinocchio(model)
    d = mj.MjData(mm)
    M_mj = np.zeros((mm.nv, mm.nv))
    full_m = (lambda: mj.mj_fullM(mm, M_mj, d.qM)) if hasattr(d, "qM") else (lambda: mj.mj_fullM(mm, d, M_mj))
    for _ in range(5):
        nu, th, thd, _, pos, quat = random_state(rng, N, scale=1.0)
        q, _ = export.pinocchio_state(model, nu, th, thd, head_position=pos, head_orientation=quat)
        d.qpos[:] = np.concatenate([pos, np.roll(quat, 1), th.ravel()])
        mj.mj_forward(mm, d)
        full_m()  # MuJoCo 3: mj_fullM(m, dst, d.qM); 4: mj_fullM(m, d, dst)
        T = np.eye(mm.nv)
        T[:3, :3] = Rotation.from_quat(quat).as_matrix().T
        assert rel(M_mj, T.T @ pin_mass_matrix(pin, pm, q) @ T) <= 1e-10


def test_mujoco_fluid_and_servo_options(model):
    mj = _mujoco()
    mm = mj.MjModel.from_xml_string(export.to_mjcf(model, fluid=True, timestep=5e-3, integrator="Euler",
                                                   position_gain=200.0))
    assert mm.opt.density == 1000.0 and mm.opt.viscosity == export.WATER_VISCOSITY and mm.opt.timestep == 5e-3
    assert np.all(mm.geom_fluid[:, 0] == 1) and mm.nu == 3 * N  # fluidshape="ellipsoid" on every geom
    assert mm.opt.integrator == mj.mjtIntegrator.mjINT_EULER
    for kw, match in [(dict(timestep=0.0), "timestep: expected a finite number of seconds > 0, got 0.0"),
                      (dict(integrator="rk4"), "integrator: expected one of"),
                      (dict(position_gain=-1.0), "position_gain: expected a finite number > 0 or None")]:
        with pytest.raises(ValueError, match=match):
            export.to_mjcf(model, **kw)


def test_torque_motors_on_every_hinge_with_the_given_range(model):
    mj = _mujoco()
    mm = mj.MjModel.from_xml_string(export.to_mjcf(model, actuators="torque", torque_limit=[0.5, 1.0, 2.0]))
    assert mm.nu == 3 * N
    names = [mj.mj_id2name(mm, mj.mjtObj.mjOBJ_ACTUATOR, i) for i in range(mm.nu)]
    assert names == [f"m{k}_{a}" for k in range(1, N + 1) for a in ("roll", "pitch", "yaw")]
    assert np.all(mm.actuator_trntype == mj.mjtTrn.mjTRN_JOINT)
    assert [mj.mj_id2name(mm, mj.mjtObj.mjOBJ_JOINT, int(j)) for j in mm.actuator_trnid[:, 0]] == names
    np.testing.assert_array_equal(mm.actuator_gear[:, 0], 1.0)
    np.testing.assert_array_equal(mm.actuator_ctrlrange, np.tile([[-0.5, 0.5], [-1.0, 1.0], [-2.0, 2.0]], (N, 1)))
    assert np.all(mm.actuator_ctrllimited == 1)
    free = mj.MjModel.from_xml_string(export.to_mjcf(model, actuators="torque"))  # no limit: unlimited motors
    assert free.nu == 3 * N and np.all(free.actuator_ctrllimited == 0)
    servo = mj.MjModel.from_xml_string(export.to_mjcf(model, actuators="position", position_gain=50.0))
    np.testing.assert_array_equal(servo.actuator_gainprm[:, 0], 50.0)


@pytest.mark.parametrize("kw, match", [
    (dict(actuators="motor"), "actuators: expected one of \\['torque', 'position'\\] or None, got 'motor'"),
    (dict(actuators="position"), "position_gain: the position servos"),
    (dict(torque_limit=1.0), "torque_limit: only for actuators=\"torque\", got actuators=None"),
    (dict(actuators="torque", position_gain=5.0), "position_gain: only for actuators=\"position\""),
    (dict(actuators="torque", torque_limit=-1.0), "torque_limit: expected a finite number > 0 \\[N m\\]"),
    (dict(actuators="torque", torque_limit=[1.0, 2.0]), "torque_limit: expected .* or 3 of them"),
    (dict(actuators="torque", torque_limit="1"), "torque_limit: expected"),
    (dict(actuators="torque", torque_limit=[1.0, "a", 2.0]), "torque_limit: expected"),
])
def test_bad_actuator_options_are_refused_naming_the_argument(model, kw, match):
    with pytest.raises(ValueError, match=match):
        export.to_mjcf(model, **kw)


class _Held(eelsim.control.Controller):
    """Constant joint torques τ_Θ (n, 3)."""

    output = "joint"

    def __init__(self, tau):
        self.tau = np.asarray(tau, dtype=float)

    def torques(self, t, state):
        return self.tau


def _both_swims(model, scale, dt=1e-3):
    """eelsim's and MuJoCo's 1 s swims (RK4, ``dt``) under the constant joint torques ``scale`` × a fixed
    pattern, on the torque motors of ``model``'s MJCF: (eelsim's result, the MjModel, MuJoCo's head positions
    (N, 3) and joint angles (N, n, 3))."""
    mj = _mujoco()
    tau = scale * np.array([[1.0, -0.5, 0.8], [-0.3, 0.6, -1.0], [0.7, 0.2, 0.5], [-0.9, -0.4, 0.3],
                            [0.4, 0.9, -0.6]])
    ours = eelsim.simulate(model, _Held(tau), 1.0, dt, backend="fast")
    mm = mj.MjModel.from_xml_string(export.to_mjcf(model, timestep=dt, integrator="RK4", actuators="torque",
                                                   torque_limit=1.0))
    d = mj.MjData(mm)
    d.ctrl[:] = tau.ravel()
    head, theta = [d.qpos[:3].copy()], [d.qpos[7:].copy()]
    for _ in range(len(ours.time) - 1):
        mj.mj_step(mm, d)
        head.append(d.qpos[:3].copy())
        theta.append(d.qpos[7:].copy())
    return ours, mm, np.array(head), np.array(theta).reshape(-1, N, 3)


def test_a_mujoco_swim_under_joint_torques_agrees_with_eelsim_in_vacuum(model):
    """The same constant joint torques on the torque motors and on eelsim's torque-driven swim, in vacuum,
    RK4 at the same 1 ms step, 1 s (the hinges are not limited): measured 1.4e-13 m (head position) and
    1.4e-13 rad (joint angles, which swing up to 3.3 rad) apart; the bound is the issue's 1e-8."""
    # the legless robot: no workspace to leave (with legs these torques leave it at 0.41 s)
    ours, mm, head, theta = _both_swims(model, 0.02)
    assert np.abs(theta[-1]).max() > 0.05  # the joints moved
    assert np.abs(head - ours.head_position).max() <= 1e-8
    assert np.abs(theta - ours.theta).max() <= 1e-8


def test_with_legs_and_inside_the_stops_mujoco_agrees_too():
    """The legged robot (its hinges limited to the stop boxes in the MJCF, eelsim's stops on): torques small
    enough that no joint reaches a stop in 1 s (roll's ±0.089 rad is reached by 1 mN m on 0.0045 kg m²);
    measured 7e-17 m and 8e-16 rad apart (the legs add nothing in joint space: massless, no rotors)."""
    ours, mm, head, theta = _both_swims(eelsim.paper_model(N, fluid=None), 0.0005)
    assert np.all(ours.stop_torques == 0.0) and np.abs(ours.theta).max() > 0.01  # moved, never on a stop
    assert mm.nu == 3 * N and mm.jnt_limited[1:].all()
    assert np.abs(head - ours.head_position).max() <= 1e-8
    assert np.abs(theta - ours.theta).max() <= 1e-8


def test_write_mjcf_is_atomic_and_complete(model, tmp_path):
    path = export.write_mjcf(model, tmp_path / "eel.xml", fluid=True)
    assert path.read_text() == export.to_mjcf(model, fluid=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eel.xml"]  # no temporary left


# --- command line ---------------------------------------------------------------------------

def test_cli_export_writes_a_loadable_mjcf(tmp_path, capsys):
    mj = _mujoco()
    cfg = tmp_path / "small.toml"
    cfg.write_text("[robot]\nn_modules = 3\n[simulation]\ndt = 0.0078125\n")
    out = tmp_path / "eel.xml"
    assert main(["export", str(cfg), "--mjcf", str(out)]) == 0
    assert capsys.readouterr().out == f"wrote MJCF: {out}\n"
    mm = mj.MjModel.from_xml_string(out.read_text())
    assert mm.nbody == 5 and mm.opt.timestep == 0.0078125 and mm.opt.density == 0.0  # no --mujoco-fluid
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eel.xml", "small.toml"]


def test_cli_export_torque_motors(tmp_path, capsys):
    mj = _mujoco()
    out = tmp_path / "eel.xml"
    assert main(["export", "--mjcf", str(out), "--actuators", "torque", "--torque-limit", "1.5"]) == 0
    mm = mj.MjModel.from_xml_string(out.read_text())
    assert mm.nu == 36 and np.all(mm.actuator_ctrlrange == [-1.5, 1.5])
    urdf = tmp_path / "eel.urdf"
    assert main(["export", "--out", str(urdf), "--torque-limit", "1.5"]) == 0
    assert 'effort="1.5"' in urdf.read_text()
    capsys.readouterr()


@pytest.mark.parametrize("argv, start", [
    (["--mjcf", "{o}.xml", "--torque-limit", "1"], "--torque-limit: the torque motors' range, so it needs --actuators"),
    (["--out", "{o}.urdf", "--actuators", "torque"], "--actuators: only for --format mjcf"),
    (["--mjcf", "{o}.xml", "--actuators", "position"], "--position-gain: the position servos"),
    (["--mjcf", "{o}.xml", "--actuators", "torque", "--torque-limit", "-2"], "--torque-limit: expected a finite"),
    (["--mjcf", "{o}.xml", "--position-gain", "3"], "--position-gain: the position servos' stiffness, so it needs"),
])
def test_cli_export_actuator_errors_are_one_line(tmp_path, capsys, argv, start):
    o = str(tmp_path / "o")
    assert main(["export", *[a.replace("{o}", o) for a in argv]]) in (1, 2)
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("eelsim: error: " + start), lines
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, status, start", [
    (["export", "{bad}", "--mjcf", "{out}"], 2, "fluid.C2: expected a finite number ≥ 0 and ≤ 1000, got -1.0"),
    (["export"], 2, "--out: expected the file to write, e.g. --format urdf --out eel.urdf (or --mjcf FILE"),
    (["export", "--mjcf", "{nodir}"], 1, ""),
])
def test_cli_export_errors_are_one_line(tmp_path, capsys, argv, status, start):
    bad = tmp_path / "bad.toml"
    bad.write_text("[fluid]\nC2 = -1.0\n")
    blocker = tmp_path / "file"
    blocker.write_text("")  # a file where a directory is expected
    subst = {"{bad}": str(bad), "{out}": str(tmp_path / "o.xml"), "{nodir}": str(blocker / "o.xml")}
    assert main([subst.get(a, a) for a in argv]) == status
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("eelsim: error: " + start), lines
    assert not (tmp_path / "o.xml").exists()
