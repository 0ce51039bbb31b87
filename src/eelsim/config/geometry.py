"""The legs of a config: one ModuleGeometry per module from [modules], errors naming the key.

The geometries are immutable and cached per distinct [modules] section (a sweep resolves thousands of
configs that share one), so resolving a config costs ≈0.3 ms rather than ≈2 ms.
"""

from __future__ import annotations

import json
import re

from ..errors import ConfigError
from ..mechanism import ModuleGeometry

__all__ = ["geometries"]


_GEOMETRY_KEYS = ("rod_length", "crank_length", "pivot1", "pivot2", "platform_point1", "platform_point2",
                  "rotor_inertia", "viscous_friction", "coulomb_friction")


def _module_rows(m, n, is_list) -> list[dict]:
    """The [modules] values of each module k = 1..n (per-module lists picked, single values repeated)."""
    cols = {}
    for name in _GEOMETRY_KEYS:
        v = m[name]
        per = is_list(name, v)
        cols[name] = [(f"modules.{name}[{k}]" if per else f"modules.{name}", v[k] if per else v) for k in range(n)]
    return [{name: cols[name][k] for name in _GEOMETRY_KEYS} for k in range(n)]


def _geometry_error(exc: ValueError, row: dict, k: int) -> ConfigError:
    """A ModuleGeometry ValueError as a ConfigError naming the key (and list index) that set the bad value."""
    msg = str(exc)
    leg = re.search(r"leg (\d)", msg)
    field = re.match(r"ModuleGeometry\.(\w+):", msg)
    # a leg that does not close (or is singular) at home: its platform point is the value to move
    name = field.group(1) if field else f"platform_point{leg.group(1)}" if leg else "rod_length"
    path = row[name][0] if name in row else "modules"
    text = re.sub(r"^ModuleGeometry(\.\w+)?: ", "", msg)
    return ConfigError(f"{path}: module {k + 1}: {text}", key=path, value=row[name][1] if name in row else None)


_GEOMETRIES: dict[str, tuple] = {}  # ModuleGeometry is immutable: one per distinct [modules] (a sweep resolves
_GEOMETRIES_MAX = 256                 # thousands of configs that share it)


def geometries(cfg, is_list) -> tuple:
    """One ModuleGeometry per module from [modules], or () when the legs are not modelled
    (``is_list(name, value)``: the value is given module by module)."""
    m, n = cfg["modules"], cfg["robot"]["n_modules"]
    if not m["legs"]:
        return ()
    key = json.dumps([m, n], sort_keys=True, default=str)
    if key not in _GEOMETRIES:
        if len(_GEOMETRIES) >= _GEOMETRIES_MAX:
            _GEOMETRIES.clear()
        _GEOMETRIES[key] = _build_geometries(m, n, is_list)
    return _GEOMETRIES[key]


def _build_geometries(m, n, is_list) -> tuple:
    out = []
    for k, row in enumerate(_module_rows(m, n, is_list)):
        kw = {name: tuple(v) if isinstance(v, list) else v for name, (_, v) in row.items()}
        try:
            # "alternate": modules k = 2, 4, ... turned by π, as module_geometries(n, alternate_opposition=True)
            out.append(ModuleGeometry(**kw, opposed=m["opposed"] == "alternate" and k % 2 == 1))
        except ValueError as exc:
            raise _geometry_error(exc, row, k) from exc
    return tuple(out)
