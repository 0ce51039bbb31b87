"""Which swept keys a sweep's runs read: a swept key that no run reads is refused (docs/sweeps.md).

Imports config and the standard library only (:mod:`eelsim.sweep.spec` calls :func:`check_read`).
"""

from __future__ import annotations

import itertools
import json

from ..config.control import DECIDING, control_reads
from ..config.schema import resolve_config
from ..errors import ConfigError

__all__ = ["check_read"]


def check_read(spec) -> None:
    """Refuse a swept ``control.*`` key that no run reads (``control.kp`` under ``control.type = "none"``
    in every run: identical runs). Which keys a run reads depends on ``control.type``, ``control.steer``
    and ``control.passive.modules`` only, each swept (its values) or fixed (the base's)."""
    swept = {p.key: p for p in spec.parameters}
    base = resolve_config(spec.base, {"simulation": dict(spec.simulation)})["control"]
    choices = [swept[f"control.{k}"].values if f"control.{k}" in swept else (_get(base, k),) for k in DECIDING]
    tables = []
    for combo in itertools.product(*choices):
        c = json.loads(json.dumps(base))
        for k, v in zip(DECIDING, combo, strict=True):
            _set(c, k, json.loads(v) if isinstance(v, str) and k == "passive.modules" else v)
        tables.append(c)
    for i, p in enumerate(spec.parameters):
        key = p.key[len("control."):] if p.key.startswith("control.") else None
        if key is not None and not any(control_reads(key, c) for c in tables):
            raise ConfigError(f"{spec.label}: parameters[{i}] ({p.key}): no run reads it ({_why(key, tables)}), so "
                              "its runs would be the same swim; set the control keys that use it, or drop the "
                              "parameter", key=p.key)


def _why(key: str, tables) -> str:
    """Why no [control] table of ``tables`` reads ``key`` (config.control.control_reads), in words."""
    if all(c["type"] == "none" for c in tables):
        return 'control.type is "none" in every run: the swims are prescribed'
    if key in ("coupling", "convergence"):
        return 'control.type is "cpg" in no run'
    if key in ("heading", "waypoint"):
        return f'control.steer is "{key}" in no run'
    if key.startswith("passive."):
        return "control.passive.modules is empty in every run"
    return 'control.steer is "none" in every run'


def _get(table: dict, dotted: str):
    for part in dotted.split("."):
        table = table[part]
    return table


def _set(table: dict, dotted: str, value) -> None:
    *head, last = dotted.split(".")
    for part in head:
        table = table[part]
    table[last] = value
