"""eelsim.export.to_urdf / write_urdf: the URDF loads in Pinocchio (free-flyer root) and MuJoCo (fixed
base) and their mass matrices equal eelsim.mass_matrix; so does the MJCF's; the joint limits, links
and display cylinders are what the docstring says."""

from __future__ import annotations

import importlib
import math
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import eelsim
from eelsim import export
from eelsim.export import urdf

N = 5  # modules: 3-D coupling through every joint, fast


def _peer(name):
    # skipped only where the peer is absent; CI sets EELSIM_REQUIRE_PEERS=1 so a broken install fails
    if os.environ.get("EELSIM_REQUIRE_PEERS"):
        return importlib.import_module(name)
    return pytest.importorskip(name)


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)))


@pytest.fixture(scope="module")
def model():
    return eelsim.paper_model(N)  # Morison fluid and legs: neither is exported, the legs give the limits


@pytest.fixture(scope="module")
def urdf_path(model, tmp_path_factory):
    return export.write_urdf(model, tmp_path_factory.mktemp("urdf") / "eel.urdf")


def vacuum_mass_matrix(model, theta):
    return eelsim.mass_matrix(model.replace(fluid=None), theta)


def mujoco_full_m(mj, mm, d):
    M = np.zeros((mm.nv, mm.nv))
    if hasattr(d, "qM"):
        mj.mj_fullM(mm, M, d.qM)  # MuJoCo 3
    else:
        mj.mj_fullM(mm, d, M)  # MuJoCo 4
    return M


def test_urdf_in_pinocchio_with_a_free_flyer_has_eelsims_mass_matrix(model, urdf_path, rng):
    # buildModelFromUrdf(…, JointModelFreeFlyer()): v = [v_0; ω_0] in Σ_0 (root link b0 = Σ_0 at O_0) and
    # Θ̇ flattened, so crba is eelsim.mass_matrix in vacuum; measured 4e-16 relative to max|M|
    pin = _peer("pinocchio")
    pm = pin.buildModelFromUrdf(str(urdf_path), pin.JointModelFreeFlyer())
    assert (pm.nq, pm.nv) == (7 + 3 * N, 6 + 3 * N)
    assert [pm.names[i] for i in range(2, 5)] == ["m1_roll", "m1_pitch", "m1_yaw"]
    assert abs(pin.computeTotalMass(pm) - model.total_mass) <= 1e-12 * model.total_mass
    data = pm.createData()
    worst = 0.0
    for _ in range(10):
        th = 1.2 * rng.uniform(-1, 1, (N, 3))
        q, _ = export.pinocchio_state(model, np.zeros(6), th, np.zeros((N, 3)), head_position=rng.normal(size=3),
                                      head_orientation=Rotation.random(random_state=rng).as_quat())
        Mp = pin.crba(pm, data, q)
        worst = max(worst, rel(np.triu(Mp) + np.triu(Mp, 1).T, vacuum_mass_matrix(model, th)))
    print(f"\nMEASURED URDF in Pinocchio vs mass_matrix: {worst:.3g}")
    assert worst <= 1e-10


def test_urdf_in_mujoco_has_eelsims_joint_mass_matrix(model, urdf_path, rng):
    # MuJoCo welds the root link to the world: its 3n × 3n M is eelsim's joint block M[6:, 6:] (the
    # kinetic energy at ν = 0). The massless links are bounded to 1e-14 kg, 1e-14 kg m² (urdf.MUJOCO_BOUND):
    # measured 1.8e-13 relative to max|M|
    mj = _peer("mujoco")
    mm = mj.MjModel.from_xml_path(str(urdf_path))
    assert mm.nv == 3 * N and mm.njnt == 3 * N
    d = mj.MjData(mm)
    worst = 0.0
    for _ in range(10):
        th = 1.2 * rng.uniform(-1, 1, (N, 3))
        d.qpos[:] = th.ravel()
        mj.mj_forward(mm, d)
        worst = max(worst, rel(mujoco_full_m(mj, mm, d), vacuum_mass_matrix(model, th)[6:, 6:]))
    print(f"\nMEASURED URDF in MuJoCo vs mass_matrix joint block: {worst:.3g}")
    assert worst <= 1e-10
    np.testing.assert_array_equal(mm.jnt_range, export.joint_limits(model).reshape(-1, 2))


def test_mujoco_refuses_the_massless_links_without_the_bound(model, tmp_path):
    # why the file carries <mujoco><compiler boundmass boundinertia/></mujoco>: mass 0 is refused
    mj = _peer("mujoco")
    text = export.to_urdf(model)
    line = next(t for t in text.splitlines(keepends=True) if "<mujoco>" in t)
    path = tmp_path / "bare.urdf"
    path.write_text(text.replace(line, ""))
    with pytest.raises(ValueError, match="mass and inertia of moving bodies must be larger than mjMINVAL"):
        mj.MjModel.from_xml_path(str(path))


def test_mjcf_at_identity_head_orientation_has_eelsims_mass_matrix(model, rng):
    # MuJoCo's free-joint linear velocity is in the world frame, which equals Σ_0 at identity head
    # orientation (any position): then M_mj is eelsim.mass_matrix itself; measured 6e-16
    mj = _peer("mujoco")
    mm = mj.MjModel.from_xml_string(export.to_mjcf(model))
    d = mj.MjData(mm)
    worst = 0.0
    for _ in range(10):
        th = 1.2 * rng.uniform(-1, 1, (N, 3))
        d.qpos[:] = np.concatenate([rng.normal(size=3), [1.0, 0, 0, 0], th.ravel()])  # (w, x, y, z)
        mj.mj_forward(mm, d)
        worst = max(worst, rel(mujoco_full_m(mj, mm, d), vacuum_mass_matrix(model, th)))
    print(f"\nMEASURED MJCF in MuJoCo vs mass_matrix: {worst:.3g}")
    assert worst <= 1e-10


def test_urdf_links_joints_inertias_and_cylinders(model):
    root = ET.fromstring(export.to_urdf(model, name="eel"))
    assert root.tag == "robot" and root.get("name") == "eel"
    links = {link.get("name"): link for link in root.findall("link")}
    assert len(links) == 3 * N + 1
    mass, com, inertia = export.body_inertias(model)
    for k in range(N + 1):
        inert = links[f"b{k}"].find("inertial")
        assert float(inert.find("mass").get("value")) == mass[k]  # repr: the exact float64
        np.testing.assert_array_equal([float(x) for x in inert.find("origin").get("xyz").split()], com[k])
        i = {a: float(v) for a, v in inert.find("inertia").attrib.items()}
        np.testing.assert_array_equal([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                                       [i["ixz"], i["iyz"], i["izz"]]], inertia[k])
        cyl = links[f"b{k}"].find("visual/geometry/cylinder")
        assert float(cyl.get("length")) == model.lengths[k]
        assert float(cyl.get("radius")) == math.sqrt(model.semi_y[k] * model.semi_z[k])
        if k:
            for name in ("roll", "pitch"):
                assert len(links[f"m{k}_{name}_link"]) == 0  # mass 0: no <inertial>
    assert root.find("collision") is None and not root.findall(".//collision")
    joints = root.findall("joint")
    assert [j.get("name") for j in joints[:3]] == ["m1_roll", "m1_pitch", "m1_yaw"] and len(joints) == 3 * N
    assert {j.get("type") for j in joints} == {"revolute"}
    assert [j.find("axis").get("xyz") for j in joints[:3]] == ["1 0 0", "0 1 0", "0 0 1"]
    assert [j.find("parent").get("link") for j in joints[3:6]] == ["b1", "m2_roll_link", "m2_pitch_link"]
    assert joints[3].find("origin").get("xyz") == f"{float(model.joint_offsets[1])!r} 0 0"


def test_the_torque_limit_is_every_joints_effort(model):
    joints = ET.fromstring(export.to_urdf(model, torque_limit=[0.5, 1.0, 2.0])).findall("joint")
    assert [float(j.find("limit").get("effort")) for j in joints] == [0.5, 1.0, 2.0] * N
    default = ET.fromstring(export.to_urdf(model)).findall("joint")
    assert {float(j.find("limit").get("effort")) for j in default} == {export.urdf.EFFORT}
    with pytest.raises(ValueError, match="torque_limit: expected a finite number > 0"):
        export.to_urdf(model, torque_limit=0.0)


def test_joint_limits_are_the_modules_stop_box(model):
    # with legs: the box inscribed in each module's workspace (tests/test_stop_box.py); without: wide
    from eelsim.mechanism.workspace import stop_box

    lim = export.joint_limits(model)
    assert lim.shape == (N, 3, 2) and np.all(lim[..., 0] < 0) and np.all(lim[..., 1] > 0)
    np.testing.assert_array_equal(lim, [stop_box(g) for g in model.modules])
    wide = export.joint_limits(model.replace(modules=()))  # no legs: the documented wide range
    np.testing.assert_array_equal(wide[0], [[-math.pi, math.pi], [-math.acos(1e-3), math.acos(1e-3)],
                                            [-math.pi, math.pi]])


def test_write_urdf_is_atomic_and_errors_are_named(model, tmp_path):
    path = export.write_urdf(model, tmp_path / "sub" / "eel.urdf")
    assert path.read_text() == export.to_urdf(model)
    assert sorted(p.name for p in path.parent.iterdir()) == ["eel.urdf"]  # no temporary left
    with pytest.raises(TypeError, match="model: expected an eelsim.EelModel"):
        export.to_urdf("paper")
    with pytest.raises(ValueError, match="name: expected a non-empty string, got ''"):
        export.to_urdf(model, name="")
    assert urdf.MUJOCO_BOUND > 1e-15  # MuJoCo's mjMINVAL: the bound must exceed it
