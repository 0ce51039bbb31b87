"""Loading configs, building the model, gait and run options from them, and writing them back.

Everything here goes through :func:`~eelsim.config.schema.resolve_config`, so a value reaches the
physics only after the schema has checked it.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..fluid import FLUID_MODELS
from ..robot.gait import GaitSum, TravellingWave
from ..robot.manoeuvres import AsymmetricWave, JointOffset
from ..robot.model import build_model
from ..sim.options import default_record_every
from .control import controller_from_config
from .environment import ballast_arguments
from .schema import SCHEMA, SECTION_NOTES, WAVE, module_geometries, resolve_config
from .values import bounds, hint

__all__ = ["PRESETS", "load_config", "load_preset", "preset_text", "model_from_config", "gait_from_config",
           "driver_from_config",
           "gait_period", "sim_options", "run_parts", "dump_toml", "schema_markdown"]

# preset name → its header lines; the body is generated from SCHEMA
PRESETS = {"paper": (
    '# eelsim preset "paper": the simulation example of Gallot, Ibrahim & Khalil, section VI.',
    '# Values the paper gives are marked "# paper: section VI" (or the section they come from); every value',
    '# it does not give is marked "# assumed: <reason>" (the choices of docs/model.md §8-§14).',
    "# SI units (m, kg, s), angles in radians. Start a config of your own from `eelsim config`.")}


def _read(path: Path, label: str) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{label}: config file not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{label}: is a directory, expected a TOML config file") from None
    except tomllib.TOMLDecodeError as exc:  # its message ends with "(at line L, column C)"
        raise ConfigError(f"{label}: malformed TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{label}: malformed TOML: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except RecursionError:  # tomllib recurses once per nesting level
        raise ConfigError(f"{label}: malformed TOML: arrays or tables nested too deeply for the parser") from None
    except OSError as exc:
        raise ConfigError(f"{label}: cannot read the config file: {exc.strerror or exc}") from None


def preset_text(name: str = "paper") -> str:
    """The text of a bundled preset, comments included (what ``eelsim config`` prints).

    Generated from :data:`~eelsim.config.schema.SCHEMA`: every key that has a source, with its
    default value and that source as a comment (the keys computed from others are described in the
    section notes instead).
    """
    if name not in PRESETS:
        raise ConfigError(f"preset: expected one of {list(PRESETS)}, got {name!r}{hint(name, PRESETS)}", key="preset")
    values = resolve_config({})
    out = list(PRESETS[name])
    for sec, schema in SCHEMA.items():
        out += ["", f"[{sec}]", *(f"# {line}" for line in SECTION_NOTES.get(sec, ()))]
        for key_name, key in schema.items():
            if key.source:
                v = values[sec][key_name]
                text = _inline(v) if key.kind == "table" else _toml_value(v)
                out.append(f"{key_name + ' = ' + text:<23} # {key.source}")
    return "\n".join(out) + "\n"


def load_preset(name: str = "paper", overrides: dict | None = None) -> dict:
    """The resolved config of a bundled preset (``"paper"``: the paper's section VI example)."""
    return resolve_config(tomllib.loads(preset_text(name)), overrides)


def load_config(path: str | Path | None = None, overrides: dict | None = None) -> dict:
    """Read, validate and resolve a TOML config file; ``None`` gives the paper preset.

    Parameters
    ----------
    path : str, Path or None   the TOML file. Keys it omits take the defaults of :data:`SCHEMA`,
        which are the paper preset's values.
    overrides : dict, optional  nested values applied on top of the file (the CLI's ``--dt`` etc.).

    Returns
    -------
    dict   the resolved config: every section and key present, defaults filled.

    Raises
    ------
    ConfigError   missing or unreadable file, malformed TOML (with line and column), unknown key,
        wrong type, non-finite or out-of-range value, inconsistent keys.
    """
    if path is None:
        return load_preset("paper", overrides)
    path = Path(path)
    return resolve_config(_read(path, str(path)), overrides)


# --- builders -------------------------------------------------------------------------------

def _fluid(cfg):
    f = cfg["fluid"]
    if f["model"] == "none":
        return None
    # every model of FLUID_MODELS named in the schema takes the section VI parameters of a strip model
    return FLUID_MODELS[f["model"]](density=f["density"], **{f"C{i}": f[f"C{i}"] for i in range(1, 8)},
                                    points=f["points"], drag=f["drag"])


def model_from_config(cfg: dict):
    """The :class:`eelsim.EelModel` of a (raw or resolved) config."""
    return _model(resolve_config(cfg))


def _model(cfg: dict):
    r = cfg["robot"]
    nb = r["n_modules"] + 1
    lengths = np.broadcast_to(np.asarray(r["length"], dtype=float), (nb,)).copy()
    modules = module_geometries(cfg)  # ConfigError naming the [modules] key
    env = ballast_arguments(cfg)  # gravity, the ballast and the body density it leaves (ConfigError by key)
    try:
        return build_model(lengths, r["semi_y"], r["semi_z"], nose_length=r["nose_length"], fluid=_fluid(cfg),
                           modules=modules, **env)
    except ValueError as exc:  # the model's own checks (the leg geometry is checked in module_geometries)
        if str(exc).startswith("ballast"):  # the one the schema cannot see: a ballast outside its section
            raise ConfigError(f"environment.ballast_y, environment.ballast_z: {exc}", key="environment.ballast_z",
                              value=(cfg["environment"]["ballast_y"], cfg["environment"]["ballast_z"])) from exc
        raise ConfigError(f"robot: {exc}", key="robot") from exc


def _wave(w):
    """A TravellingWave (compiled on the fast path), or an AsymmetricWave when asymmetry ≠ 0."""
    kw = {k: w[k] for k in WAVE if k not in ("type", "asymmetry")}
    return TravellingWave(**kw) if w["asymmetry"] == 0.0 else AsymmetricWave(**kw, asymmetry=w["asymmetry"])


GAIT_TYPES: dict[str, Callable[[dict], object]] = {"travelling_wave": _wave}


def _offset(m):
    return JointOffset(m["axis"], m["offset"], modules=tuple(m["modules"]) or None, start=m["start"],
                       ramp_time=m["ramp_time"], stop=m["stop"] or None)


def gait_from_config(cfg: dict):
    """The motion law: one :class:`TravellingWave`, or a :class:`GaitSum` of ``[[gait.waves]]``, plus
    one :class:`~eelsim.robot.manoeuvres.JointOffset` per ``[[gait.manoeuvres]]``."""
    return _gait(resolve_config(cfg))


def _gait(cfg: dict):
    g = cfg["gait"]
    waves = [GAIT_TYPES[g["type"]](g)] if not g["waves"] else [GAIT_TYPES[w["type"]](w) for w in g["waves"]]
    laws = waves + [_offset(m) for m in g["manoeuvres"]]
    return laws[0] if len(laws) == 1 and not g["waves"] else GaitSum(tuple(laws))


def driver_from_config(cfg: dict, model=None, gait=None):
    """(driver, actuators): the gait and None, or the controller of ``[control]`` and its Actuators."""
    cfg = resolve_config(cfg)
    model = model_from_config(cfg) if model is None else model
    return controller_from_config(cfg, model, gait_from_config(cfg) if gait is None else gait)


def gait_period(cfg: dict) -> float:
    """The period used by the swim summary: the longest period of the waves [s]."""
    return _period(resolve_config(cfg))


def _period(cfg: dict) -> float:
    g = cfg["gait"]
    return max([g["period"]] if not g["waves"] else [w["period"] for w in g["waves"]])


def sim_options(cfg: dict) -> dict:
    """Keyword arguments of :func:`eelsim.simulate`: duration, dt, method, record_every, rtol, atol
    (``record_every = 0`` resolved to :func:`eelsim.sim.options.default_record_every` of dt)."""
    return _options(resolve_config(cfg))


def _options(cfg: dict) -> dict:
    opts = dict(cfg["simulation"])
    if opts["record_every"] == 0:
        opts["record_every"] = default_record_every(opts["dt"])
    return opts


def run_parts(cfg: dict, model=None) -> tuple:
    """(model, gait, driver, actuators, sim_options, gait_period) of a config, resolved once (what
    the functions above give one by one; ``model``: reuse an equal model already built)."""
    cfg = resolve_config(cfg)
    model = _model(cfg) if model is None else model
    gait = _gait(cfg)
    driver, actuators = controller_from_config(cfg, model, gait)
    return model, gait, driver, actuators, _options(cfg), _period(cfg)


# --- writing --------------------------------------------------------------------------------

def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # JSON string escapes are valid TOML basic-string escapes
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _inline(values: dict) -> str:
    return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in values.items()) + "}"


def _toml_lines(values: dict, schema: dict) -> list[str]:
    lines = []
    for name, key in schema.items():
        if key.kind == "tables":
            continue
        if key.kind == "table":
            lines.append(f"{name + ' = ' + _inline(values[name]):<28} # {key.doc}")
            continue
        doc = key.doc + (f" [{key.unit}]" if key.unit else "")
        lines.append(f"{name + ' = ' + _toml_value(values[name]):<28} # {doc}")
    return lines


def dump_toml(cfg: dict) -> str:
    """A resolved config as TOML text, each key commented with its meaning and unit."""
    cfg = resolve_config(cfg)
    out = ["# eelsim configuration (resolved: every key shown)"]
    for section, schema in SCHEMA.items():
        out += ["", f"[{section}]", *_toml_lines(cfg[section], schema)]
        for name, key in schema.items():
            if key.kind == "tables":
                for entry in cfg[section][name]:
                    out += ["", f"[[{section}.{name}]]", *_toml_lines(entry, key.schema)]
    return "\n".join(out) + "\n"


def schema_markdown() -> str:
    """The schema as a Markdown table (key, default, unit, meaning, source) for the docs."""
    rows = ["| key | default | unit | meaning | source |", "|---|---|---|---|---|"]
    for section, schema in SCHEMA.items():
        for name, key in schema.items():
            if key.kind == "table":  # the table, then one row per key of it
                rows.append(f"| `{section}.{name}` | `{_inline(resolve_config({})[section][name])}` |  | {key.doc}. "
                            f"| {key.source} |")
                for sub, k in key.schema.items():
                    d = "computed" if callable(k.default) else f"`{_toml_value(k.default)}`"
                    rows.append(f"| `{section}.{name}.{sub}` | {d} | {k.unit} | {k.doc}. | {k.source} |")
                continue
            rows.append(_row(f"{section}.{name}", key))
            if key.kind == "tables" and name == "manoeuvres":  # its keys have their own defaults and ranges
                rows += [_row(f"{section}.{name}[i].{sub}", k) for sub, k in key.schema.items()]
    return "\n".join(rows)


def _row(path, key) -> str:
    default = "computed" if callable(key.default) else f"`{_toml_value(key.default)}`"
    allowed = f" One of {', '.join(map(str, key.choices))}." if key.choices else ""
    if key.low is not None or key.high is not None:  # the range, and why it stops where it does
        allowed += f" Allowed: {bounds(key).strip()}{f' ({key.why})' if key.why else ''}."
    return f"| `{path}` | {default} | {key.unit} | {key.doc}.{allowed} | {key.source} |"
