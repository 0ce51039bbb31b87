"""The kinds of config values and their checks: each error names the key path, the value and the rule."""

from __future__ import annotations

import copy
import difflib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError

__all__ = ["Key", "section", "hint", "show", "per_module", "unknown", "KINDS", "bounds"]


@dataclass(frozen=True)
class Key:
    """One config key.

    kind : "number" | "integer" | "boolean" | "string" | "numbers" (a number or a list of numbers)
           | "integers" (a list of integers, possibly empty)
           | "vectors" (a 3-vector, or a list of 3-vectors: one per module)
           | "motors" (a number, a 3-vector [motor 1, 2, 3], or a list of them: one per module)
           | "tables" (an array of tables checked against ``schema``)
           | "table" (one inline table checked against ``schema``, its keys defaulted).
    default : the value, or a callable ``default(cfg)`` of the config resolved so far.
    low, high : bounds of numbers/integers; ``strict`` makes ``low`` exclusive (> instead of ≥).
    why : the reason for the bounds (a plausibility bound of :mod:`eelsim.core.limits`: beyond it
          the value is absurd and products of it would overflow); shown in errors and in the docs.
    source : where the default comes from, "paper: …" or "assumed: …" (shown in the preset); keys
             without one are computed from others and left out of the preset.
    """

    kind: str
    default: Any
    doc: str
    unit: str = ""
    low: float | None = None
    strict: bool = False
    high: float | None = None
    choices: tuple = ()
    schema: dict | None = None
    source: str = ""
    why: str = ""


def per_module(value) -> bool:
    """A [modules] value given module by module: a list of numbers (lengths) or a list of 3-vectors."""
    return isinstance(value, list) and bool(value) and not isinstance(value[0], (int, float))


def show(value) -> str:
    """A value as the user wrote it in TOML, with its type for non-numbers."""
    if isinstance(value, bool):
        return f"{str(value).lower()} (a boolean)"
    if isinstance(value, str):
        return f"{json.dumps(value)} (a string)"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    return repr(value)


def bounds(key: Key) -> str:
    parts = []
    if key.low is not None:
        parts.append(f"{'>' if key.strict else '≥'} {key.low:g}")
    if key.high is not None:
        parts.append(f"≤ {key.high:g}")
    unit = f" [{key.unit}]" if key.unit else ""
    return (" " + " and ".join(parts) if parts else "") + unit


def _number(path, value, key: Key, what="a finite number"):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{path}: expected {what}{bounds(key)}, got {show(value)}", key=path, value=value)
    try:
        v = float(value)
    except OverflowError:  # a TOML integer beyond the float range
        v = math.inf if value > 0 else -math.inf
    bad = not math.isfinite(v)
    if key.low is not None:
        bad = bad or v < key.low or (key.strict and v == key.low)
    if key.high is not None:
        bad = bad or v > key.high
    if bad:
        # the reason is for the plausibility bounds, not for the sign rule low = 0
        beyond = (key.high is not None and v > key.high) or (key.low not in (None, 0) and v < key.low)
        reason = f" ({key.why})" if key.why and beyond and (isinstance(value, int) or math.isfinite(v)) else ""
        shown = f"an integer of {len(str(abs(value)))} digits" if isinstance(value, int) and abs(value) > 10**30 \
            else repr(value)
        raise ConfigError(f"{path}: expected {what}{bounds(key)}{reason}, got {shown}", key=path, value=value)
    return v


def _integer(path, value, key: Key):
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{path}: expected an integer{bounds(key)}, got {show(value)}", key=path, value=value)
    _number(path, value, key, "an integer")
    return int(value)


def _boolean(path, value, key: Key):
    if not isinstance(value, bool):
        raise ConfigError(f"{path}: expected true or false, got {show(value)}", key=path, value=value)
    return value


def _string(path, value, key: Key):
    if not isinstance(value, str):
        allowed = f"one of {list(key.choices)}" if key.choices else "a string"
        raise ConfigError(f"{path}: expected {allowed}, got {show(value)}", key=path, value=value)
    if key.choices and value not in key.choices:
        raise ConfigError(f"{path}: expected one of {list(key.choices)}, got {json.dumps(value)}"
                          f"{hint(value, key.choices)}", key=path, value=value)
    return value


def _numbers(path, value, key: Key):
    if isinstance(value, list):
        if not value:
            raise ConfigError(f"{path}: expected a number or a non-empty list of numbers, got []", key=path,
                              value=value)
        return [_number(f"{path}[{i}]", v, key) for i, v in enumerate(value)]
    return _number(path, value, key, "a finite number (or a list of them)")


_VEC = "a 3-vector [x, y, z] of finite numbers"


def _vector(path, value, key: Key, what=_VEC):
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(f"{path}: expected {what}{bounds(key)}, got {show(value)}", key=path, value=value)
    return [_number(f"{path}[{i}]", v, key) for i, v in enumerate(value)]


def _vectors(path, value, key: Key, what=_VEC, single=""):
    """One 3-vector (for every module) or a list of 3-vectors (one per module; counted by _check_modules)."""
    if per_module(value):
        return [_vector(f"{path}[{k}]", v, key, what) for k, v in enumerate(value)]
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(f"{path}: expected {single}{what}{bounds(key)} or a list of them (one per module), got "
                          f"{show(value)}", key=path, value=value)
    return _vector(path, value, key, what)


def _motors(path, value, key: Key):
    """A number (every motor), a 3-vector [motor 1, 2, 3] (every module), or a list of 3-vectors (per module)."""
    if not isinstance(value, list):
        return _number(path, value, key, "a number (or a 3-vector [motor 1, motor 2, motor 3], or a list of them)")
    return _vectors(path, value, key, "a 3-vector [motor 1, motor 2, motor 3]", single="a number, ")


def _table(path, value, key: Key, cfg):
    if not isinstance(value, dict):
        raise ConfigError(f"{path}: expected a table ({path.split('.')[-1]} = {{...}}), got {show(value)}", key=path,
                          value=value)
    return section(path, value, key.schema, cfg)


def _tables(path, value, key: Key, cfg):
    if isinstance(value, dict):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise ConfigError(f"{path}: expected an array of tables ([[{path}]] entries), got {show(value)}",
                          key=path, value=value)
    return [section(f"{path}[{i}]", v, key.schema, cfg) for i, v in enumerate(value)]


def _integers(path, value, key: Key):
    if not isinstance(value, list):
        raise ConfigError(f"{path}: expected a list of integers{bounds(key)} (may be empty), got {show(value)}",
                          key=path, value=value)
    return [_integer(f"{path}[{i}]", v, key) for i, v in enumerate(value)]


def _range(path, value, key: Key):
    """[] (not given) or [lo, hi] with lo < hi."""
    if value == []:
        return []
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(f"{path}: expected [lo, hi]{bounds(key)} or [] (not given), got {show(value)}", key=path,
                          value=value)
    lo, hi = (_number(f"{path}[{i}]", v, key) for i, v in enumerate(value))
    if not lo < hi:
        raise ConfigError(f"{path}: expected [lo, hi] with lo < hi, got {show(value)}", key=path, value=value)
    return [lo, hi]


KINDS: dict[str, Callable] = {"number": _number, "integer": _integer, "boolean": _boolean, "string": _string,
                               "numbers": _numbers, "vectors": _vectors, "motors": _motors, "integers": _integers,
                               "range": _range}


def hint(word, options) -> str:
    options = [str(o) for o in options]
    close = difflib.get_close_matches(str(word), options, n=1, cutoff=0.6)
    close = close or [o for o in options if len(str(word)) >= 2 and o.startswith(str(word))][:1]  # "amp"
    return f"; did you mean {json.dumps(close[0])}?" if close else ""


def unknown(path, name, allowed):
    where = (f"[[{path.split('[')[0]}]]" if "[" in path else f"[{path}]") if path else "the top level"
    raise ConfigError(f"{path + '.' if path else ''}{name}: unknown key{hint(name, allowed)} "
                      f"(allowed in {where}: {', '.join(allowed)})", key=f"{path + '.' if path else ''}{name}")


def section(path, raw, schema, cfg, moved=None):
    """Validate one table against its schema; fills defaults into a new dict."""
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: expected a table [{path}], got {show(raw)}", key=path, value=raw)
    moved = moved or {}
    for name in raw:
        if f"{path}.{name}" in moved:
            new = moved[f"{path}.{name}"]
            raise ConfigError(f"{path}.{name}: this key moved to {new} (key {new.split('.')[1]} of section "
                              f"[{new.split('.')[0]}])", key=f"{path}.{name}", value=raw[name])
        if name not in schema:
            unknown(path, name, list(schema))
    out: dict = {}
    if "." not in path and "[" not in path:
        cfg[path] = out  # callable defaults see the keys of this section resolved so far
    for name, key in schema.items():
        p = f"{path}.{name}"
        if name in raw:
            v = raw[name]
        else:
            v = key.default(cfg) if callable(key.default) else copy.deepcopy(key.default)
        if key.kind in ("tables", "table"):
            out[name] = (_tables if key.kind == "tables" else _table)(p, v, key, cfg)
        else:
            out[name] = KINDS[key.kind](p, v, key)
    return out
