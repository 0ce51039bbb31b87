"""The figures of planar and 3-D swims: which files, what each axis holds (heat maps of module × time,
no empty panel, legends off the data), the head's attitude angles and the body surface's poses."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import AxesImage
from scipy.spatial.transform import Rotation

import eelsim
from eelsim import io as eio
from eelsim.viz import figures as F
from eelsim.viz.plots import FIGURES, save_figures

N_MODULES = 6  # ≥ HEATMAP_MODULES: per-module series are heat maps


def _swim(pitch: bool):
    model = eelsim.paper_model(N_MODULES)
    yaw = eelsim.TravellingWave(ramp_time=0.1)
    gait = eelsim.GaitSum((yaw, eelsim.TravellingWave(amplitude=0.05, ramp_time=0.1, axis="pitch"))) if pitch else yaw
    result = eelsim.simulate(model, gait, 0.5, 0.01)
    return eio.result_arrays(result, model)


@pytest.fixture(scope="module")
def planar():
    return _swim(pitch=False)


@pytest.fixture(scope="module")
def spatial():
    return _swim(pitch=True)


def test_head_attitude_is_scipys_zyx_euler(rng):
    # R_w0 = Rz(yaw) Ry(pitch) Rx(roll) is scipy's intrinsic "ZYX" (yaw, pitch, roll); independent code
    q = Rotation.random(200, random_state=7).as_quat()  # scalar-last, like eelsim
    rpy = F.head_attitude(q)
    ypr = Rotation.from_quat(q).as_euler("ZYX")
    wrapped = np.angle(np.exp(1j * (rpy - ypr[:, ::-1])))  # roll and yaw are unwrapped: compare mod 2π
    assert np.max(np.abs(wrapped)) < 1e-12  # rounding of atan2/asin on unit quaternions
    one = Rotation.from_euler("ZYX", [0.3, -0.2, 0.1]).as_quat()
    np.testing.assert_allclose(F.head_attitude(one[None])[0], [0.1, -0.2, 0.3], atol=1e-14)


def test_roll_is_unwrapped_through_a_roll_over():
    roll = np.linspace(0.0, 4.0, 50)  # past π: a continuous roll-over, no jump at ±180°
    q = Rotation.from_euler("ZYX", np.column_stack([0 * roll, 0 * roll, roll])).as_quat()
    np.testing.assert_allclose(F.head_attitude(q)[:, 0], roll, atol=1e-12)


def test_3d_runs_are_told_from_planar_ones(planar, spatial):
    assert not F.is_3d(planar)  # the yaw wave keeps z = 0, roll = pitch = 0 exactly
    assert np.all(planar["head_position"][:, 2] == 0.0)
    assert F.is_3d(spatial) and np.max(np.abs(spatial["head_position"][:, 2])) > 1e-6


@pytest.mark.parametrize("kind", ["planar", "spatial"])
def test_save_figures_writes_the_figures_of_the_run(kind, request, tmp_path):
    d = request.getfixturevalue(kind)
    paths = save_figures(d, tmp_path, snapshots=3, dpi=40)
    names = sorted(p.name for p in paths)
    expected = {"head_trajectory.png", "head_velocity.png", "joint_angles.png", "joint_moments.png",
                "motor_torques.png", "motor_power.png", "snapshots.png"} | ({"head_attitude.png"} if kind == "spatial"
                                                                           else set())
    assert set(names) == expected and set(names) <= set(FIGURES)
    assert sorted(p.name for p in tmp_path.iterdir()) == names
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)


def _draws(ax) -> bool:
    """An axis shows something: data (lines, images, meshes) or, switched off, a text saying why."""
    if ax.get_lines() or ax.get_images() or ax.collections:
        return True
    return not ax.axison and bool(ax.texts)


def _colorbar(ax) -> bool:
    return hasattr(ax, "_colorbar")


def _figures(d):
    out = {}
    for name, (draw, needs) in FIGURES.items():
        if all(d.get(k) is not None for k in needs):
            out[name] = draw(d, 3) if name == "snapshots.png" else draw(d)
    return out


@pytest.mark.parametrize("kind", ["planar", "spatial"])
def test_no_axis_is_empty_and_no_legend_covers_data(kind, request):
    d = request.getfixturevalue(kind)
    for name, fig in _figures(d).items():
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        for ax in fig.get_axes():
            if _colorbar(ax):
                continue
            assert _draws(ax), f"{name}: empty axis {ax.get_title()!r}"
            legend = ax.get_legend()
            if legend is None:
                continue
            box = legend.get_window_extent(renderer)
            if not ax.get_window_extent(renderer).overlaps(box):
                continue  # placed outside the axes
            for line in ax.get_lines():
                xy = ax.transData.transform(np.asarray(line.get_xydata(), dtype=float))
                inside = (xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1)
                assert not inside.any(), f"{name}: the legend covers {line.get_label()!r}"


def test_3d_figures_add_a_side_view_and_the_attitude(spatial):
    top, side = F.trajectory_figure(spatial).get_axes()
    assert (top.get_xlabel(), top.get_ylabel()) == ("x_w [m]", "y_w [m]")
    assert (side.get_xlabel(), side.get_ylabel()) == ("x_w [m]", "z_w [m]")
    np.testing.assert_array_equal(side.get_lines()[0].get_ydata(), spatial["head_position"][:, 2])
    axes = F.attitude_figure(spatial).get_axes()
    rpy = np.degrees(F.head_attitude(spatial["head_orientation"]))
    assert [ax.get_ylabel() for ax in axes] == ["roll [deg]", "pitch [deg]", "yaw [deg]"]
    for c, ax in enumerate(axes):
        np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), rpy[:, c])
    assert len(F.snapshot_figure(spatial, 3).get_axes()) == 2  # top and side
    assert len(F.trajectory_figure({**spatial, "head_position": spatial["head_position"] * [1, 1, 0],
                                    "head_orientation": np.tile([0, 0, 0, 1.0], (len(spatial["time"]), 1))}
                                   ).get_axes()) == 1  # planar: the top view alone


def test_module_series_are_heat_maps_of_module_by_time(spatial):
    t, theta = spatial["time"], spatial["theta"]
    axes = [ax for ax in F.joint_angle_figure(spatial).get_axes() if not _colorbar(ax)]
    assert [ax.get_images()[0].get_array().shape for ax in axes] == [(N_MODULES, t.size)] * 2  # pitch, yaw
    np.testing.assert_array_equal(axes[1].get_images()[0].get_array(), theta[:, :, 2].T)
    assert "roll θ" in axes[0].get_title()  # the roll is identically 0 and said so
    im, = [a for a in F.motor_torque_figure(spatial).get_axes() if not _colorbar(a)][1].get_images()
    assert isinstance(im, AxesImage) and im.get_array().shape == (N_MODULES, t.size)
    np.testing.assert_array_equal(im.get_array(), spatial["motor_torques"][:, :, 1].T)
    lo, hi = im.get_clim()
    assert lo == -hi == -np.max(np.abs(spatial["motor_torques"][:, :, 1]))  # signed: centred on 0
    top = F.motor_power_figure(spatial).get_axes()[0]
    np.testing.assert_allclose(top.get_images()[0].get_array(), spatial["motor_power"].sum(-1).T, rtol=1e-15)


def test_a_motor_that_never_moves_gets_no_panel(spatial):
    g = spatial["motor_torques"].copy()
    g[:, :, 2] = 0.0
    fig = F.motor_torque_figure({**spatial, "motor_torques": g})
    panels = [ax for ax in fig.get_axes() if not _colorbar(ax)]
    assert [ax.get_title() for ax in panels] == ["motor 1 (crank, leg 1)", "motor 2 (crank, leg 2)"]
    assert "identically 0, not drawn: motor 3 (roll shaft)" in fig.get_suptitle()
    g[:, :, 2] = 1e-31 * np.sin(np.arange(g.shape[0]))[:, None]  # a planar swim's roll motor: rounding
    fig = F.motor_torque_figure({**spatial, "motor_torques": g})
    assert len([ax for ax in fig.get_axes() if not _colorbar(ax)]) == 2
    assert "within 1e-12 of the largest (rounding), not drawn: motor 3 (roll shaft)" in fig.get_suptitle()
    fig = F.motor_torque_figure({**spatial, "motor_torques": 0 * g})
    ax, = fig.get_axes()
    assert not ax.axison and "identically 0" in ax.texts[0].get_text()


def test_few_modules_stay_lines():
    model = eelsim.paper_model(3)
    d = eio.result_arrays(eelsim.simulate(model, eelsim.TravellingWave(ramp_time=0.05), 0.1, 0.01), model)
    ax, = F.joint_angle_figure(d).get_axes()
    assert not ax.get_images() and len(ax.get_lines()) == 3


def test_body_mesh_follows_the_recorded_kinematics(spatial):
    # the mesh places the bodies from the head pose and Θ through the kinematics (eq. 1–2); the
    # simulation recorded the same poses: equal to rounding (1e-13 m over a 1 m body)
    mesh = F.body_mesh(spatial, around=12)
    for i in (0, len(spatial["time"]) // 2, len(spatial["time"]) - 1):
        R, p = mesh.poses(i)
        np.testing.assert_allclose(p, spatial["body_positions"][i], atol=1e-13)
        np.testing.assert_allclose(R, spatial["body_rotations"][i], atol=1e-13)
        v = mesh.vertices(i)
        # every vertex lies on its body's section: in Σ_k, (y/a)² + (z/b)² = r(s)² ≤ 1 and 0 ≤ s ≤ ℓ_k
        k = mesh.body
        loc = np.einsum("vji,vj->vi", R[k], v - p[k])
        assert np.all(loc[:, 0] >= -1e-12) and np.all(loc[:, 0] <= spatial["lengths"][k] + 1e-12)
        e = (loc[:, 1] / spatial["semi_y"][k]) ** 2 + (loc[:, 2] / spatial["semi_z"][k]) ** 2
        assert np.all(e <= 1 + 1e-12)
        far = loc[:, 0] > spatial["nose_length"] + 1e-9  # beyond the nose cap the section is full, r = 1
        assert np.allclose(e[far & (e > 1e-6)], 1.0, atol=1e-12)
    assert mesh.quads.shape[1] == 4 and mesh.quads.max() < len(mesh.local)
    assert set(np.unique(mesh.face_body)) == set(range(N_MODULES + 1))


def test_body_mesh_needs_the_model_arrays(spatial):
    with pytest.raises(ValueError, match="the results lack lengths"):
        F.body_mesh({k: v for k, v in spatial.items() if k != "lengths"})
