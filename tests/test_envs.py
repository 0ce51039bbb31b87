"""The Gymnasium environment eelsim.envs.EelSwimEnv ("eelsim/EelSwim-v1"): Gymnasium's own checker in
both action modes, determinism, a CPG swim at the paper's drive, failures and bad actions."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

# skipped only where Gymnasium is absent; CI sets EELSIM_REQUIRE_PEERS=1 so a broken install fails instead
if os.environ.get("EELSIM_REQUIRE_PEERS"):
    import gymnasium
else:
    gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import eelsim.envs  # noqa: E402
from eelsim.control import PD  # noqa: E402
from eelsim.envs import ENV_ID, EelSwimEnv  # noqa: E402

N = 12  # the paper's modules


@pytest.mark.parametrize("mode", ["torques", "cpg", "pd"])
def test_gymnasium_checker_passes(mode):
    env = gymnasium.make(ENV_ID, action=mode, episode_time=2.0)
    n_obs = 10 + 6 * N + (4 * N if mode == "cpg" else 0)
    assert env.observation_space.shape == (n_obs,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == ((4,) if mode == "cpg" else (3 * N,))
    check_env(env.unwrapped)  # any warning of the checker is an error (pytest's filterwarnings)
    # the wrapped env: the only warning is that it is wrapped (pytest.warns re-emits any other one)
    with pytest.warns(UserWarning, match="different from the unwrapped"):
        check_env(env)
    env.close()


def _rollout(env, seed, actions, **options):
    obs, _ = env.reset(seed=seed, options=options or None)
    out, rewards = [obs], []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        assert not terminated and not truncated, info
        out.append(obs)
        rewards.append(reward)
    return np.array(out), np.array(rewards)


def test_zero_action_rollout_is_finite_and_deterministic():
    env = EelSwimEnv()
    zeros = [np.zeros(3 * N, dtype=np.float32)] * 5
    rest, r_rest = _rollout(env, 0, zeros)
    assert np.all(rest == rest[0]) and np.all(r_rest == 0.0)  # from rest, no torque: nothing moves
    assert np.array_equal(rest[0][6:10], [0, 0, 0, 1])  # the head quaternion at rest
    a, ra = _rollout(env, 7, zeros, randomize=True)
    b, rb = _rollout(env, 7, zeros, randomize=True)
    c, _ = _rollout(env, 8, zeros, randomize=True)
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(ra))
    assert np.array_equal(a, b) and np.array_equal(ra, rb)  # same seed, same actions: the same swim
    assert not np.array_equal(a[0], c[0])  # another seed, another perturbation
    assert np.max(np.abs(a[0, 10:10 + 3 * N])) <= 0.02  # Θ perturbed by at most ±0.02 rad
    assert np.array_equal(a[0], a[-1])  # no torque, no spring, still water: the perturbed pose stays at rest
    push = np.zeros((N, 3), dtype=np.float32)
    push[:, 2] = np.linspace(-0.01, 0.01, N)  # free joints: a constant torque winds them up
    d, rd = _rollout(env, 7, [push.ravel()] * 5, randomize=True)
    e, re = _rollout(env, 7, [push.ravel()] * 5, randomize=True)
    assert np.all(np.isfinite(d)) and not np.array_equal(d[0], d[-1])  # now it swims
    assert np.array_equal(d, e) and np.array_equal(rd, re)


def test_torque_action_reward_and_energy():
    env = EelSwimEnv(energy_weight=0.5)
    env.reset(seed=0)
    action = np.zeros((N, 3), dtype=np.float32)
    action[:, 2] = 0.2  # every yaw joint at 1 N m
    obs, reward, terminated, truncated, info = env.step(action.ravel())
    assert not terminated and not truncated and info["time"] == pytest.approx(0.1)
    assert info["energy"] > 0 and reward == pytest.approx(info["forward_speed"] - 0.5 * info["energy"])
    assert np.all(obs[10 + 3 * N:][2::3] != 0)  # the yaw rates respond
    env.reset(seed=0)
    _, _, _, _, twice = env.step(2 * action.ravel())
    assert twice["energy"] > info["energy"]


def test_cpg_at_the_paper_drive_swims_forward():
    env = EelSwimEnv(action="cpg", episode_time=6.0)
    a = env.cpg_action()  # the paper gait's own drive: f = 1/3 Hz, scales 1, no offset
    np.testing.assert_allclose(a, [2 * (1 / 3 - 0.1) / 0.9 - 1, 1 / 3, 0.0, 0.0], atol=1e-7)
    drive, base = env.drive(a), env.base_drive
    assert drive.frequency == pytest.approx(base.frequency) and drive.offset == pytest.approx(0.0, abs=1e-8)
    np.testing.assert_allclose(drive.amplitudes(N), base.amplitudes(N), rtol=1e-6)
    np.testing.assert_allclose(drive.lags(N), base.lags(N), rtol=1e-6)
    obs, _ = env.reset(seed=0)
    rewards, speeds = [], []
    for i in range(1000):  # noqa: B007 (i counts the steps after the loop)
        obs, reward, terminated, truncated, info = env.step(a)
        assert not terminated, info
        rewards.append(reward)
        speeds.append(info["forward_speed"])
        if truncated:
            break
    assert i + 1 == 60 and info["time"] == pytest.approx(6.0)  # truncated at episode_time
    assert np.all(np.isfinite(obs)) and obs in env.observation_space
    assert np.mean(rewards) > 0.02 and np.mean(speeds[-20:]) > 0.1  # [m/s] once the amplitudes have grown
    assert info["head_position"][0] < -0.3  # along −x_w, the initial nose direction


def test_a_failing_swim_terminates_with_the_error():
    env = EelSwimEnv(termination_penalty=7.0, stops=None)  # no joint stops to hold the joints
    env.reset(seed=0)
    for _ in range(40):  # full roll and pitch torques drive the legs out of their workspace
        obs, reward, terminated, truncated, info = env.step(np.ones(3 * N, dtype=np.float32))
        if terminated:
            break
    assert terminated and not truncated and reward == -7.0
    assert info["error"].startswith(("WorkspaceError", "SingularityError", "SimulationDivergedError"))
    assert obs in env.observation_space
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(3 * N, dtype=np.float32))
    env.reset(seed=0)
    env.step(np.zeros(3 * N, dtype=np.float32))  # a reset starts a new episode


@pytest.mark.parametrize("mode, good", [("torques", 3 * N), ("cpg", 4), ("pd", 3 * N)])
def test_bad_actions_raise_a_clear_value_error(mode, good):
    env = EelSwimEnv(action=mode)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=rf"expected an action of shape \({good},\).*got shape \({good - 1},\)"):
        env.step(np.zeros(good - 1))
    with pytest.raises(ValueError, match="expected an action of shape"):
        env.step(np.zeros((1, good)))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(good, np.nan))
    with pytest.raises(ValueError, match="numbers"):
        env.step("fast")


def test_options_are_checked():
    with pytest.raises(ValueError, match="action: expected one of"):
        EelSwimEnv(action="legs")
    with pytest.raises(ValueError, match="control_period: expected a whole number"):
        EelSwimEnv(control_period=0.0123)
    with pytest.raises(ValueError, match="episode_time: expected a whole number"):
        EelSwimEnv(episode_time=1.05)
    with pytest.raises(ValueError, match="render_mode"):
        EelSwimEnv(render_mode="human")
    with pytest.raises(ValueError, match="torque_limit"):
        EelSwimEnv(torque_limit=None)
    with pytest.raises(ValueError, match="unknown options"):
        EelSwimEnv().reset(options={"random": True})
    with pytest.raises(RuntimeError, match="reset"):
        EelSwimEnv().step(np.zeros(3 * N))
    with pytest.raises(ValueError, match="cpg_action"):
        EelSwimEnv(action="cpg").cpg_action(frequency=2.0)


def test_registered_once():
    assert ENV_ID in gymnasium.registry
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # re-registering would warn
        importlib.reload(eelsim.envs)
    assert gymnasium.registry[ENV_ID].entry_point == "eelsim.envs.swim:EelSwimEnv"


def test_eelsim_imports_without_the_envs():
    code = "import sys, eelsim; assert 'eelsim.envs' not in sys.modules and 'gymnasium' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("action, words", [
    (np.array([True] * (3 * N)), ["booleans", "dtype bool"]),
    (np.zeros(3 * N, dtype=complex), ["complex numbers"]),
    (np.array([0.0] * (3 * N), dtype=object), ["Python objects"]),
    ("fast", ["str", "real numbers"]),
    ([[0.0, 1.0], [0.0]], ["Python objects"]),
    (np.r_[np.zeros(3 * N - 1), np.inf], ["finite actions", f"inf at index {3 * N - 1}"]),
    (np.zeros(3 * N + 1), ["shape", f"got shape ({3 * N + 1},)"]),
])
def test_an_action_that_is_not_real_numbers_is_refused_in_one_line(action, words):
    env = EelSwimEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError) as exc:
        env.step(action)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("EelSwimEnv.step: action (action='torques'): ")
    for w in words:
        assert w in msg, (w, msg)
    # integers and float32 are real numbers: accepted, and out-of-range values clipped
    env.step(np.zeros(3 * N, dtype=np.int64))
    env.step(np.full(3 * N, 7.0, dtype=np.float32))
    assert np.all(env.controller.values == env.torque_limit)  # 7 clipped to 1 (× torque_limit)


def test_a_step_after_truncation_is_refused_until_reset():
    env = EelSwimEnv(episode_time=0.2)  # two control periods of 0.1 s
    env.reset(seed=0)
    assert not env.step(np.zeros(3 * N))[3]
    assert env.step(np.zeros(3 * N))[3]  # truncated
    with pytest.raises(RuntimeError, match=r"truncated after 2 steps \(episode_time = 0.2 s\); call reset\(\)"):
        env.step(np.zeros(3 * N))
    env.reset(seed=1)
    assert not env.step(np.zeros(3 * N))[3]


@pytest.mark.parametrize("code", [
    # import eelsim first: Gymnasium is not imported, and learns the id when it is
    "import sys, eelsim; assert 'gymnasium' not in sys.modules; import gymnasium as gym; "
    "e = gym.make('eelsim/EelSwim-v1', action='cpg'); assert type(e.unwrapped).__name__ == 'EelSwimEnv'",
    # Gymnasium first
    "import gymnasium as gym, eelsim; assert type(gym.make('eelsim/EelSwim-v1').unwrapped).__name__ == 'EelSwimEnv'",
    # both, then eelsim.envs too: registered once
    "import eelsim, gymnasium as gym, eelsim.envs; assert [k for k in gym.registry if 'EelSwim' in k] == "
    "['eelsim/EelSwim-v1']; assert not any(type(f).__name__ == '_Hook' for f in __import__('sys').meta_path)",
])
def test_import_eelsim_registers_the_env_without_importing_gymnasium(code):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("limit", [5.0, 1.0, 0.1])
def test_random_actions_end_by_truncation_in_the_compiled_modes(limit):
    """Issue 24's must-show, shortened: random uniform actions, 3 episodes of 5 s. "pd": every episode runs to
    its end at every limit; "torques": at 1 and 0.1 N m (measured 100/100 episodes of 20 s each), not at 5
    (0/100: the joints are pushed through their stops, docs/control.md §5)."""
    for mode in ("pd", "torques"):
        env = EelSwimEnv(action=mode, torque_limit=limit, episode_time=5.0)
        ends = []
        for ep in range(3):
            env.reset(seed=ep)
            rng = np.random.default_rng(ep)
            while True:
                _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 3 * N).astype(np.float32))
                if terminated or truncated:
                    ends.append(bool(truncated and not terminated))
                    break
        assert all(ends) if (mode == "pd" or limit < 5.0) else not any(ends), (mode, limit, ends)


def test_the_pd_mode_maps_the_action_onto_the_stop_box_and_runs_compiled():
    env = EelSwimEnv(action="pd")
    env.reset(seed=0)
    box = eelsim.control.actuators.stops_of(env.model, "box")
    np.testing.assert_array_equal(env.set_points(-np.ones(3 * N)), box.lo)
    np.testing.assert_array_equal(env.set_points(np.ones(3 * N)), box.hi)
    np.testing.assert_allclose(env.set_points(np.zeros(3 * N)), 0.0, atol=1e-15)
    env.step(np.full(3 * N, 0.5, dtype=np.float32))
    ref = env.controller.reference(0.05, None, env.model)
    np.testing.assert_array_equal(ref.theta, env.set_points(np.full(3 * N, 0.5)))
    assert np.all(ref.theta_dot == 0.0)
    with pytest.raises(ValueError, match="'pd' maps the action onto the joint stops, and the model has none"):
        EelSwimEnv(eelsim.paper_model(3, leg_length=None), action="pd")


def test_held_poses_tracked_by_a_pd_compile_and_agree_with_the_python_loop():
    from eelsim.robot.hold import HeldPoses

    model = eelsim.paper_model(4)
    poses = np.random.default_rng(2).uniform(-0.08, 0.08, size=(10, 4, 3))
    ctl = PD(HeldPoses(poses, 0.1))
    fast = eelsim.simulate(model, ctl, 1.0, 5e-3, backend="fast")
    ref = eelsim.simulate(model, ctl, 1.0, 5e-3, backend="reference")
    assert fast.info["loop"] == "compiled" and ref.info["loop"] == "python"
    # measured 5e-17 rad: the set-points switch at the same steps in both loops
    np.testing.assert_allclose(fast.theta, ref.theta, rtol=0, atol=1e-13)
    np.testing.assert_allclose(fast.tracking_error, ref.tracking_error, rtol=0, atol=1e-13)


def test_save_episode_writes_a_results_file_view_and_animate_read(tmp_path):
    from eelsim.io import load_arrays, load_results
    from eelsim.io.outputs import OutputExistsError
    from eelsim.viz.animate import animate
    from eelsim.viz.view import view

    env = EelSwimEnv(action="pd", record_episode=True)
    env.action_space.seed(0)  # the same actions every run
    with pytest.raises(ValueError, match="no step recorded since the last reset"):
        env.save_episode(tmp_path / "ep.npz")
    env.reset(seed=0)
    finals = []
    for _ in range(5):
        env.step(env.action_space.sample())
        finals.append(env._y.copy())
    path = env.save_episode(tmp_path / "ep.npz")
    got = load_results(path)
    np.testing.assert_allclose(got.time, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5], rtol=0, atol=1e-12)
    for k, y in enumerate(finals):  # each action's last sample is the state the next one starts from
        np.testing.assert_array_equal(got.head_position[k + 1], y[:3])
    assert got.stop_torques.shape == (6, N, 3) and got.info["stop_ranges"] is not None
    assert view(path, tmp_path / "ep.html").exists() and animate(load_arrays(path), tmp_path / "ep.gif", frames=4)
    with pytest.raises(OutputExistsError, match="pass replace=True"):
        env.save_episode(path)
    env.reset(seed=1)
    env.step(env.action_space.sample())
    assert len(load_results(env.save_episode(path, replace=True)).time) == 2  # a reset starts a new episode
    with pytest.raises(ValueError, match="this env records no episode; make it with record_episode=True"):
        EelSwimEnv().save_episode(tmp_path / "x.npz")
    with pytest.raises(ValueError, match="expected a file name ending in .npz"):
        env.save_episode(tmp_path / "ep.csv")


def test_rgb_array_frames_are_the_animations_view_of_the_state():
    env = gymnasium.make(ENV_ID, action="pd", render_mode="rgb_array", episode_time=1.0)
    check_env(env.unwrapped)  # the render check included (any warning is an error)
    env.action_space.seed(0)
    env.reset(seed=0)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3 and first.shape[:2] == (448, 800)
    for _ in range(5):
        env.step(env.action_space.sample())
    later = env.render()
    assert later.shape == first.shape and np.mean(later != first) > 0.01  # the body and the time moved
    assert EelSwimEnv().render() is None  # render_mode None: nothing drawn
    with pytest.raises(ValueError, match=r"render_mode: expected None or one of \['rgb_array'\], got 'human'"):
        EelSwimEnv(render_mode="human")
    env.close()


@pytest.mark.parametrize("mode", ["torques", "cpg", "pd"])
def test_normalized_observations_are_the_raw_ones_in_fixed_units(mode):
    raw, scaled = EelSwimEnv(action=mode), gymnasium.make(ENV_ID, action=mode, normalize=True).unwrapped
    check_env(scaled)
    centre, scale = scaled.observation_scales()
    assert np.all(scale > 0) and scale[:3] == pytest.approx(raw.model.total_length)  # body lengths per second
    box = eelsim.control.actuators.stops_of(raw.model, "box")
    np.testing.assert_allclose(scale[10:10 + 3 * N], ((box.hi - box.lo) / 2).ravel(), rtol=1e-15)
    a, b = raw.reset(seed=3, options={"randomize": True})[0], scaled.reset(seed=3, options={"randomize": True})[0]
    rng = np.random.default_rng(0)  # seeded, and mild (±1 N m in "torques"): the episode must not end here
    for _ in range(3):
        action = rng.uniform(-0.2, 0.2, raw.action_space.shape).astype(np.float32)
        a, b = raw.step(action)[0], scaled.step(action)[0]
    np.testing.assert_allclose(b, ((a.astype(float) - centre) / scale).astype(np.float32), rtol=1e-6, atol=1e-6)
    assert np.abs(b[10:10 + 3 * N]).max() < 3.0  # near or inside their boxes: values of order 1
    with pytest.raises(ValueError, match="normalize: expected True or False, got 1"):
        EelSwimEnv(normalize=1)
