"""Absurd magnitudes are refused in one line that names the key or argument, the value and the rule,
never an overflow, an internal error or a MemoryError later (eelsim.core.limits has the bounds)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import eelsim
from eelsim import cli
from eelsim.config import SCHEMA, load_config, model_from_config, resolve_config
from eelsim.config.values import bounds
from eelsim.core import limits
from eelsim.errors import ConfigError
from eelsim.robot.gait import FunctionGait, GaitSum, SampledGait, TravellingWave

NUMERIC = ("number", "integer", "numbers", "vectors", "motors")
# bounded by the run's step count and memory estimate (not here): only their nan/inf handling is tested
STEPS_AND_MEMORY = {"robot.n_modules", "simulation.duration", "simulation.dt", "simulation.record_every",
                    "output.checkpoint_every"}


def _numeric_keys():
    """(TOML table header, dotted path of the value, key name, Key) of every numeric key of the schema."""
    for sec, keys in SCHEMA.items():
        for name, key in keys.items():
            if key.kind == "tables":
                for sub, k in key.schema.items():
                    if k.kind in NUMERIC:
                        yield f"[[{sec}.{name}]]", f"{sec}.{name}[0].{sub}", sub, k
            elif key.kind in NUMERIC:
                yield f"[{sec}]", f"{sec}.{name}", name, key


def _toml(v) -> str:
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return repr(v)


def _cases():
    for head, path, name, key in _numeric_keys():
        absurd = [math.nan, math.inf, -math.inf]
        if path not in STEPS_AND_MEMORY:
            absurd += [10**19, -(10**19), 1e300] if key.kind == "integer" else [1e300, -1e300, 1e19]
        for v in absurd:
            yield pytest.param(head, path, name, key, v, id=f"{path}={_toml(v)}")


def _run_config(tmp_path, capsys, text):
    f = tmp_path / "c.toml"
    f.write_text(text, encoding="utf-8")
    status = cli.main(["config", str(f)])
    return status, capsys.readouterr().err.strip().splitlines()


def _refusal(tmp_path, text) -> ConfigError:
    f = tmp_path / "c.toml"
    f.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_config(f)
    return info.value


def _same(a, b) -> bool:
    return (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)) or a == b


@pytest.mark.parametrize("head, path, name, key, value", list(_cases()))
def test_an_absurd_value_of_any_numeric_key_is_refused_naming_the_key_the_value_and_the_bound(
        tmp_path, head, path, name, key, value):
    one = f"[{_toml(value)}, 0.0, 0.0]" if key.kind == "vectors" else _toml(value)
    exc = _refusal(tmp_path, f"{head}\n{name} = {one}\n")
    assert exc.key == (f"{path}[0]" if key.kind == "vectors" else path)
    assert _same(exc.value, value), (exc.value, value)
    assert bounds(key) in str(exc) and "\n" not in str(exc), str(exc)  # the allowed range, in one line


@pytest.mark.parametrize("text, where, value", [
    ("[robot]\nlength = nan\n", "robot.length", "nan"),
    ("[fluid]\nC2 = 1e300\n", "fluid.C2", "1e+300"),
    ("[robot]\nn_modules = inf\n", "robot.n_modules", "inf"),
    ("[modules]\npivot1 = [1e300, 0.0, 0.0]\n", "modules.pivot1[0]", "1e+300"),
    ("[[gait.waves]]\namplitude = -1e19\n", "gait.waves[0].amplitude", "-1e+19"),
])
def test_the_command_line_prints_a_refusal_in_one_line(tmp_path, capsys, text, where, value):
    status, err = _run_config(tmp_path, capsys, text)
    assert status == 2 and len(err) == 1, err
    assert err[0].startswith(f"eelsim: error: {where}: ") and err[0].endswith(f"got {value}"), err[0]


def test_every_numeric_key_has_an_upper_bound_or_is_left_to_the_step_and_memory_bounds():
    unbounded = [p for _, p, _, k in _numeric_keys() if k.high is None and p not in STEPS_AND_MEMORY]
    assert unbounded == []
    why = [p for _, p, _, k in _numeric_keys() if k.why == "" and k.kind != "integer" and p not in STEPS_AND_MEMORY]
    assert why == []  # every plausibility bound says why it is where it is


def test_the_reason_is_shown_beyond_the_plausibility_bound_only(tmp_path, capsys):
    _, err = _run_config(tmp_path, capsys, "[robot]\nlength = 1e3\n")
    assert "≤ 100 [m] (a body or leg longer than 100 m is no eel robot" in err[0] and "got 1000.0" in err[0]
    _, err = _run_config(tmp_path, capsys, "[robot]\nlength = -1.0\n")
    assert "no eel robot" not in err[0]


def test_a_huge_toml_integer_is_refused_without_overflow(tmp_path, capsys):
    status, err = _run_config(tmp_path, capsys, f"[fluid]\nC2 = {10**400}\n")
    assert status == 2 and len(err) == 1 and err[0].startswith("eelsim: error: fluid.C2: expected")
    assert "an integer of 401 digits" in err[0]


@pytest.mark.parametrize("text, key", [
    ("[gait]\nalpha = 50.0\n", "gait.alpha"),
    ("[gait]\namplitude = 2.0\n", "gait.alpha"),  # 2 e^{0.8 · 2.08} = 10.6 rad at the tail
    ("[robot]\nlength = 10.0\n", "gait.alpha"),  # 0.2 e^{0.8 · 130} at the tail of a 130 m robot
    ("[[gait.waves]]\naxis = \"yaw\"\n[[gait.waves]]\naxis = \"pitch\"\nalpha = 20.0\n", "gait.waves[1].alpha"),
])
def test_a_wave_envelope_beyond_a_full_turn_names_alpha(tmp_path, capsys, text, key):
    status, err = _run_config(tmp_path, capsys, text)
    assert status == 2 and len(err) == 1 and err[0].startswith(f"eelsim: error: {key}: the wave envelope"), err


def test_simulate_refuses_before_running_or_writing(tmp_path, capsys):
    f = tmp_path / "c.toml"
    f.write_text("[robot]\nsemi_y = 1e200\n", encoding="utf-8")
    assert cli.main(["simulate", str(f), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("eelsim: error: robot.semi_y: expected"), err
    assert not (tmp_path / "out").exists()


def test_large_but_plausible_robots_are_accepted():
    cfg = resolve_config({"robot": {"length": 5.0, "semi_y": 1.0, "semi_z": 2.0, "density": 1.0e4},
                          "fluid": {"density": 1.0e4, "C2": 50.0},
                          "gait": {"alpha": 0.0, "amplitude": 1.0, "period": 600.0, "wavelength": 100.0}})
    m = model_from_config(cfg)
    assert np.all(np.isfinite(m.inertia_total)) and m.total_length == pytest.approx(65.0)
    assert load_config(None)["gait"]["alpha"] == 0.8  # the paper preset is inside every bound


# --- the Python API -------------------------------------------------------------------------------

@pytest.mark.parametrize("kw, name", [
    (dict(length=1e300), "length"), (dict(length=[0.16] * 12 + [1e19]), r"length\[12\]"),
    (dict(semi_y=1e300), "semi_y"), (dict(semi_z=1e200), "semi_z"), (dict(density=1e300), "density"),
    (dict(density=1e300, fluid=None), "density"), (dict(leg_length=1e300), "leg_length"),
    (dict(nose_length=1e300), "nose_length"), (dict(C2=1e300), r"fluid\.C2"), (dict(C5=-1e300), r"fluid\.C5"),
    (dict(points=10**19), r"fluid\.points"),
])
def test_paper_model_refuses_absurd_magnitudes_by_name(kw, name):
    with pytest.raises(ValueError, match=rf"^{name}: expected "):
        eelsim.paper_model(**kw)


@pytest.mark.parametrize("kw, name", [
    (dict(rod_length=1e300), "rod_length"), (dict(crank_length=1e19), "crank_length"),
    (dict(pivot1=(1e300, 0.0, 0.0)), "pivot1"), (dict(platform_point2=(0.0, -1e300, 0.0)), "platform_point2"),
    (dict(rotor_inertia=1e300), "rotor_inertia"), (dict(coulomb_friction=(0.0, 1e19, 0.0)), "coulomb_friction"),
    (dict(viscous_friction="x"), "viscous_friction"),
])
def test_module_geometry_refuses_absurd_magnitudes_by_name(kw, name):
    with pytest.raises(ValueError, match=rf"^ModuleGeometry\.{name}: expected "):
        eelsim.ModuleGeometry(**kw)


def test_build_model_refuses_absurd_magnitudes_by_name():
    with pytest.raises(ValueError, match=r"^lengths\[1\]: expected a value > 0 and ≤ 100 \[m\] \(.*\), got 1e\+300$"):
        eelsim.build_model([0.1, 1e300], 0.05, 0.05)
    with pytest.raises(ValueError, match=r"^density: expected a value > 0 and ≤ 100000 \[kg/m³\]"):
        eelsim.build_model([0.1, 0.1], 0.05, 0.05, density=1e19)


@pytest.mark.parametrize("field", ["amplitude", "alpha", "wavelength", "period", "ramp_time", "phase"])
@pytest.mark.parametrize("value", [1e300, -1e300, 1e19, math.nan, math.inf])
def test_travelling_wave_refuses_absurd_magnitudes_by_name(field, value):
    with pytest.raises(ValueError, match=rf"^gait\.{field}: expected a finite number .*, got "):
        TravellingWave(**{field: value})


@pytest.mark.parametrize("field, value, kind", [
    ("period", "3", ValueError), ("amplitude", None, ValueError), ("alpha", 1j, TypeError), ("phase", True, ValueError),
    ("axis", 3, TypeError), ("axis", "sideways", ValueError),
])
def test_travelling_wave_checks_every_field(field, value, kind):
    with pytest.raises(kind, match=rf"^gait\.{field}: expected "):
        TravellingWave(**{field: value})


def test_travelling_wave_stores_plain_floats():
    w = TravellingWave(amplitude=np.float64(0.3), period=3)
    assert type(w.amplitude) is float and type(w.period) is float and w == TravellingWave(amplitude=0.3)


def test_a_wave_envelope_past_a_full_turn_is_refused_on_both_backends():
    model = eelsim.paper_model(leg_length=None)
    wave = TravellingWave(alpha=50.0)  # 0.2 e^{50 · 2.08} ≈ 3e44 rad at the tail
    for call in (lambda: wave.evaluate(1.0, model), lambda: wave.angles([1.0], model)):
        with pytest.raises(ValueError, match=r"^gait\.alpha: the wave envelope .* expected ≤ 2π rad"):
            call()
    from eelsim.fast.pack.laws import pack_law

    with pytest.raises(ValueError, match=r"^gait\.alpha: the wave envelope"):
        pack_law(GaitSum((TravellingWave(), wave)), model)


@pytest.mark.parametrize("laws, kind", [((), ValueError), ([], ValueError), (TravellingWave(), TypeError),
                                        ("ab", TypeError), ((TravellingWave(), 3), TypeError)])
def test_gait_sum_checks_its_laws(laws, kind):
    with pytest.raises(kind, match=r"^GaitSum\.laws(\[1\])?: expected "):
        GaitSum(laws)


@pytest.mark.parametrize("fn", [None, 3, "t"])
def test_function_gait_needs_a_function(fn):
    with pytest.raises(TypeError, match=r"^FunctionGait\.fn: expected a function"):
        FunctionGait(fn)


T8 = np.linspace(0.0, 1.0, 8)


@pytest.mark.parametrize("args, kw, name, kind", [
    (("abc", np.zeros((8, 2, 3))), {}, "t", ValueError),
    ((T8, "x"), {}, "theta", ValueError),
    ((T8, np.zeros((8, 2, 3)) + 0.1j), {}, "theta", TypeError),
    ((T8, np.zeros((8, 0, 3))), {}, "theta", ValueError),
    ((T8, np.zeros((7, 2, 3))), {}, "theta", ValueError),
    ((T8, np.full((8, 2, 3), 1e300)), {}, "theta", ValueError),
    ((T8[::-1], np.zeros((8, 2, 3))), {}, "t", ValueError),
    ((np.r_[T8[:7], np.nan], np.zeros((8, 2, 3))), {}, "t", ValueError),
    ((T8[:4], np.zeros((4, 2, 3))), {}, "t", ValueError),
    ((np.linspace(0.0, 1e-300, 8), np.ones((8, 2, 3))), {}, "t", ValueError),  # Θ̈ would overflow
    ((T8, np.zeros((8, 2, 3))), {"degree": 2.5}, "degree", ValueError),
    ((T8, np.zeros((8, 2, 3))), {"degree": 1}, "degree", ValueError),
    ((T8, np.zeros((8, 2, 3))), {"degree": True}, "degree", ValueError),
    ((T8, np.zeros((8, 2, 3))), {"degree": 10**19}, "t", ValueError),
])
def test_sampled_gait_checks_its_arguments(args, kw, name, kind):
    with pytest.raises(kind, match=rf"^SampledGait\.{name}: expected |^SampledGait\.{name}: the samples"):
        SampledGait(*args, **kw)


def test_limits_keep_the_largest_plausible_products_finite():
    L, rho = limits.MAX_LENGTH, limits.MAX_DENSITY
    inertia = rho * math.pi * L * L * L * (L * L)  # ρ π a b ℓ · ℓ² with every length at its bound
    omega2 = (2 * math.pi / limits.MIN_PERIOD) ** 2
    assert math.isfinite(inertia * limits.MAX_COEFFICIENT * omega2 * limits.MAX_ANGLE) and inertia < 1e20
    assert limits.envelope_exceeded(0.2, 100.0, 1e6) == math.inf  # in logarithms: no OverflowError
    assert limits.envelope_exceeded(0.2, 0.8, 2.08) is None and limits.envelope_exceeded(0.2, -100.0, 50.0) is None
