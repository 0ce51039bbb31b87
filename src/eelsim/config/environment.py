"""The ``[environment]`` section: gravity, buoyancy and ballast (docs/model.md §21).

``gravity = 0`` (the default) is the paper's model: no gravity, no buoyancy, a neutrally buoyant
robot. With ``gravity > 0`` each body weighs robot.density × V_k g and the fluid lifts it by
fluid.density × V_k g; the ballast, a point mass in the section through each chosen body's centre
of buoyancy, is inside the body (its mass is part of robot.density × V_k, the rest of the body is
lighter), so robot.density = fluid.density keeps every body neutrally buoyant.
"""

from __future__ import annotations

from ..core import limits as lim
from ..errors import ConfigError
from ..robot.model import MAX_BALLAST, MAX_GRAVITY
from .values import Key

__all__ = ["ENVIRONMENT", "check_environment", "ballast_arguments"]

_OFFSET = dict(low=-lim.MAX_LENGTH, high=lim.MAX_LENGTH, why=lim.REASONS["length"])

ENVIRONMENT: dict[str, Key] = {
    "gravity": Key("number", 0.0, "g along −z_w (0: no gravity and no buoyancy, the paper's model)", "m/s²", low=0.0,
                   high=MAX_GRAVITY, why="10³ m/s² is 100 times the Earth's gravity and 40 times Jupiter's",
                   source="paper: section VI has no gravity (its robot is neutrally buoyant, with coincident centres)"),
    "ballast_mass": Key("number", 0.0, "m_b, a point mass inside each of ballast_bodies (part of the body's mass "
                        "robot.density × V_k)", "kg", low=0.0, high=MAX_BALLAST,
                        why="10⁶ kg is a thousand tonnes, no eel robot's ballast",
                        source="assumed: no ballast (the paper's centres of mass and buoyancy coincide)"),
    "ballast_y": Key("number", 0.0, "y_k of the ballast in the section through the body's centre of buoyancy",
                     "m", source="assumed: on the centroid line", **_OFFSET),
    "ballast_z": Key("number", 0.0, "z_k of the ballast in that section (< 0: centre of mass below the centre of "
                     "buoyancy, a roll-restoring moment)", "m", source="assumed: on the centroid line", **_OFFSET),
    "ballast_bodies": Key("integers", lambda cfg: list(range(cfg["robot"]["n_modules"] + 1)),
                          "the bodies that carry a ballast (0 = the head); default every body"),
}


def check_environment(cfg):
    """The ballast's bodies exist and are distinct."""
    e, nb = cfg["environment"], cfg["robot"]["n_modules"] + 1
    ks = e["ballast_bodies"]
    for i, k in enumerate(ks):
        if not 0 <= k < nb:
            raise ConfigError(f"environment.ballast_bodies[{i}]: expected a body index 0 … {nb - 1} (robot.n_modules "
                              f"+ 1 = {nb} bodies), got {k!r}", key=f"environment.ballast_bodies[{i}]", value=k)
    if len(set(ks)) != len(ks):
        raise ConfigError(f"environment.ballast_bodies: expected distinct body indices, got {ks}",
                          key="environment.ballast_bodies", value=ks)


def ballast_arguments(cfg) -> dict:
    """Keyword arguments of :func:`eelsim.robot.model.build_model` for gravity and the ballast, and the
    body density they imply: ρ_b,k = robot.density − m_b / V_k on the ballasted bodies."""
    import numpy as np

    from ..robot.bodies import Ballast, body_segments, mass_properties

    e, r = cfg["environment"], cfg["robot"]
    nb = r["n_modules"] + 1
    rho = np.full(nb, float(r["density"]))
    if e["ballast_mass"] == 0.0 or not e["ballast_bodies"]:
        return dict(gravity=e["gravity"], ballast=(), density=r["density"])
    lengths = np.broadcast_to(np.asarray(r["length"], dtype=float), (nb,))
    a, b = (np.broadcast_to(np.asarray(r[k], dtype=float), (nb,)) for k in ("semi_y", "semi_z"))
    V = mass_properties(body_segments(lengths, r["nose_length"]), a, b, np.ones(nb))[0]
    ballast = tuple(Ballast(k, e["ballast_mass"], (e["ballast_y"], e["ballast_z"])) for k in e["ballast_bodies"])
    for bl in ballast:
        rho[bl.body] -= bl.mass / V[bl.body]
        if rho[bl.body] <= 0:
            raise ConfigError(f"environment.ballast_mass: expected less than body {bl.body}'s mass robot.density × V = "
                              f"{r['density'] * V[bl.body]:.6g} kg (the ballast is inside the body), got "
                              f"{e['ballast_mass']!r}", key="environment.ballast_mass", value=e["ballast_mass"])
    return dict(gravity=e["gravity"], ballast=ballast, density=rho)
