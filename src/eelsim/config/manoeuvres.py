"""The ``[[gait.manoeuvres]]`` keys: joint offsets added to the waves (:class:`eelsim.JointOffset`).

Each entry ramps an offset on one angle of chosen (or all) modules in at ``start`` and, when
``stop`` is set, out again (docs/model.md §20); entries one after another make a timed sequence of
turns, dives and rolls with C² transitions.
"""

from __future__ import annotations

from ..core import limits as lim
from ..errors import ConfigError
from ..robot.manoeuvres import OFFSET_BOUNDS
from .values import Key

__all__ = ["MANOEUVRE", "MAX_MODULE", "check_manoeuvres"]

MAX_MODULE = 1000  # = schema.MAX_MODULES (the module numbers are also checked against robot.n_modules)

# one [[gait.manoeuvres]] entry: a JointOffset (eelsim.robot.manoeuvres) added to the waves
_OFFSET = OFFSET_BOUNDS  # (low, high, unit, why) of each JointOffset field, the API's bounds
MANOEUVRE = {
    "axis": Key("string", "yaw", "angle offset: yaw ψ (turn), pitch φ (dive, climb) or roll θ",
                choices=("yaw", "pitch", "roll")),
    "offset": Key("number", 0.0, "δ, the offset added to that angle of the chosen modules (yaw > 0 turns clockwise "
                  "seen from +z_w, pitch > 0 dives)", _OFFSET["offset"][2], low=_OFFSET["offset"][0],
                  high=_OFFSET["offset"][1], why=_OFFSET["offset"][3]),
    "start": Key("number", 0.0, "time the offset starts ramping in (quintic f over ramp_time)", "s",
                 low=_OFFSET["start"][0], high=_OFFSET["start"][1], why=_OFFSET["start"][3]),
    "ramp_time": Key("number", lambda cfg: cfg["gait"]["ramp_time"], "duration of the ramps in and out (default: "
                     "gait.ramp_time)", "s", low=_OFFSET["ramp_time"][0], high=_OFFSET["ramp_time"][1],
                     why=_OFFSET["ramp_time"][3]),
    "stop": Key("number", 0.0, "time the offset starts ramping back to 0, ≥ start + ramp_time (0: held to the end)",
                "s", low=0.0, high=lim.MAX_TIME, why=lim.REASONS["time"]),
    "modules": Key("integers", [], "module numbers k (1 = next to the head) offset; [] = all", low=1,
                   high=MAX_MODULE),
}


def check_manoeuvres(cfg):
    """Each [[gait.manoeuvres]] ramps out after it has ramped in, on modules the robot has; the CPG
    (control.type = "cpg") locks to one symmetric travelling wave, so it takes neither."""
    n, g = cfg["robot"]["n_modules"], cfg["gait"]
    if cfg["control"]["type"] == "cpg":
        for key, value in (("manoeuvres", g["manoeuvres"]), ("asymmetry", g["asymmetry"])):
            if value:
                raise ConfigError(f'gait.{key}: control.type = "cpg" locks to one symmetric travelling wave; remove '
                                  f"gait.{key} (control.turn_offset turns the CPG's drive)", key=f"gait.{key}",
                                  value=value)
    for i, m in enumerate(cfg["gait"]["manoeuvres"]):
        path = f"gait.manoeuvres[{i}]"
        if m["stop"] != 0.0 and m["stop"] < m["start"] + m["ramp_time"]:
            raise ConfigError(f"{path}.stop: expected 0 (held) or ≥ start + ramp_time = {m['start'] + m['ramp_time']:g}"
                              f" s, got {m['stop']!r}", key=f"{path}.stop", value=m["stop"])
        bad = [k for k in m["modules"] if k > n]
        if bad:
            raise ConfigError(f"{path}.modules: expected module numbers 1..robot.n_modules = {n}, got {bad[0]}",
                              key=f"{path}.modules", value=m["modules"])
