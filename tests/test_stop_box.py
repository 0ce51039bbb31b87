"""The joints' stop box (eelsim.mechanism.workspace.stop_box): inscribed in the legs' workspace, tight,
holding the paper's gait, cached; and the exports that carry it (MJCF hinge ranges, URDF limits).

What "the largest box" costs here: the workspace is far from a box (its yaw range shrinks fast with
pitch), so the box of largest volume would stop the paper's gait; the stop box keeps the yaw, the
swimming axis, and gives roll and pitch what remains (docs/model.md §9).
"""

from __future__ import annotations

import importlib
import os

import numpy as np
import pytest

import eelsim
from eelsim import export
from eelsim.mechanism import workspace as W
from eelsim.mechanism.geometry import SINGULAR_TOL, geometry_arrays
from eelsim.mechanism.legs import feasibility


@pytest.fixture(scope="module")
def module():
    return eelsim.paper_model().modules[0]


def _feasible(geometry, poses):
    g = geometry_arrays([geometry], 1)
    return feasibility(g, np.asarray(poses)[:, None, :])[:, 0] >= SINGULAR_TOL


def test_every_pose_in_the_box_is_reachable_and_regular(module, rng):
    box = W.stop_box(module)
    poses = box[:, 0] + rng.uniform(size=(200_000, 3)) * (box[:, 1] - box[:, 0])
    corners = np.array(np.meshgrid(*box, indexing="ij")).reshape(3, -1).T
    assert _feasible(module, poses).all() and _feasible(module, corners).all()


def test_the_box_holds_the_paper_numbers_and_is_tight(module):
    box = W.stop_box(module)
    np.testing.assert_allclose(box[:, 1], [0.0892, 0.0966, 0.8], atol=5e-4)  # the numbers docs/model.md §9.4 gives
    np.testing.assert_array_equal(box[:, 0], -box[:, 1])
    # the margin is there: the box grown by STOP_MARGIN on every axis is inside the workspace, and tight (1 % more
    # roll and pitch of the grown box, its yaw kept, leaves it somewhere)
    u = np.linspace(-1, 1, 25)
    grid = np.array(np.meshgrid(u, u, u, indexing="ij")).reshape(3, -1).T
    grown = box[:, 1] + W.STOP_MARGIN
    assert _feasible(module, grid * grown).all()
    assert not _feasible(module, grid * (grown * [1.01, 1.01, 1.0])).all()
    # the trade-off: a box of larger volume is inscribed too, but it would stop the paper's yaw at 0.35 rad
    cube = np.array([0.288, 0.306, 0.35])
    assert _feasible(module, grid * cube).all() and np.prod(cube) > np.prod(box[:, 1])


def test_the_paper_gait_stays_inside_the_box():
    model, gait = eelsim.paper_model(), eelsim.TravellingWave()
    th = np.array([gait.evaluate(t, model).theta for t in np.arange(0.0, 20.0, 0.01)])
    box = W.stop_box(model.modules[0])
    peak = np.abs(th).max(axis=(0, 1))
    assert np.all(peak <= 0.85 * box[:, 1]), peak  # 0.664 rad of yaw at the tail against 0.8


def test_one_computation_per_geometry(module):
    W._BOXES.clear()
    model = eelsim.paper_model()
    boxes = [W.stop_box(g) for g in model.modules]
    assert len(W._BOXES) == 1 and all(np.array_equal(b, boxes[0]) for b in boxes)
    boxes[0][0, 0] = 99.0  # a copy: the cache is not the caller's to change
    assert W.stop_box(module)[0, 0] != 99.0


def test_a_yaw_stop_beyond_the_reach_falls_back_to_ninety_percent_of_it(module, monkeypatch):
    monkeypatch.setattr(W, "YAW_STOP", 2.0)  # more than the module's planar yaw reach (1.5698 rad)
    monkeypatch.setattr(W, "_BOXES", {})
    reach = W.workspace_margin([module, module], [[0, 0, 1.0], [0, 0, -1.0]], s_max=np.pi).min()
    box = W.stop_box(module)
    assert box[2, 1] == pytest.approx(0.9 * reach - W.STOP_MARGIN) and reach == pytest.approx(1.5698, abs=1e-4)
    assert _feasible(module, np.array(np.meshgrid(*box, indexing="ij")).reshape(3, -1).T).all()
    assert box[0, 1] < 0.05  # near the planar reach, roll and pitch have almost no room left


def _peer(name):
    if os.environ.get("EELSIM_REQUIRE_PEERS"):
        return importlib.import_module(name)
    return pytest.importorskip(name)


def test_the_torque_mjcf_limits_every_hinge_to_the_box():
    mj = _peer("mujoco")
    model = eelsim.paper_model(4, fluid=None)
    mm = mj.MjModel.from_xml_string(export.to_mjcf(model, actuators="torque", torque_limit=2.0))
    assert mm.nu == 12 and np.all(mm.jnt_limited[1:] == 1) and mm.jnt_limited[0] == 0  # the free joint is not
    np.testing.assert_array_equal(mm.jnt_range[1:], export.joint_limits(model).reshape(-1, 2))
    np.testing.assert_array_equal(mm.actuator_ctrlrange, np.tile([-2.0, 2.0], (12, 1)))
    plain = mj.MjModel.from_xml_string(export.to_mjcf(model))  # no actuators: hinges free, as before
    assert np.all(plain.jnt_limited == 0)
