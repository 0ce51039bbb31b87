"""The config schema: every section, key, default, unit, rule and source, in one table.

This is the one place where loose input enters eelsim. A config file has the sections ``[robot]``,
``[modules]`` (the legs of the parallel modules), ``[fluid]``, ``[gait]`` (with optional
``[[gait.waves]]`` and ``[[gait.manoeuvres]]``), ``[simulation]``, ``[output]`` and ``[control]``
(:mod:`.control`); every key has a default, so an empty file is the paper's example. The defaults
are read from the classes they configure (:data:`eelsim.robot.paper.PAPER`, :class:`~eelsim.mechanism.ModuleGeometry`,
:class:`~eelsim.fluid.StripFluid`, :class:`~eelsim.TravellingWave`, :func:`eelsim.simulate`), never
repeated; each key says where its value comes from (``paper: …`` or ``assumed: …``), which the generated preset shows.

:data:`SCHEMA` maps section → key → :class:`~eelsim.config.values.Key`. Adding a section means
adding one entry there, a cross-check to :data:`CHECKS` if keys depend on each other, and reading it
in :mod:`eelsim.config.build`. Keys that moved are listed in :data:`MOVED`. Every problem raises
:class:`eelsim.errors.ConfigError` whose message starts with the dotted key path (``fluid.C2: …``).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import fields, replace

from ..api import simulate
from ..core import limits as lim
from ..errors import ConfigError
from ..fluid import FLUID_MODELS, StripFluid
from ..mechanism.geometry import ModuleGeometry
from ..robot.gait import WAVE_BOUNDS, TravellingWave
from ..robot.paper import PAPER
from ..sim.options import INTEGRATORS
from ..sim.resources import MAX_STEPS
from .control import CONTROL, check_control
from .environment import ENVIRONMENT, check_environment
from .geometry import geometries
from .manoeuvres import MANOEUVRE, check_manoeuvres
from .values import Key, per_module, section, show, unknown

__all__ = ["SCHEMA", "CHECKS", "MOVED", "SECTION_NOTES", "resolve_config", "merge_tables", "module_geometries",
           "is_list_per_module"]


MAX_MODULES = 1000  # the fast path and the workspace check are measured up to n = 1000 (seconds)
MIN_CHECKPOINT = 0.1  # [s] of simulated time: every checkpoint costs two fsyncs


def _field(cls, name):
    """The default of dataclass field ``name`` of ``cls``."""
    return {f.name: f.default for f in fields(cls)}[name]


def _arg(fn, name):
    """The default of keyword ``name`` of ``fn``."""
    return inspect.signature(fn).parameters[name].default


def _pos(doc, default, unit="", source="", high=None, why=""):
    return Key("number", default, doc, unit, low=0.0, strict=True, source=source, high=high, why=why)


def _nonneg(doc, default, unit="", source="", high=None, why=""):
    return Key("number", default, doc, unit, low=0.0, source=source, high=high, why=why)


_SIZE = dict(high=lim.MAX_LENGTH, why=lim.REASONS["length"])  # every length of the robot and its legs [m]


def _per_body(doc, default, source):
    return Key("numbers", default, doc + ": one number or a list of n + 1", "m", low=0.0, strict=True, source=source,
               **_SIZE)


def _head_length(cfg):
    length = cfg["robot"]["length"]
    return float(length[0] if isinstance(length, list) else length)


def _wave(name):
    return _field(TravellingWave, name)


def _wave_key(name, doc, source):
    """A number key of the wave, with TravellingWave's own bounds (eelsim.robot.gait.WAVE_BOUNDS)."""
    low, strict, high, unit, why = WAVE_BOUNDS[name]
    return Key("number", _wave(name), doc, unit, low=low, strict=strict, high=high, why=why, source=source)


_PAPER_VI = "paper: section VI"
WAVE = {
    "type": Key("string", "travelling_wave", "motion law (eq. 41-42)", choices=("travelling_wave",),
                source="paper: section VI, eq. (41)-(42)"),
    "amplitude": _wave_key("amplitude", "A of Q(s, t) = f(t) A e^{αs} sin(2π(s/λ − t/T) + phase); the envelope "
                           "|A| e^{αs} must stay ≤ 2π rad along the robot", f"{_PAPER_VI} (A)"),
    "alpha": _wave_key("alpha", "α, amplitude growth towards the tail", f"{_PAPER_VI} (alpha, 1/m)"),
    "wavelength": _wave_key("wavelength", "λ, wavelength", f"{_PAPER_VI} (lambda, m)"),
    "period": _wave_key("period", "T, period", f"{_PAPER_VI} (T, s)"),
    "ramp_time": _wave_key("ramp_time", "t_f of the quintic ramp f(t) (0: no ramp)", f"{_PAPER_VI} (t_f, s)"),
    "axis": Key("string", _wave("axis"), "joint angle driven: yaw ψ (planar swim), pitch φ or roll θ",
                choices=("yaw", "pitch", "roll"),
                source=f"{_PAPER_VI} (planar motion: theta_k = phi_k = 0, psi_k from eq. 42)"),
    "phase": _wave_key("phase", "phase added inside the sine", f"{_PAPER_VI} (eq. 41 has no phase)"),
    "asymmetry": Key("number", 0.0, "κ of the asymmetric wave Q = f A e^{αs}(sin a + κ sin² a): half-strokes A(1 ± κ) "
                     "(0: the paper's wave)", low=-1.0, high=1.0,
                     why="beyond ±1 both half-strokes bend one way",
                     source="assumed: the paper's wave is symmetric (docs/model.md §20)"),
}


_SQRT2 = math.sqrt(2.0)


def _rows(value, n, per):
    """A [modules] value as a list of n entries (the single value repeated when not per module)."""
    return list(value) if per else [value] * n


def _crank(cfg):
    # r = L/√2 (a division, as ModuleGeometry does, so the preset equals paper_model() bit for bit)
    L = cfg["modules"]["rod_length"]
    return [x / _SQRT2 for x in L] if isinstance(L, list) else L / _SQRT2


def _pivot(side):
    # A_i = (−L, 0, ∓L/√2), docs/model.md §9.1; side −1 for motor 1, +1 for motor 2
    def default(cfg):
        L = cfg["modules"]["rod_length"]
        one = lambda x: [-x, 0.0, side * (x / _SQRT2)]  # noqa: E731
        return [one(x) for x in L] if isinstance(L, list) else one(L)
    return default


def _platform(i):
    """C_i = A_i + crank·y + L·x: closes leg i at home with the rod along x (docs/model.md §9.1)."""
    def default(cfg):
        m = cfg["modules"]
        L, c, A = m["rod_length"], m["crank_length"], m[f"pivot{i}"]
        per = [isinstance(L, list), isinstance(c, list), per_module(A)]
        if not any(per):
            return [A[0] + L, A[1] + c, A[2]]
        n = len((L, c, A)[per.index(True)])  # a wrong count is reported by _check_modules, key by key
        rows = zip(_rows(L, n, per[0]), _rows(c, n, per[1]), _rows(A, n, per[2]), strict=False)
        return [[a[0] + x, a[1] + y, a[2]] for x, y, a in rows]
    return default


def _motor(name):
    return float(_field(ModuleGeometry, name)[0])


# [modules]: the parallel legs (paper appendix, docs/model.md §8-§9). Lengths and points default to the
# proportions of docs/model.md §9.1 scaled by rod_length; every value is one for all modules or a list of n.
MODULES: dict[str, Key] = {
    "legs": Key("boolean", True, "model the parallel legs (motor angles, rates, torques); false: joint moments only",
                source="assumed: legs modelled so that motor angles and torques are reported (paper appendix)"),
    "opposed": Key("string", "none", "mounting: none, or alternate (modules k = 2, 4, … turned by π about x_{k−1} "
                   "relative to module k − 1, paper section II)", choices=("none", "alternate"),
                   source='assumed: the opposition of paper section II left out; "alternate" mounts it'),
    "rod_length": Key("numbers", PAPER.leg_length, "L_k = ‖B_iC_i‖, rod length of the legs: one number or a list of n",
                      "m", low=0.0, strict=True, source="assumed: L_k is not given (docs/model.md §9.1); q(Theta) "
                      "and the torques do not depend on it", **_SIZE),
    "crank_length": Key("numbers", _crank,
                        "‖A_iB_i‖, crank length; default rod_length / √2", "m", low=0.0, strict=True, **_SIZE),
    "pivot1": Key("vectors", _pivot(-1.0), "A_1, axis point of motor 1 in Σ_{k−1} from O_k; default "
                  "(−L, 0, −L/√2)", "m", low=-lim.MAX_LENGTH, **_SIZE),
    "pivot2": Key("vectors", _pivot(1.0), "A_2, axis point of motor 2 in Σ_{k−1} from O_k; default "
                  "(−L, 0, +L/√2)", "m", low=-lim.MAX_LENGTH, **_SIZE),
    "platform_point1": Key("vectors", _platform(1), "^kP_C1, rod end of leg 1 on body k, in Σ_k from O_k; "
                           "default A_1 + (L, crank, 0), which closes the leg at home", "m", low=-lim.MAX_LENGTH,
                           **_SIZE),
    "platform_point2": Key("vectors", _platform(2), "^kP_C2, rod end of leg 2 on body k, in Σ_k from O_k; "
                           "default A_2 + (L, crank, 0)", "m", low=-lim.MAX_LENGTH, **_SIZE),
    "rotor_inertia": Key("motors", _motor("rotor_inertia"), "I_a, rotor inertia of each motor: a number (every motor), "
                         "[motor 1, motor 2, motor 3], or a list of n such 3-vectors", "kg m²", low=0.0,
                         high=lim.MAX_ROTOR_INERTIA, why=lim.REASONS["rotor_inertia"],
                         source="assumed: I_a not given (docs/model.md §8); a number, [motor 1, 2, 3] or one "
                         "3-vector per module"),
    "viscous_friction": Key("motors", _motor("viscous_friction"), "F_v, viscous friction of each motor (as "
                            "rotor_inertia)", "N m s", low=0.0, high=lim.MAX_FRICTION, why=lim.REASONS["friction"],
                            source="assumed: F_v not given (docs/model.md §8)"),
    "coulomb_friction": Key("motors", _motor("coulomb_friction"), "F_s, Coulomb friction of each motor (as "
                            "rotor_inertia)", "N m", low=0.0, high=lim.MAX_FRICTION, why=lim.REASONS["friction"],
                            source="assumed: F_s not given (docs/model.md §8)"),
}

# old key → its new place (an old config gets "moved to …", not a bare "unknown key")
MOVED = {"robot.legs": "modules.legs", "robot.leg_length": "modules.rod_length"}

# a wave of [[gait.waves]] inherits every key it omits from the top-level [gait] keys
_WAVE_ENTRY = {name: replace(key, default=lambda cfg, name=name: cfg["gait"][name]) for name, key in WAVE.items()}

_DENSITY = dict(high=lim.MAX_DENSITY, why=lim.REASONS["density"])
_TOLERANCE = dict(high=lim.MAX_TOLERANCE, why=lim.REASONS["tolerance"])

_C_DOCS = ("axial drag coefficient", "normal drag coefficient along y", "normal drag coefficient along z",
           "roll drag coefficient", "added-mass coefficient along y", "added-mass coefficient along z",
           "roll added-inertia coefficient")

def _fluid_density(cfg):
    """The robot's density without gravity (neutral: there is no buoyancy), else water's."""
    return cfg["robot"]["density"] if cfg["environment"]["gravity"] == 0.0 else PAPER.density


SCHEMA: dict[str, dict[str, Key]] = {
    "robot": {
        "n_modules": Key("integer", PAPER.n_modules, "n, number of parallel modules (n + 1 bodies)", low=1,
                         high=MAX_MODULES,
                         source=f"{_PAPER_VI} (12 identical modules, 13 bodies)"),
        "length": _per_body("body lengths ℓ_0..ℓ_n", PAPER.length, "assumed: d_k = 2.08 m / 13 bodies; the paper "
                            "gives only the total length 2.08 m (section VI)"),
        "semi_y": _per_body("section semi-axis a along y_k", PAPER.semi_y, f"{_PAPER_VI} (small axis 2a = 13 cm, "
                            "along y_k)"),
        "semi_z": _per_body("section semi-axis b along z_k", PAPER.semi_z, f"{_PAPER_VI} (great axis 2b = 18 cm, "
                            "along z_k)"),
        "nose_length": Key("number", lambda cfg: PAPER.nose_length(_head_length(cfg)),
                           "c, head nose cap (half ellipsoid), 0 ≤ c ≤ ℓ_0; default ℓ_0 / 2", "m", low=0.0, **_SIZE,
                           source='assumed: half the head length; the paper says only "half of a spheroid"'),
        "density": _pos("ρ_b, body density", PAPER.density, "kg/m³", 'assumed: water; the paper\'s "rho equal to '
                        'one" only divides the torques by 1000', **_DENSITY),
    },
    "modules": MODULES,
    "environment": ENVIRONMENT,  # before the fluid: the fluid's density defaults by gravity
    "fluid": {
        "model": Key("string", PAPER.fluid, "fluid model: morison (the paper's, section V), another strip model "
                     "of eelsim.FLUID_MODELS, or none (vacuum)",
                     choices=(*(k for k, c in FLUID_MODELS.items() if issubclass(c, StripFluid)), "none"),
                     source="paper: section V (Morison strip model)"),
        "density": Key("number", _fluid_density, "ρ, fluid density; default robot.density when environment.gravity = "
                       "0 (it must equal it then: no buoyancy), else water's 1000, so a robot.density above it sinks",
                       "kg/m³", low=0.0, strict=True, **_DENSITY,
                       source="assumed: neutral buoyancy without gravity (the paper has none); water with gravity"),
        **{f"C{i}": _nonneg(doc, _field(StripFluid, f"C{i}"), source=_PAPER_VI, high=lim.MAX_COEFFICIENT,
                            why=lim.REASONS["coefficient"]) for i, doc in enumerate(_C_DOCS, 1)},
        "points": Key("integer", _field(StripFluid, "points"), "Gauss–Legendre points per body for the drag", low=1,
                      high=200, source="assumed: Gauss-Legendre points per body; 10 -> 20 moves p(20 s) by 3e-6 m "
                      "(docs/model.md §11.3)"),
        "drag": Key("boolean", _field(StripFluid, "drag"), "include the drag wrench (false: added mass only)",
                    source="paper: section V (drag and added mass)"),
    },
    "gait": {**WAVE, "waves": Key("tables", [], "superposed waves; each omitted key is taken from [gait]",
                                  schema=_WAVE_ENTRY),
             "manoeuvres": Key("tables", [], "joint offsets added to the waves, each ramped in at start (and out at "
                               "stop): turns, dives, rolls, timed one after another", schema=MANOEUVRE)},
    "simulation": {
        "duration": _pos("simulated time", _arg(simulate, "duration"), "s", "assumed: the paper does not state the "
                         "span of Fig. 5-6; 20 s = ramp + 5 periods"),
        "dt": _pos("time step (RK4) or output interval (adaptive methods)", _arg(simulate, "dt"), "s",
                   "assumed: RK4 step; dt = 10 ms moves p(20 s) by 1e-8 m (docs/model.md §14)"),
        "method": Key("string", _arg(simulate, "method"), "integrator", choices=INTEGRATORS,
                      source="assumed: the paper used Matlab/Simulink without naming the solver"),
        "record_every": Key("integer", 0, "keep every k-th step in the results (0: every step for dt ≥ 5 ms, "
                            "else at most 200 samples per second)", low=0, high=10**6,
                            source="assumed: 200 Hz resolves the 0.33 Hz gait and keeps a 100 s run at dt = 1 ms "
                            "near 100 MB; eelsim.simulate itself keeps every step"),
        "rtol": _pos("relative tolerance of the adaptive methods", _arg(simulate, "rtol"),
                     source="assumed: used only by the adaptive methods (RK45, DOP853, Radau, LSODA)", **_TOLERANCE),
        "atol": _pos("absolute tolerance of the adaptive methods", _arg(simulate, "atol"),
                     source="assumed: used only by the adaptive methods", **_TOLERANCE),
    },
    "output": {
        "dir": Key("string", "eelsim-out", "output directory (relative to the working directory)",
                   source="assumed: output folder, relative to the working directory"),
        "figures": Key("boolean", True, "draw the figures",
                       source="assumed: draw Fig. 5, Fig. 6 and the extra figures"),
        "snapshots": Key("integer", 6, "number of body snapshots in snapshots.png", low=0, high=100,
                         source="assumed: body outlines drawn in snapshots.png"),
        "dpi": Key("integer", 120, "figure resolution", low=20, high=1200, source="assumed: figure resolution"),
        "checkpoint_every": Key("number", 5.0, "simulated time between checkpoints (0: no checkpoint, no --resume; "
                                "else ≥ 0.1 s)", "s", low=0.0, high=1e6,
                                source="assumed: a checkpoint every 5 s of simulated time (for --resume)"),
    },
    "control": CONTROL,
}

# comments printed under a section's header in the preset
SECTION_NOTES = {
    "environment": (
        "gravity = 9.81 adds each body's weight and buoyancy (docs/model.md §21). The ballast is a point mass",
        "inside each of ballast_bodies (default: every body), at (ballast_y, ballast_z) in the section through",
        "the body's centre of buoyancy; it is part of the body's mass robot.density x V, so robot.density =",
        "fluid.density keeps the robot neutrally buoyant. A heavier robot: robot.density > fluid.density."),
    "control": (
        'type = "none" swims the prescribed [gait] (the paper). Any other type makes the swim torque-driven:',
        "the controller tracks [gait] (cpg: oscillators locked to it) and the forward dynamics integrates the",
        "joints. Gains kp, kd default by type (pd, cpg: 20 N m/rad, 0.5 N m s/rad; computed_torque: 100 1/s²,",
        "20 1/s); set them to override. Explicit RK4 limits PD gains: kd dt / (joint inertia) < 2.8."),
    "modules": (
        "The paper gives no leg geometry: every value here is the choice of docs/model.md §9.1. With only",
        "rod_length set, the other lengths and points follow it: crank_length = rod_length / sqrt(2),",
        "pivot1 = [-L, 0, -L/sqrt(2)], pivot2 = [-L, 0, L/sqrt(2)], platform_point1 = pivot1 + [L, crank, 0],",
        "platform_point2 = pivot2 + [L, crank, 0] (so each leg closes at home with its rod along x).",
        "Each key takes one value for every module or a list of n_modules values (module 1 first)."),
    "gait": (
        "For a 3-D gait, superpose waves; each omits what it takes from the keys above, e.g.",
        "  [[gait.waves]]", "  axis = \"yaw\"", "  [[gait.waves]]", "  axis = \"pitch\"", "  amplitude = 0.05"),
}


# --- cross-checks between keys --------------------------------------------------------------------

def _check_per_body(cfg):
    r = cfg["robot"]
    nb = r["n_modules"] + 1
    for name in ("length", "semi_y", "semi_z"):
        v = r[name]
        if isinstance(v, list) and len(v) != nb:
            raise ConfigError(f"robot.{name}: expected one number or a list of n_modules + 1 = {nb} values "
                              f"(one per body, head first), got a list of {len(v)}", key=f"robot.{name}", value=v)
    head = _head_length(cfg)
    if r["nose_length"] > head:
        raise ConfigError(f"robot.nose_length: expected 0 ≤ c ≤ the head length {head:g} m, got {r['nose_length']!r}",
                          key="robot.nose_length", value=r["nose_length"])


def _check_fluid(cfg):
    f, rho_b = cfg["fluid"], cfg["robot"]["density"]
    if f["model"] != "none" and cfg["environment"]["gravity"] == 0.0 and \
            not math.isclose(f["density"], rho_b, rel_tol=1e-12):
        raise ConfigError(f"fluid.density: expected the robot density {rho_b:g} kg/m³ (with environment.gravity = 0 "
                          f"there is no buoyancy, so the robot must be neutrally buoyant), got {f['density']!r}",
                          key="fluid.density", value=f["density"])


def _check_time(cfg):
    s = cfg["simulation"]
    if s["dt"] > s["duration"]:
        raise ConfigError(f"simulation.dt: expected a step ≤ simulation.duration = {s['duration']:g} s, "
                          f"got {s['dt']!r}", key="simulation.dt", value=s["dt"])
    steps = s["duration"] / s["dt"]
    if not steps <= MAX_STEPS + 0.5:
        raise ConfigError(f"simulation.duration: {s['duration']:g} s at simulation.dt = {s['dt']:g} s is {steps:.3g} "
                          f"steps, more than the cap of {MAX_STEPS:.0e} steps", key="simulation.duration",
                          value=s["duration"])
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise ConfigError(f"simulation.dt: expected a step that divides simulation.duration = {s['duration']:g} s into "
                          f"whole steps, got {s['dt']!r} ({steps:.6g} steps)", key="simulation.dt", value=s["dt"])
    ck = cfg["output"]["checkpoint_every"]
    if 0 < ck < MIN_CHECKPOINT:
        raise ConfigError(f"output.checkpoint_every: expected 0 (no checkpoints) or ≥ {MIN_CHECKPOINT:g} s of "
                          f"simulated time, got {ck!r}", key="output.checkpoint_every", value=ck)


def is_list_per_module(name, value) -> bool:
    return isinstance(value, list) if MODULES[name].kind == "numbers" else per_module(value)


def module_geometries(cfg) -> tuple:
    """One ModuleGeometry per module from [modules], or () when the legs are not modelled."""
    return geometries(cfg, is_list_per_module)


def _check_modules(cfg):
    n = cfg["robot"]["n_modules"]
    for name, value in cfg["modules"].items():
        if name in MODULES and MODULES[name].kind in ("numbers", "vectors", "motors") and \
                is_list_per_module(name, value) and len(value) != n:
            raise ConfigError(f"modules.{name}: expected one value for every module or a list of robot.n_modules = "
                              f"{n} values (one per module, module 1 first), got a list of {len(value)}",
                              key=f"modules.{name}", value=value)


def _check_geometry(cfg):
    module_geometries(cfg)  # the legs must close and be regular at home (ModuleGeometry's checks)


def _check_envelope(cfg):
    """|A| e^{αs} ≤ 2π rad up to the tail s = L, for every wave driven (else it overflows or spins joints)."""
    r, g = cfg["robot"], cfg["gait"]
    L = sum(r["length"]) if isinstance(r["length"], list) else r["length"] * (r["n_modules"] + 1)
    waves = [("gait", g)] if not g["waves"] else [(f"gait.waves[{i}]", w) for i, w in enumerate(g["waves"])]
    for path, w in waves:
        env = lim.envelope_exceeded(w["amplitude"], w["alpha"], L)
        if env is not None:
            raise ConfigError(f"{path}.alpha: the wave envelope |A| e^(α s) reaches {env:.4g} rad at the tail (s = "
                              f"{L:.4g} m, {path}.amplitude = {w['amplitude']:g}), expected ≤ 2π rad "
                              f"({lim.REASONS['angle']}); lower {path}.alpha or {path}.amplitude",
                              key=f"{path}.alpha", value=w["alpha"])


CHECKS: list[Callable[[dict], None]] = [_check_per_body, _check_modules, _check_geometry, _check_fluid, _check_time,
                                        _check_envelope, check_manoeuvres, check_control, check_environment]



# --- resolving ------------------------------------------------------------------------------------

def merge_tables(base: dict, over: dict) -> dict:
    """``base`` with ``over`` laid on top, table by table (a new dict; neither is changed)."""
    out = dict(base)
    for k, v in over.items():
        out[k] = merge_tables(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def resolve_config(raw: dict, overrides: dict | None = None) -> dict:
    """Validate a config (nested dict, as read from TOML) and fill every default.

    ``overrides`` (same nesting, e.g. ``{"simulation": {"dt": 0.01}}``) win over ``raw``. The result
    is a plain dict of plain values (float, int, bool, str, lists), safe to dump to JSON or TOML;
    resolving it again returns an equal dict.
    """
    if not isinstance(raw, dict):
        raise ConfigError(f"config: expected a table of sections, got {show(raw)}")
    if overrides:
        raw = merge_tables(raw, overrides)
    for name in raw:
        if name not in SCHEMA:
            sections = [f"{s}.{k}" for s, keys in SCHEMA.items() for k in keys if k == name]
            if sections:  # a key put outside its section
                raise ConfigError(f"{name}: unknown top-level key; did you mean {sections[0]} (key {name} in "
                                  f"section [{sections[0].split('.')[0]}])?", key=name)
            unknown("", name, list(SCHEMA))
    cfg: dict = {}
    for name, schema in SCHEMA.items():
        cfg[name] = section(name, raw.get(name, {}), schema, cfg, MOVED)
    for check in CHECKS:
        check(cfg)
    return cfg
