"""The swimming eel as a Gymnasium environment (:class:`EelSwimEnv`, id ``"eelsim/EelSwim-v1"``).

An agent drives the torque-driven swim (:func:`eelsim.simulate` with a controller) one control
period at a time; the action is held over the period (zero-order hold) and the run is continued
bit for bit from the previous period's final state (``start_step`` = the steps done).

* ``action="torques"``: the action, 3n numbers in [−1, 1], is the joint torques τ_Θ (n, 3) in units
  of ``torque_limit`` (module k's θ, φ, ψ at 3(k−1) … 3k−1).
* ``action="cpg"``: the action, 4 numbers in [−1, 1], sets the drive of a CPG (Ijspeert's coupled
  oscillators tracked by a PD, :class:`eelsim.control.CPG`) around the gait's own drive
  (:meth:`~eelsim.control.CPG.from_gait`): [frequency in [0.1, 1] Hz, amplitude scale in [0, 1.5],
  phase-lag scale in [0.5, 1.5], turn offset in [−0.1, 0.1] rad], each mapped linearly from [−1, 1].
  :meth:`EelSwimEnv.cpg_action` gives the action of a drive (``cpg_action()``: the gait's own).
* ``action="pd"``: the action, 3n numbers in [−1, 1], is the joint set-points Θ_set (n, 3), mapped linearly
  onto each joint's stop box ([−1, 1] → [lo, hi], :func:`eelsim.control.actuators.stops_of`), held over the
  period (:class:`eelsim.robot.hold.HeldPoses`) and tracked by a PD (gains ``kp``, ``kd``, joint output,
  saturated at ``torque_limit``): what most robot RL uses.

Observation (float32): the head twist [v; ω] in Σ_0 (6), the head quaternion xyzw (4), Θ (3n), Θ̇ (3n);
with ``"cpg"`` also the oscillators' sin φ, cos φ, amplitudes r and amplitude rates ṙ (n each).

Reward per period: the forward speed, the head's displacement along its nose direction −x_0 at the
period's start divided by the period, minus ``energy_weight`` × the energy the actuators spent,
∫ Σ max(τ θ̇, 0) dt (per joint axis; Γ q̇ per motor for a motor-output controller), by the trapezoid
rule over the period's steps. A swim that diverges, or drives a leg out of its workspace or into a
singularity, terminates with reward −``termination_penalty`` and ``info["error"]`` the message; an
episode is truncated after ``episode_time``; after either, a further step raises RuntimeError until
:meth:`~EelSwimEnv.reset`. Actions of any real dtype are accepted and clipped to [−1, 1]; NaN, inf,
booleans, complex numbers, objects, text and a wrong shape are refused in one line naming the env,
the field and what was given. Nothing is random but the perturbation ``reset(options={"randomize": True})`` draws
from ``np_random``: the same seed and actions give the same observations, bit for bit.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..api import simulate
from ..control import CPG, PD, Actuators, CPGDrive, HeldTorques
from ..control.actuators import stops_of
from ..core.rotations import quat_to_matrix
from ..core.validation import real_number
from ..errors import SimulationDivergedError, SingularityError, WorkspaceError
from ..robot.gait import TravellingWave
from ..robot.hold import HeldPoses
from ..robot.paper import paper_model
from ..sim.state import MAX_SPEED, ORIENTATION, POSITION, STATE_SIZE, TWIST, rest_state
from ..sim.torque import MAX_JOINT_RATE

__all__ = ["EelSwimEnv", "ACTIONS", "CPG_LOW", "CPG_HIGH", "CPG_INPUTS"]

ACTIONS = ("torques", "cpg", "pd")
CPG_INPUTS = ("frequency", "amplitude_scale", "phase_lag_scale", "offset")
CPG_LOW = np.array([0.1, 0.0, 0.5, -0.1])  # Hz, ×, ×, rad
CPG_HIGH = np.array([1.0, 1.5, 1.5, 0.1])
FAILURES = (SimulationDivergedError, WorkspaceError, SingularityError)
_ANGLE_BOUND = 1e3  # [rad] Θ's observation bound: no swim winds a joint this far
_AMPLITUDE_BOUND = 10.0  # [rad, rad/s] the oscillators' r and ṙ (the drive's amplitudes are within ±1 rad)


class EelSwimEnv(gym.Env):
    """The eel swimming under an agent's joint torques, joint set-points or CPG drive (see the module docstring).

    Parameters
    ----------
    model : EelModel, optional   default :func:`eelsim.paper_model` (12 modules).
    action : "torques" | "cpg" | "pd"   what the action drives.
    control_period : float       how long an action is held [s]; a whole number of ``dt``.
    dt : float                   the RK4 step [s].
    episode_time : float         the truncation time [s]; a whole number of control periods.
    torque_limit : float         [N m] the actuators' limit; with ``"torques"`` the action's unit too.
                                 With ``"cpg"`` and ``"pd"`` it saturates the PD (None: no limit).
    energy_weight : float        [m/s per J] the weight of the actuators' energy in the reward.
    termination_penalty : float  the reward of a step that ends in a failure is −penalty.
    gait : TravellingWave, optional   the ``"cpg"`` mode's base drive (default the paper's gait).
    kp, kd : the PD gains (``"cpg"``, ``"pd"``).
    stops : the joint stops, as ``Actuators(stops=…)``: "auto" (the default: the stop boxes with legs), None.
    record_episode : bool        keep one full sample per action (and the first), for :meth:`save_episode`.
    normalize : bool             observations scaled by fixed, model-derived scales (:meth:`observation_scales`),
                                 so a policy sees values of order 1; deterministic (no running statistics).
    render_mode : None, or "rgb_array": :meth:`render` returns the current frame of ``eelsim animate``'s view
                                 (the body in 3-D, top and side views, the head's path), (H, W, 3) uint8.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, model=None, *, action: str = "torques", control_period: float = 0.1, dt: float = 5e-3,
                 episode_time: float = 20.0, torque_limit: float | None = 5.0, energy_weight: float = 0.01,
                 termination_penalty: float = 10.0, gait=None, kp=20.0, kd=0.5, render_mode=None,
                 stops="auto", record_episode: bool = False, normalize: bool = False):
        if action not in ACTIONS:
            raise ValueError(f"action: expected one of {list(ACTIONS)}, got {action!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode: expected None or one of {self.metadata['render_modes']}, got "
                             f"{render_mode!r}")
        self.render_mode = render_mode
        self._path = []  # the head's positions at the start and after each step (render's trace)
        self.model = paper_model() if model is None else model
        self.n = n = int(self.model.n_modules)
        self.mode = action
        self.dt = real_number("dt", dt, low=0.0, strict=True, high=1.0, unit="s")
        self.control_period = real_number("control_period", control_period, low=0.0, strict=True, unit="s")
        self.episode_time = real_number("episode_time", episode_time, low=0.0, strict=True, unit="s")
        self.period_steps = _whole("control_period", self.control_period, self.dt, "dt")
        self.max_steps = _whole("episode_time", self.episode_time, self.period_steps * self.dt, "control_period")
        if torque_limit is None and action == "torques":
            raise ValueError("torque_limit: action='torques' needs a limit (the action's unit), got None")
        self.torque_limit = None if torque_limit is None else \
            real_number("torque_limit", torque_limit, low=0.0, strict=True, high=1e6, unit="N m")
        self.energy_weight = real_number("energy_weight", energy_weight, low=0.0)
        self.termination_penalty = real_number("termination_penalty", termination_penalty, low=0.0)
        self.actuators = Actuators(torque_limit=self.torque_limit, stops=stops)
        self._d = 0 if stops_of(self.model, self.actuators.stops) is None else 1  # the state's E_d (sim.torque)
        if action == "torques":  # the agent's joint torques, held over each control period (compiled)
            self.controller = HeldTorques(np.zeros((1, n, 3)), self.period_steps * self.dt)
            self.action_space = spaces.Box(-1.0, 1.0, (3 * n,), dtype=np.float32)
        elif action == "pd":  # set-points on each joint's stop box, tracked by a PD (compiled)
            spec = stops if stops not in (None, "auto") else "box" if self.model.modules else None
            box = None if spec is None else stops_of(self.model, spec)
            if box is None:
                raise ValueError("action: 'pd' maps the action onto the joint stops, and the model has none (no "
                                 "legs): give stops=[[lo, hi]] × 3")
            self.set_low, self.set_high = np.array(box.lo), np.array(box.hi)
            self.kp, self.kd = kp, kd
            self.controller = self._pd(np.zeros((n, 3)))
            self.action_space = spaces.Box(-1.0, 1.0, (3 * n,), dtype=np.float32)
        else:
            self.gait = TravellingWave() if gait is None else gait
            self.controller = CPG.from_gait(self.gait, self.model, kp=kp, kd=kd)
            self.base_drive = self.controller.drive
            self.action_space = spaces.Box(-1.0, 1.0, (len(CPG_INPUTS),), dtype=np.float32)
        high = np.concatenate([np.full(6, MAX_SPEED), np.ones(4), np.full(3 * n, _ANGLE_BOUND),
                               np.full(3 * n, MAX_JOINT_RATE)])
        if action == "cpg":
            high = np.concatenate([high, np.ones(2 * n), np.full(2 * n, _AMPLITUDE_BOUND)])
        if not isinstance(normalize, bool):
            raise ValueError(f"normalize: expected True or False, got {normalize!r}")
        self.normalize = normalize
        self._centre, self._scale = self.observation_scales()
        if normalize:  # the raw bounds in the scaled units, from the centre outwards
            high = np.maximum(np.abs(-high - self._centre), np.abs(high - self._centre)) / self._scale
        self._high = high.astype(np.float32)
        self.observation_space = spaces.Box(-self._high, self._high, dtype=np.float32)
        self._y = None  # the whole simulator state at the current period's start
        self._steps = 0  # control periods done
        self._failed = False  # the episode ended in a failure (step refuses to go on)
        if not isinstance(record_episode, bool):
            raise ValueError(f"record_episode: expected True or False, got {record_episode!r}")
        self.record_episode = record_episode
        self._episode = []  # one-sample SimulationResults: the start, then each step's end (record_episode)

    # -- the action ---------------------------------------------------------------------------

    def _pd(self, poses) -> PD:
        return PD(HeldPoses(poses[None], self.period_steps * self.dt), kp=self.kp, kd=self.kd, output="joint")

    def set_points(self, action) -> np.ndarray:
        """The joint set-points Θ_set (n, 3) [rad] of a ``"pd"`` action (clipped to [−1, 1]): each joint's stop
        box [lo, hi] from −1 to 1."""
        if self.mode != "pd":
            raise ValueError("set_points: only for action='pd'")
        a = self._check_action(action).reshape(self.n, 3)
        return self.set_low + (a + 1.0) / 2.0 * (self.set_high - self.set_low)

    def cpg_action(self, frequency: float | None = None, amplitude_scale: float = 1.0,
                   phase_lag_scale: float = 1.0, offset: float = 0.0) -> np.ndarray:
        """The ``"cpg"`` action (4,) float32 of a drive; ``frequency`` default the gait's (1/3 Hz for the
        paper's); all 1 scales and no offset: the gait's own drive."""
        if self.mode != "cpg":
            raise ValueError("cpg_action: only for action='cpg'")
        f = self.base_drive.frequency if frequency is None else frequency
        x = np.array([f, amplitude_scale, phase_lag_scale, offset], dtype=float)
        if not np.all(np.isfinite(x)) or np.any(x < CPG_LOW - 1e-12) or np.any(x > CPG_HIGH + 1e-12):
            raise ValueError(f"cpg_action: expected {dict(zip(CPG_INPUTS, x.tolist(), strict=True))} within "
                             f"{CPG_LOW.tolist()} … {CPG_HIGH.tolist()}")
        return np.clip(2.0 * (x - CPG_LOW) / (CPG_HIGH - CPG_LOW) - 1.0, -1.0, 1.0).astype(np.float32)

    def drive(self, action) -> CPGDrive:
        """The CPG drive of a ``"cpg"`` action (clipped to [−1, 1])."""
        if self.mode != "cpg":
            raise ValueError("drive: only for action='cpg'")
        a = self._check_action(action)
        f, amp, lag, offset = CPG_LOW + (a + 1.0) / 2.0 * (CPG_HIGH - CPG_LOW)
        n, base = self.n, self.base_drive
        return CPGDrive(f, np.clip(amp * base.amplitudes(n), -1.0, 1.0), lag * base.lags(n), offset)

    def _check_action(self, action) -> np.ndarray:
        """The action as float64, clipped to [−1, 1]; ValueError in one line for anything but real numbers of
        the action's shape (bool, complex, object, text and non-finite values are refused, not cast)."""
        shape, where = self.action_space.shape, f"EelSwimEnv.step: action (action={self.mode!r})"
        try:
            raw = np.asarray(action)
        except (TypeError, ValueError):  # ragged nesting
            raw = np.asarray(action, dtype=object)
        if raw.dtype.kind not in "iuf":
            kind = {"b": "booleans", "c": "complex numbers", "O": "Python objects", "U": "text", "S": "bytes"}
            got = type(action).__name__ if raw.ndim == 0 else f"{kind.get(raw.dtype.kind, raw.dtype.name)}"
            raise ValueError(f"{where}: expected an action of {shape[0]} real numbers in [-1, 1], got {got} "
                             f"(dtype {raw.dtype.name})")
        a = raw.astype(float)
        if a.shape != shape:
            what = {"torques": f"{self.n} modules × 3 joint torques", "pd": f"{self.n} modules × 3 joint set-points",
                    "cpg": ", ".join(CPG_INPUTS)}[self.mode]
            raise ValueError(f"{where}: expected an action of shape {shape} ({what}, in [-1, 1]), got shape "
                             f"{a.shape}")
        if not np.all(np.isfinite(a)):
            bad = np.flatnonzero(~np.isfinite(a))
            raise ValueError(f"{where}: expected finite actions, got {a[bad[0]]} at index {int(bad[0])}"
                             + (f" ({len(bad) - 1} more)" if len(bad) > 1 else ""))
        return np.clip(a, -1.0, 1.0)

    # -- the Gymnasium interface ----------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """From rest at the origin (the CPG at its initial, phase-locked state of zero amplitude).

        ``options``: ``{"randomize": True}`` adds a uniform perturbation of ±``noise`` rad (default
        0.02) to every joint angle, drawn from ``self.np_random``.
        """
        super().reset(seed=seed)
        options = {} if options is None else dict(options)
        unknown = set(options) - {"randomize", "noise"}
        if unknown:
            raise ValueError(f"reset: unknown options {sorted(unknown)}; expected 'randomize', 'noise'")
        n, model = self.n, self.model
        theta, theta_dot, c = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(0)
        if self.mode == "cpg":
            self.controller.drive = self.base_drive
            c = np.asarray(self.controller.initial_controller_state(model, 0.0), dtype=float)
            ref = self.controller.reference(0.0, None, model)
            theta, theta_dot = np.array(ref.theta, dtype=float), np.array(ref.theta_dot, dtype=float)
        elif self.mode == "pd":
            self.controller = self._pd(np.zeros((n, 3)))
        else:
            self.controller = HeldTorques(np.zeros((1, n, 3)), self.period_steps * self.dt)
        if options.get("randomize", False):
            noise = real_number("reset noise", options.get("noise", 0.02), low=0.0, high=0.5, unit="rad")
            theta = theta + self.np_random.uniform(-noise, noise, size=(n, 3))
        self._y = np.concatenate([rest_state(), theta.ravel(), theta_dot.ravel(), c, np.zeros(self._d)])
        self._steps, self._failed, self._episode = 0, False, []
        self._path = [self._y[POSITION].copy()]
        return self._observation(self._y), {"time": 0.0}

    def step(self, action):
        if self._y is None:
            raise RuntimeError("EelSwimEnv.step: call reset() first")
        if self._failed:
            raise RuntimeError("EelSwimEnv.step: the episode terminated (the swim failed); call reset()")
        if self._steps >= self.max_steps:
            raise RuntimeError(f"EelSwimEnv.step: the episode was truncated after {self._steps} steps "
                               f"(episode_time = {self.max_steps * self.period_steps * self.dt:g} s); call reset()")
        a = self._check_action(action)
        if self.mode == "torques":
            self.controller = HeldTorques(a.reshape(1, self.n, 3) * self.torque_limit, self.period_steps * self.dt)
        elif self.mode == "pd":
            self.controller = self._pd(self.set_low + (a.reshape(self.n, 3) + 1.0) / 2.0 * (self.set_high
                                                                                          - self.set_low))
        else:
            self.controller.drive = self.drive(a)
        k, T = self._steps, self.period_steps * self.dt
        self._steps += 1
        truncated = self._steps >= self.max_steps
        try:
            r = simulate(self.model, self.controller, T, self.dt, initial_state=self._y, t0=0.0,
                         start_step=k * self.period_steps, actuators=self.actuators)
        except FAILURES as exc:
            self._failed = True
            when = getattr(exc, "time", None)
            info = {"time": float(self._steps * T if when is None else when), "error": f"{type(exc).__name__}: {exc}"}
            return self._observation(self._y), -self.termination_penalty, True, truncated, info
        if self.record_episode:
            if not self._episode:
                self._episode.append(_sample(r, 0))
            self._episode.append(_sample(r, -1))
        y0, self._y = self._y, r.final_state
        self._path.append(self._y[POSITION].copy())
        nose = -quat_to_matrix(y0[ORIENTATION])[:, 0]
        speed = float((self._y[POSITION] - y0[POSITION]) @ nose) / T
        energy = _energy(r)
        reward = speed - self.energy_weight * energy
        info = {"time": float(r.time[-1]), "forward_speed": speed, "energy": energy,
                "head_position": self._y[POSITION].copy()}
        return self._observation(self._y), reward, False, truncated, info

    def save_episode(self, path, *, replace: bool = False):
        """Write the episode so far (since the last ``reset``; one full sample per action, the first at t = 0)
        as a ``results.npz`` that ``eelsim view`` and ``eelsim animate`` read; atomically, and an existing
        file only with ``replace``. Needs ``record_episode=True``. Returns the path."""
        from pathlib import Path

        from ..io.atomic import write_atomic
        from ..io.npz import write_npz
        from ..io.results import result_arrays
        from ..sim.results import SERIES, SimulationResult

        if not self.record_episode:
            raise ValueError("save_episode: this env records no episode; make it with record_episode=True")
        if not self._episode:
            raise ValueError("save_episode: no step recorded since the last reset")
        path = Path(path)
        if path.suffix != ".npz":
            raise ValueError(f"save_episode: path: expected a file name ending in .npz, got {str(path)!r}")
        if path.exists() and not replace:
            from ..io.outputs import OutputExistsError

            raise OutputExistsError(f"save_episode: {path} exists; pass replace=True to replace it")
        parts = self._episode
        series = {name: None if getattr(parts[0], name) is None else
                  np.concatenate([getattr(p, name) for p in parts]) for name in SERIES}
        last = parts[-1].info
        info = {k: last[k] for k in ("model_fingerprint", "stop_ranges") if last.get(k) is not None}
        result = SimulationResult(**series, info={**info, "dt": float(self.period_steps * self.dt),
                                                   "record_every": 1})
        arrays = result_arrays(result, self.model)
        return write_atomic(path.parent, {path.name: lambda fh: write_npz(fh, arrays)}, replace=replace)[path.name]

    def render(self):
        """With ``render_mode="rgb_array"``: the frame (H, W, 3) uint8 of the current state, drawn as
        ``eelsim animate`` draws a sample (eelsim.viz.animate), with the head's path since the reset; else None."""
        if self.render_mode != "rgb_array":
            return None
        if self._y is None:
            raise RuntimeError("EelSwimEnv.render: call reset() first")
        from ..core.rotations import quat_to_matrix as rot
        from ..dynamics.kinematics import body_poses
        from ..viz.animate import frame_rgb

        n, y = self.n, self._y
        R, p = body_poses(self.model.joint_offsets, y[STATE_SIZE:STATE_SIZE + 3 * n].reshape(n, 3), rot(y[ORIENTATION]),
                          y[POSITION])
        path = np.array(self._path)
        k = len(path)
        th = y[STATE_SIZE:STATE_SIZE + 3 * n].reshape(n, 3)
        d = {"time": np.arange(k) * self.period_steps * self.dt, "head_position": path,  # only sample k − 1 is drawn
             "head_orientation": np.broadcast_to(y[ORIENTATION], (k, 4)), "theta": np.broadcast_to(th, (k, n, 3)),
             "body_positions": np.broadcast_to(p, (k, *p.shape)), "body_rotations": np.broadcast_to(R, (k, *R.shape)),
             **{name: np.asarray(getattr(self.model, name), dtype=float)
                for name in ("lengths", "semi_y", "semi_z", "nose_length")}}
        return frame_rgb(d, k - 1)

    def observation_scales(self):
        """(centre, scale) of every observation value, each (size,): with ``normalize`` the observation is
        (raw − centre) / scale. Fixed, from the model: the head's velocity in body lengths per second (scale
        ΣL [m/s]), its spin in rad/s (1), the quaternion as it is; each joint angle centred on its stop box and
        scaled by its half-width (π/2 without stops), each joint rate by that half-width × 2π rad/s (the box
        crossed at 1 Hz); the CPG's sin φ, cos φ as they are, r in rad (1), ṙ in rad/s (1)."""
        n = self.n
        st = stops_of(self.model, self.actuators.stops)
        centre_th = np.zeros(3 * n) if st is None else ((st.lo + st.hi) / 2).ravel()
        half = np.full(3 * n, np.pi / 2) if st is None else ((st.hi - st.lo) / 2).ravel()
        centre = np.concatenate([np.zeros(10), centre_th, np.zeros(3 * n)])
        scale = np.concatenate([np.full(3, float(self.model.total_length)), np.ones(3), np.ones(4), half,
                                2 * np.pi * half])
        if self.mode == "cpg":
            centre, scale = np.concatenate([centre, np.zeros(4 * n)]), np.concatenate([scale, np.ones(4 * n)])
        return centre, scale

    def _observation(self, y) -> np.ndarray:
        n, s = self.n, STATE_SIZE
        parts = [y[TWIST], y[ORIENTATION], y[s:s + 6 * n]]
        if self.mode == "cpg":
            c = y[s + 6 * n:s + 9 * n]  # the CPG's [φ, r, ṙ]; the joint stops' dissipated energy after it
            phi = c[:n]
            parts += [np.sin(phi), np.cos(phi), c[n:]]
        obs = np.concatenate(parts)
        if self.normalize:
            obs = (obs - self._centre) / self._scale
        return np.clip(obs.astype(np.float32), -self._high, self._high)


def _whole(name, value, unit, unit_name) -> int:
    """``value`` / ``unit`` as a whole number ≥ 1, or a ValueError."""
    k = int(round(value / unit))
    if k < 1 or not math.isclose(k * unit, value, rel_tol=1e-9, abs_tol=1e-12):
        raise ValueError(f"{name}: expected a whole number (≥ 1) of {unit_name} = {unit:g} s, got {value:g} s")
    return k


def _sample(result, i):
    """Sample i of a SimulationResult as a one-sample SimulationResult (its info kept)."""
    from ..sim.results import SERIES, SimulationResult

    j = slice(i, i + 1) if i >= 0 else slice(len(result.time) + i, len(result.time) + i + 1)
    return SimulationResult(**{name: None if getattr(result, name) is None else np.array(getattr(result, name)[j])
                               for name in SERIES}, info=dict(result.info))


def _energy(result) -> float:
    """∫ Σ max(P, 0) dt [J] over the run by the trapezoid rule: P = τ θ̇ per joint axis (the applied
    torques) for a joint-output controller, Γ q̇ per motor for a motor-output one."""
    if result.info.get("control_output") == "motor":
        power = result.motor_power
    else:
        power = result.applied_torques * result.theta_dot
    p = np.maximum(power, 0.0).sum(axis=(1, 2))
    return float(np.sum(np.diff(result.time) * (p[1:] + p[:-1])) / 2.0)
