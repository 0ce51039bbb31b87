"""The same robot in Pinocchio and MuJoCo, for the benchmark only (models from :mod:`eelsim.export`).

Pinocchio: a free-flyer head and, per module, three revolute joints X, Y, Z at O_k (placement
[d_k, 0, 0] in the parent body frame, so Rx(θ)Ry(φ)Rz(ψ) as eq. 1), the body inertia on the Z
joint. Its free-flyer velocity is [v; ω] in the head frame like ours, but its acceleration is
spatial: the classical head acceleration is a + [ω × v; 0].

MuJoCo: the same chain (free joint, three hinges per module) with the same masses and inertias
given by ``<inertial>``, ellipsoid geoms (ℓ/2, a, b) and a position servo per hinge; its fluid
model is MuJoCo's own (ellipsoid, ``fluidshape``), not the paper's Morison strips: only the cost
of a step is comparable. Nothing is compared across MuJoCo's velocity conventions here (the
mapping is tested in tests/test_export.py).
"""

from __future__ import annotations

import numpy as np

from eelsim import export


def pinocchio_model(model):
    """(pin.Model, pin.Data) of ``model``'s rigid part (no fluid), from :func:`eelsim.export.to_pinocchio`."""
    pm = export.to_pinocchio(model)
    return pm, pm.createData()


class PinocchioHead:
    """Head acceleration by crba + rnea (zero head acceleration) + a 6×6 solve of the head block, as a
    user of Pinocchio writes it (its docs: ``pin.crba`` returns the joint-space mass matrix, symmetric
    in Pinocchio ≥ 3, and ``pin.rnea`` the bias forces), and nothing else."""

    def __init__(self, model):
        import pinocchio as pin

        self.pin = pin
        self.model, self.data = pinocchio_model(model)
        self.q = pin.neutral(self.model)
        self.v = np.zeros(self.model.nv)
        self.a = np.zeros(self.model.nv)

    def state(self, head_pose, head_twist, theta, theta_dot, theta_ddot):
        """Pinocchio's (q, v, a) of a state, head acceleration zero; head_pose = [p (3), q xyzw (4)]."""
        q, v, a = self.q.copy(), self.v.copy(), self.a.copy()
        q[:7] = head_pose
        q[7:] = theta.ravel()
        v[:6] = head_twist
        v[6:] = theta_dot.ravel()
        a[6:] = theta_ddot.ravel()
        return q, v, a

    def solve(self, q, v, a):
        """Spatial head acceleration [d/dt v; ω̇] (components in Σ_0) from crba + rnea + the 6×6 solve."""
        M = self.pin.crba(self.model, self.data, q)
        b = self.pin.rnea(self.model, self.data, q, v, a)
        return np.linalg.solve(M[:6, :6], -b[:6])

    def spatial(self, head_pose, head_twist, theta, theta_dot, theta_ddot):
        """:meth:`solve` of :meth:`state`, filled in place (what a simulation loop does each stage)."""
        q, v, a = self.q, self.v, self.a
        q[:7] = head_pose
        q[7:] = theta.ravel()
        v[:6] = head_twist
        v[6:] = theta_dot.ravel()
        a[6:] = theta_ddot.ravel()
        return self.solve(q, v, a)

    def classical(self, head_pose, head_twist, theta, theta_dot, theta_ddot):
        """Classical head acceleration, comparable with eelsim's."""
        acc = self.spatial(head_pose, head_twist, theta, theta_dot, theta_ddot)
        return export.classical_head_acceleration(acc, head_twist)


def travelling_wave_numpy(model, A=0.2, alpha=0.8, lam=1.5, T=3.0, tf=4.0):
    """Θ, Θ̇, Θ̈ (n, 3) of the paper's yaw wave as a numpy function of t (what a user writes)."""
    X = model.joint_positions
    amp = A * np.exp(alpha * X)
    om = 2 * np.pi / T
    n = model.n_modules
    th, thd, thdd = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))

    def motion(t):
        if t >= tf:
            f, fd, fdd = 1.0, 0.0, 0.0
        else:
            u = t / tf
            f, fd = u**3 * (10 - 15 * u + 6 * u**2), 30 * u**2 * (1 - u) ** 2 / tf
            fdd = 60 * u * (1 - 3 * u + 2 * u**2) / tf**2
        arg = 2 * np.pi * (X / lam - t / T)
        S, C = np.sin(arg), np.cos(arg)
        q = f * amp * S
        qd = amp * (fd * S - f * om * C)
        qdd = amp * (fdd * S - 2 * fd * om * C - f * om**2 * S)
        th[:, 2], thd[:, 2], thdd[:, 2] = np.diff(q), np.diff(qd), np.diff(qdd)
        return th, thd, thdd

    return motion


def pinocchio_swim(model, duration, dt):
    """RK4 swim in vacuum from a Python loop around Pinocchio; returns the final state (13,)."""
    head = PinocchioHead(model)
    motion = travelling_wave_numpy(model)
    y = np.zeros(13)
    y[6] = 1.0

    def rate(t, y):
        th, thd, thdd = motion(t)
        acc = head.spatial(y[:7], y[7:13], th, thd, thdd)
        x, yy, z, s = y[3:7]
        a, b, c = y[10:13]
        R = np.array([[1 - 2 * (yy * yy + z * z), 2 * (x * yy - z * s), 2 * (x * z + yy * s)],
                      [2 * (x * yy + z * s), 1 - 2 * (x * x + z * z), 2 * (yy * z - x * s)],
                      [2 * (x * z - yy * s), 2 * (yy * z + x * s), 1 - 2 * (x * x + yy * yy)]])
        dy = np.empty(13)
        dy[:3] = R @ y[7:10]
        dy[3:7] = 0.5 * np.array([s * a + yy * c - z * b, s * b + z * a - x * c, s * c + x * b - yy * a,
                                  -x * a - yy * b - z * c])
        dy[7:13] = acc  # spatial acceleration = rate of the Σ_0 components
        return dy

    for i in range(int(round(duration / dt))):
        t = i * dt
        k1 = rate(t, y)
        k2 = rate(t + dt / 2, y + dt / 2 * k1)
        k3 = rate(t + dt / 2, y + dt / 2 * k2)
        k4 = rate(t + dt, y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        y[3:7] /= np.linalg.norm(y[3:7])
    return y


def mujoco_xml(model, fluid: bool, integrator: str = "RK4", dt: float = 1e-3) -> str:
    """MJCF of the chain (:func:`eelsim.export.to_mjcf`) with a position servo (kp = 200) on every hinge."""
    return export.to_mjcf(model, fluid=fluid, timestep=dt, integrator=integrator, position_gain=200.0)
