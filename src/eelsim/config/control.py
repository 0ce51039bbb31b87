"""The ``[control]`` section: a torque-driven swim's controller, actuator limits and passive modules
(docs/control.md §8). ``type = "none"`` (the default) keeps the paper's prescribed motion.

The defaults are read from the controllers' own signatures (:mod:`eelsim.control`), never repeated.
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from ..control import CPG, PD, Actuators, ComputedTorque, Heading, Passive, TurnBias
from ..control.actuators import stop_boxes
from ..errors import ConfigError
from .values import Key

__all__ = ["CONTROL", "check_control", "controller_from_config", "TYPES"]

TYPES = ("none", "pd", "computed_torque", "cpg")
_CLASSES = {"pd": PD, "computed_torque": ComputedTorque, "cpg": CPG}


def _arg(cls, name):
    return inspect.signature(cls.__init__).parameters[name].default


def _gain(name):
    def default(cfg):
        kind = cfg["control"]["type"]
        return float(_arg(_CLASSES.get(kind, PD), name))
    return default


_TORQUE = dict(low=0.0, high=1e6, why="no motor of a 2 m robot gives a million N m")
_GAIN = dict(low=0.0, high=1e9, why="beyond it the explicit RK4 diverges at any time step")
_BIAS = "a yaw bias beyond 1 rad drives the default legs out of their workspace at once"
_STEER = "a steering gain beyond 10³ saturates the turn offset at any heading error"

CONTROL: dict[str, Key] = {
    "type": Key("string", "none", "driver: none (the prescribed gait, the paper's problem), pd (joint PD tracking "
                "the gait), computed_torque (inverse-dynamics feedforward + PD) or cpg (coupled oscillators locked "
                "to the gait, tracked by PD)", choices=TYPES,
                source="assumed: the paper prescribes the motion; a controller makes the swim torque-driven"),
    "output": Key("string", "auto", "what the controller commands: joint (τ_Θ on the joints) or motor (Γ through the "
                  "legs, with rotor inertia and friction); auto: motor when the legs are modelled",
                  choices=("auto", "joint", "motor"), source="assumed: the motors drive the legs"),
    "kp": Key("motors", _gain("kp"), "K_p: a number, [θ, φ, ψ] per axis, or one 3-vector per module (pd, cpg: "
              "N m/rad; computed_torque: 1/s²); default pd/cpg 20, computed_torque 100", **_GAIN),
    "kd": Key("motors", _gain("kd"), "K_d (pd, cpg: N m s/rad; computed_torque: 1/s), as kp; default pd/cpg 0.5, "
              "computed_torque 20", **_GAIN),
    "turn_offset": Key("number", 0.0, "δ, yaw bias added to every module's reference, ramped with the gait's ramp "
                       "(cpg: the drive's offset); > 0 turns clockwise seen from +z", "rad", low=-1.0, high=1.0,
                       why=_BIAS, source="assumed: no turn"),
    "coupling": Key("number", float(_arg(CPG, "coupling")), "cpg: w, coupling weight towards the phase lags",
                    "rad/s", low=0.0, high=1e4, why="beyond it the phase dynamics are too stiff for any time step",
                    source="assumed: locks the chain in ≈1 s"),
    "convergence": Key("number", float(_arg(CPG, "convergence")), "cpg: a, amplitude convergence rate", "1/s",
                       low=0.0, strict=True, high=1e3, why="beyond it the amplitude dynamics are too stiff for any "
                       "time step", source="assumed: 91 % of the amplitude at 2 s, 98 % at 2.9 s"),
    "steer": Key("string", "none", "steering: none, heading (hold control.heading) or waypoint (reach "
                 "control.waypoint), by a PID on the mean heading acting on the turn offset",
                 choices=("none", "heading", "waypoint"), source="assumed: no steering"),
    "heading": Key("number", math.pi, "target heading of the nose in x_w–y_w, from +x_w (the robot starts at π)",
                   "rad", low=-10.0, high=10.0, why="a heading is an angle: ±10 rad covers every direction",
                   source="assumed: straight on"),
    "waypoint": Key("numbers", [0.0, 0.0], "target point [x, y] in the x_w–y_w plane", "m", low=-1e6, high=1e6,
                    why="a thousand kilometres is beyond any swim", source="assumed: the origin"),
    "heading_kp": Key("number", float(_arg(Heading, "kp")), "steering PID K_p", "rad/rad", low=0.0, high=1e3,
                      why=_STEER, source="assumed: settles a 45° step in 7 s (docs/control.md §4)"),
    "heading_ki": Key("number", float(_arg(Heading, "ki")), "steering PID K_i", "1/s", low=0.0, high=1e3,
                      why=_STEER, source="assumed: none; 0.02 slowed the 45° step to 11–24 s"),
    "heading_kd": Key("number", float(_arg(Heading, "kd")), "steering PID K_d", "s", low=0.0, high=1e3,
                      why=_STEER, source="assumed: none; the residual gait oscillation makes it swing δ"),
    "max_offset": Key("number", float(_arg(Heading, "max_offset")), "steering: |δ| limit", "rad", low=0.0, high=1.0,
                      why=_BIAS, source="assumed: keeps the default gait in the legs' workspace"),
    "torque_limit": Key("numbers", 0.0, "|Γ| limit of each motor (τ_Θ of each joint with output = joint): a number or "
                        "[motor 1, motor 2, motor 3]; 0: none", "N m", **_TORQUE, source="assumed: no limit"),
    "speed_limit": Key("numbers", 0.0, "no-load speed of each motor (Θ̇ with output = joint), the DC envelope's "
                       "zero-torque speed: a number or 3 values; 0: none", "rad/s", low=0.0, high=1e6,
                       why="no motor spins a million rad/s", source="assumed: no limit"),
    "passive": Key("table", {}, "passive modules: unpowered motors and a spring–damper on Θ", schema={
        "modules": Key("integers", [], "module numbers (1 … n) whose motors are unpowered", low=1, high=1000,
                       source="assumed: none"),
        "stiffness": Key("numbers", 0.0, "K, spring on Θ: a number or [θ, φ, ψ]", "N m/rad", **_TORQUE,
                         source="assumed"),
        "damping": Key("numbers", 0.0, "C, damper on Θ̇: a number or [θ, φ, ψ]", "N m s/rad", **_TORQUE,
                       source="assumed"),
    }, source="assumed: every module driven"),
    "stops": Key("table", {}, "joint stops: a compliant spring–damper past a [lo, hi] range on each joint axis "
                 "(docs/control.md §5)", schema={
        "type": Key("string", "box", "box: each module's stop box inscribed in its legs' workspace (none without "
                    "legs), any axis given below replacing the box's; none: no stops",
                    choices=("box", "none"), source="assumed: a real module has end stops (docs/model.md §9.4)"),
        **{axis: Key("range", [], f"[lo, hi] of the {axis} angle {sym} on every module; []: the box's", "rad",
                     low=-math.pi, high=math.pi, why="a joint angle is an angle", source="assumed: the box's")
           for axis, sym in (("roll", "θ"), ("pitch", "φ"), ("yaw", "ψ"))},
    }, source="assumed: the stop box when the legs are modelled"),
}

STOP_AXES = ("roll", "pitch", "yaw")


def _three(path, value):
    if isinstance(value, list) and len(value) != 3:
        raise ConfigError(f"{path}: expected a number or 3 values [motor 1, motor 2, motor 3], got a list of "
                          f"{len(value)}", key=path, value=value)


def check_control(cfg):
    c, n = cfg["control"], cfg["robot"]["n_modules"]
    for name in ("torque_limit", "speed_limit"):
        _three(f"control.{name}", c[name])
        if isinstance(c[name], list) and 0.0 in c[name]:
            raise ConfigError(f"control.{name}: expected 0 (no limit) or 3 values > 0, got {c[name]!r}",
                              key=f"control.{name}", value=c[name])
    for name in ("kp", "kd"):
        v = c[name]
        if isinstance(v, list) and v and isinstance(v[0], list) and len(v) != n:
            raise ConfigError(f"control.{name}: expected a number, [θ, φ, ψ] or one 3-vector per module "
                              f"(robot.n_modules = {n}), got a list of {len(v)}", key=f"control.{name}", value=v)
    for name in ("stiffness", "damping"):
        _three(f"control.passive.{name}", c["passive"][name])
    mods = c["passive"]["modules"]
    if any(m > n for m in mods) or len(set(mods)) != len(mods):
        raise ConfigError(f"control.passive.modules: expected distinct module numbers 1 … robot.n_modules = {n}, got "
                          f"{mods!r}", key="control.passive.modules", value=mods)
    _check_stops(c["stops"], cfg["modules"]["legs"])
    if len(c["waypoint"]) != 2 if isinstance(c["waypoint"], list) else True:
        raise ConfigError(f"control.waypoint: expected [x, y], got {c['waypoint']!r}", key="control.waypoint",
                          value=c["waypoint"])
    if c["type"] == "none":
        return
    if c["output"] == "motor" and not cfg["modules"]["legs"]:
        raise ConfigError('control.output: "motor" needs the legs (modules.legs = true); use "joint"',
                          key="control.output", value="motor")
    if cfg["simulation"]["method"] != "rk4":
        raise ConfigError(f'simulation.method: a torque-driven swim (control.type = "{c["type"]}") integrates with '
                          f'"rk4" only, got "{cfg["simulation"]["method"]}"', key="simulation.method")
    if cfg["gait"]["waves"] and c["type"] == "cpg":
        raise ConfigError('control.type: "cpg" locks to one travelling wave; [[gait.waves]] superposes several',
                          key="control.type", value="cpg")


def _check_stops(s, legs):
    given = [a for a in STOP_AXES if s[a] != []]
    if s["type"] == "none" and given:
        raise ConfigError(f'control.stops.{given[0]}: not read with control.stops.type = "none" (no stops); remove '
                          'it or use type = "box"', key=f"control.stops.{given[0]}", value=s[given[0]])
    if s["type"] == "box" and given and not legs and len(given) < 3:
        missing = [a for a in STOP_AXES if a not in given]
        raise ConfigError(f"control.stops.{missing[0]}: without the legs (modules.legs = false) there is no stop box "
                          f"to take the other axes from; give roll, pitch and yaw, or none of them",
                          key=f"control.stops.{missing[0]}", value=s[missing[0]])


def _stops(s, model):
    """Actuators.stops of the resolved [control.stops] table: None, "auto", or the (n, 3, 2) ranges."""
    if s["type"] == "none":
        return None
    given = {i: s[a] for i, a in enumerate(STOP_AXES) if s[a] != []}
    if not given:
        return "auto"
    box = stop_boxes(model) if model.modules else np.zeros((model.n_modules, 3, 2))
    for i, v in given.items():
        box[:, i] = v
    return box


def _limit(v):
    if isinstance(v, list):
        return v
    return None if v == 0 else v


DECIDING = ("type", "steer", "passive.modules")  # the control keys that decide which of the others are read


def control_reads(key: str, c: dict) -> bool:
    """Whether :func:`controller_from_config` reads ``control.<key>`` (dotted below [control], e.g. "kp",
    "passive.stiffness") for the resolved [control] table ``c``: a sweep refuses a key no run reads."""
    if key == "type":
        return True
    if c["type"] == "none":
        return False
    if key in ("coupling", "convergence"):
        return c["type"] == "cpg"
    if key == "heading":
        return c["steer"] == "heading"
    if key == "waypoint":
        return c["steer"] == "waypoint"
    if key in ("heading_kp", "heading_ki", "heading_kd", "max_offset"):
        return c["steer"] != "none"
    if key in ("passive.stiffness", "passive.damping"):
        return bool(c["passive"]["modules"])
    return True


def controller_from_config(cfg, model, gait):
    """(driver, actuators) of a resolved config: the gait itself and None for ``type = "none"``."""
    c = cfg["control"]
    if c["type"] == "none":
        return gait, None
    output = c["output"] if c["output"] != "auto" else ("motor" if model.modules else "joint")
    kw = dict(kp=c["kp"], kd=c["kd"], output=output)
    if c["type"] == "cpg":
        inner = CPG.from_gait(gait, model, coupling=c["coupling"], convergence=c["convergence"], **kw)
        if c["turn_offset"]:
            d = inner.drive
            inner.drive = type(d)(d.frequency, d.amplitude, d.phase_lag, c["turn_offset"])
    else:
        law = gait if not c["turn_offset"] else TurnBias(gait, c["turn_offset"], ramp_time=_ramp(gait))
        inner = _CLASSES[c["type"]](law, **kw)
    if c["steer"] != "none":
        target = dict(heading=c["heading"]) if c["steer"] == "heading" else dict(waypoint=c["waypoint"])
        inner = Heading(inner, **target, kp=c["heading_kp"], ki=c["heading_ki"], kd=c["heading_kd"],
                        max_offset=c["max_offset"], period=_period(gait))
    p = c["passive"]
    passive = Passive(p["modules"], p["stiffness"], p["damping"]) if p["modules"] else None
    return inner, Actuators(_limit(c["torque_limit"]), _limit(c["speed_limit"]), passive, _stops(c["stops"], model))


def _ramp(gait):
    laws = getattr(gait, "laws", (gait,))
    return max(getattr(w, "ramp_time", 0.0) for w in laws)


def _period(gait):
    laws = getattr(gait, "laws", (gait,))
    return max(getattr(w, "period", 3.0) for w in laws)
