"""Config files: schema validation, error messages with key paths, the paper preset."""

import re
import tomllib

import numpy as np
import pytest

import eelsim
from eelsim import config as C
from eelsim.errors import ConfigError


def _load(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return C.load_config(path)


def _error(tmp_path, text) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        _load(tmp_path, text)
    return info.value


# --- validation: each message names the key path, the bad value and what is allowed -------------

@pytest.mark.parametrize("text, key, shows", [
    ("[robot]\nlenght = 0.2\n", "robot.lenght", ['did you mean "length"', "allowed in [robot]"]),
    ("[fluid]\nC8 = 1.0\n", "fluid.C8", ["unknown key", "C1"]),
    ("[roboot]\nn_modules = 3\n", "roboot", ['did you mean "robot"']),
    ("duration = 3.0\n", "duration", ["simulation.duration"]),
    ("[fluid]\nC2 = \"1\"\n", "fluid.C2", ['"1" (a string)', "finite number ≥ 0"]),
    ("[fluid]\nC2 = true\n", "fluid.C2", ["true (a boolean)", "finite number ≥ 0"]),
    ("[fluid]\nC3 = nan\n", "fluid.C3", ["nan"]),
    ("[simulation]\nduration = inf\n", "simulation.duration", ["inf", "> 0 [s]"]),
    ("[simulation]\ndt = -0.01\n", "simulation.dt", ["-0.01", "> 0 [s]"]),
    ("[simulation]\ndt = 0.0\n", "simulation.dt", ["0.0", "> 0"]),
    ("[simulation]\ndt = 0.03\n", "simulation.dt", ["0.03", "whole steps"]),
    ("[simulation]\nduration = 0.1\ndt = 0.2\n", "simulation.dt", ["0.2", "≤ simulation.duration"]),
    ("[simulation]\nmethod = \"rk5\"\n", "simulation.method", ['"rk5"', "rk4", "did you mean"]),
    ("[simulation]\nrecord_every = 1.5\n", "simulation.record_every", ["1.5", "an integer ≥ 0 and ≤ 1e+06"]),
    ("[robot]\nlength = 0.0\n", "robot.length", ["0.0", "> 0 and ≤ 100 [m], got"]),
    ("[robot]\nlength = [0.1, 0.2]\n", "robot.length", ["13 values", "a list of 2"]),
    ("[robot]\nn_modules = 3\nlength = [0.1, 0.2, -1, 0.1]\n", "robot.length[2]", ["-1", "> 0"]),
    ("[robot]\ndensity = -1000\n", "robot.density", ["-1000", "> 0 and ≤ 100000 [kg/m³], got"]),
    ("[robot]\nsemi_y = 0\n", "robot.semi_y", ["> 0 and ≤ 100 [m]"]),
    ("[robot]\nn_modules = 0\n", "robot.n_modules", ["0", "≥ 1"]),
    ("[robot]\nn_modules = 12.0\n", "robot.n_modules", ["12.0", "an integer"]),
    ("[robot]\nnose_length = 0.2\n", "robot.nose_length", ["0.2", "head length 0.16"]),
    ("[modules]\nlegs = 1\n", "modules.legs", ["true or false", "1"]),
    ("[robot]\nlegs = false\n", "robot.legs", ["moved to modules.legs", "[modules]"]),
    ("[robot]\nleg_length = 0.1\n", "robot.leg_length", ["moved to modules.rod_length"]),
    ("[modules]\nopposed = \"alternating\"\n", "modules.opposed", ['did you mean "alternate"']),
    ("[modules]\nrod_length = 0\n", "modules.rod_length", ["> 0 and ≤ 100 [m]"]),
    ("[modules]\nrod_length = [0.06, 0.06]\n", "modules.rod_length", ["robot.n_modules = 12", "a list of 2"]),
    ("[robot]\nn_modules = 4\n[modules]\nrod_length = [0.06, 0.06, -0.1, 0.06]\n", "modules.rod_length[2]",
     ["-0.1", "> 0 and ≤ 100 [m]"]),
    ("[robot]\nn_modules = 4\n[modules]\ncrank_length = [0.04, 0.04, 0.04]\n", "modules.crank_length",
     ["robot.n_modules = 4", "a list of 3"]),
    ("[modules]\npivot1 = 0.5\n", "modules.pivot1", ["3-vector [x, y, z]", "0.5"]),
    ("[modules]\npivot1 = [0.1, 0.2]\n", "modules.pivot1", ["3-vector", "a list of 2"]),
    ("[modules]\npivot2 = [-0.06, 0.0, inf]\n", "modules.pivot2[2]", ["inf"]),
    ("[robot]\nn_modules = 2\n[modules]\npivot1 = [[-0.06, 0, -0.04], [-0.06, 0]]\n", "modules.pivot1[1]",
     ["3-vector", "a list of 2"]),
    ("[robot]\nn_modules = 2\n[modules]\nplatform_point1 = [[0, 0.04, -0.04]]\n", "modules.platform_point1",
     ["robot.n_modules = 2", "a list of 1"]),
    ("[modules]\nrotor_inertia = -1e-5\n", "modules.rotor_inertia", ["-1e-05", "≥ 0 and ≤ 1000 [kg m²]"]),
    ("[modules]\nviscous_friction = [0.1, 0.2, 0.3, 0.4]\n", "modules.viscous_friction",
     ["a number, a 3-vector [motor 1, motor 2, motor 3]", "a list of 4"]),
    ("[robot]\nn_modules = 2\n[modules]\ncoulomb_friction = [[0, 0, 0], [0, -0.1, 0]]\n",
     "modules.coulomb_friction[1][1]", ["-0.1", "≥ 0 and ≤ 1e+06 [N m]"]),
    ("[modules]\ncoulomb_friction = \"none\"\n", "modules.coulomb_friction", ['"none" (a string)']),
    ("[fluid]\ndensity = 1025.0\n", "fluid.density", ["1025.0", "robot density 1000"]),
    ("[fluid]\nmodel = \"morrison\"\n", "fluid.model", ['did you mean "morison"']),
    ("[fluid]\npoints = 0\n", "fluid.points", ["0", "≥ 1 and ≤ 200"]),
    ("robot = 3\n", "robot", ["expected a table"]),
    ("[gait]\naxis = \"yew\"\n", "gait.axis", ['did you mean "yaw"']),
    ("[gait]\n[[gait.waves]]\naxis = \"pitch\"\n[[gait.waves]]\namp = 0.1\n", "gait.waves[1].amp",
     ['did you mean "amplitude"']),
    ("[gait]\n[[gait.waves]]\nperiod = -3.0\n", "gait.waves[0].period", ["-3.0", "≥ 0.001 and ≤ 1e+06 [s]"]),
    ("[output]\nsnapshots = -1\n", "output.snapshots", ["-1", "≥ 0"]),
])
def test_bad_value_names_key_value_and_rule(tmp_path, text, key, shows):
    err = _error(tmp_path, text)
    msg = str(err)
    assert msg.startswith(key + ":"), msg
    assert err.key == key
    for s in shows:
        assert s in msg, (s, msg)
    assert "\n" not in msg


def test_config_error_is_a_value_error(tmp_path):
    assert isinstance(_error(tmp_path, "[fluid]\nC2 = -1.0\n"), ValueError)


def test_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(ConfigError, match=re.escape(f"{path}: config file not found")):
        C.load_config(path)


def test_directory_instead_of_file(tmp_path):
    with pytest.raises(ConfigError, match="is a directory"):
        C.load_config(tmp_path)


def test_malformed_toml_gives_line_and_column(tmp_path):
    with pytest.raises(ConfigError) as info:
        _load(tmp_path, "[robot]\nn_modules = 3\nlength = \n")
    msg = str(info.value)
    assert "c.toml: malformed TOML" in msg and "line 3, column 10" in msg, msg


def test_duplicate_key_is_malformed(tmp_path):
    with pytest.raises(ConfigError, match=r"malformed TOML: .*line 3"):
        _load(tmp_path, "[fluid]\nC1 = 0.01\nC1 = 0.02\n")


def test_not_utf8(tmp_path):
    path = tmp_path / "latin.toml"
    path.write_bytes(b"# \xe9\n[robot]\n")
    with pytest.raises(ConfigError, match="malformed TOML: not UTF-8"):
        C.load_config(path)


# --- resolution ------------------------------------------------------------------------------

def test_empty_file_is_the_preset(tmp_path):
    assert _load(tmp_path, "") == C.load_config(None) == C.load_preset("paper") == C.resolve_config({})


def test_integers_accepted_for_floats_and_converted(tmp_path):
    cfg = _load(tmp_path, "[fluid]\nC2 = 2\n[simulation]\nduration = 1\ndt = 0.5\n")
    assert cfg["fluid"]["C2"] == 2.0 and isinstance(cfg["fluid"]["C2"], float)
    assert cfg["simulation"]["duration"] == 1.0


def test_computed_defaults(tmp_path):
    cfg = _load(tmp_path, "[robot]\nn_modules = 2\nlength = [0.3, 0.1, 0.1]\ndensity = 1.0\n")
    assert cfg["robot"]["nose_length"] == 0.15  # half the head length
    assert cfg["fluid"]["density"] == 1.0  # follows the robot density


def test_vacuum_ignores_fluid_density(tmp_path):
    cfg = _load(tmp_path, "[fluid]\nmodel = \"none\"\ndensity = 1.0\n")
    assert C.model_from_config(cfg).fluid is None


def test_resolve_is_idempotent_and_dump_round_trips(tmp_path):
    cfg = _load(tmp_path, "[robot]\nn_modules = 2\nlength = [0.2, 0.1, 0.1]\n[modules]\nlegs = false\n"
                          "rod_length = [0.06, 0.08]\nrotor_inertia = [[1e-5, 2e-5, 0], [0, 0, 3e-5]]\n"
                          "[gait]\nperiod = 2.0\n[[gait.waves]]\n[[gait.waves]]\naxis = \"pitch\"\namplitude = 0.05\n"
                          "[output]\ndir = \"out \\\"quoted\\\" dir\"\n")
    assert C.resolve_config(cfg) == cfg
    assert C.resolve_config(tomllib.loads(C.dump_toml(cfg))) == cfg


def test_overrides_win_and_are_validated():
    cfg = C.load_config(None, {"simulation": {"duration": 1.0, "dt": 0.01}})
    assert (cfg["simulation"]["duration"], cfg["simulation"]["dt"]) == (1.0, 0.01)
    with pytest.raises(ConfigError, match=r"^simulation\.dt: .*got -1\.0"):
        C.load_config(None, {"simulation": {"dt": -1.0}})


def test_waves_inherit_from_gait_and_sum(tmp_path):
    cfg = _load(tmp_path, "[robot]\nn_modules = 4\n[gait]\nperiod = 2.0\nramp_time = 0.0\n"
                          "[[gait.waves]]\n[[gait.waves]]\naxis = \"pitch\"\namplitude = 0.05\nperiod = 4.0\n")
    waves = cfg["gait"]["waves"]
    assert waves[0]["period"] == 2.0 and waves[0]["axis"] == "yaw" and waves[1]["period"] == 4.0
    assert C.gait_period(cfg) == 4.0
    model = C.model_from_config(cfg)
    m = C.gait_from_config(cfg).evaluate(0.7, model)
    yaw = eelsim.TravellingWave(period=2.0, ramp_time=0.0).evaluate(0.7, model)
    pitch = eelsim.TravellingWave(period=4.0, ramp_time=0.0, axis="pitch", amplitude=0.05).evaluate(0.7, model)
    np.testing.assert_array_equal(m.theta, yaw.theta + pitch.theta)
    assert np.any(m.theta[:, 1] != 0) and np.any(m.theta[:, 2] != 0)


def test_sim_options_are_simulate_keywords():
    opts = C.sim_options(C.load_config(None))
    assert opts == {"duration": 20.0, "dt": 0.005, "method": "rk4", "record_every": 1, "rtol": 1e-9, "atol": 1e-12}


def test_schema_markdown_lists_every_key():
    table = C.schema_markdown()
    for section, keys in C.SCHEMA.items():
        for name in keys:
            assert f"`{section}.{name}`" in table


# --- the paper preset ------------------------------------------------------------------------

def test_preset_model_equals_paper_model():
    a, b = C.model_from_config(C.load_config(None)), eelsim.paper_model()
    for name in ("lengths", "semi_y", "semi_z", "density", "mass", "first_moment", "inertia", "rigid_inertia",
                 "inertia_total"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)  # same code path: exact
    assert a.nose_length == b.nose_length == 0.08
    assert a.fluid == b.fluid  # Morison(density=1000, C1=0.01, C2..C7=1, points=10, drag=True)
    np.testing.assert_array_equal(a.fluid_terms.added_inertia, b.fluid_terms.added_inertia)
    np.testing.assert_array_equal(a.fluid_terms.c_lin, b.fluid_terms.c_lin)
    assert a.modules == b.modules and len(a.modules) == 12
    assert abs(a.total_mass - 37.7368) < 5e-5  # docs/model.md §12
    assert C.gait_from_config(C.load_config(None)) == eelsim.TravellingWave()


def test_preset_lists_every_key_and_marks_its_source():
    # every key is set, except the leg lengths and points computed from rod_length: those are named in a
    # comment with their formula, so that changing rod_length alone rescales the whole leg
    text = C.preset_text("paper")
    raw = tomllib.loads(text)
    comments = "\n".join(line for line in text.splitlines() if line.startswith("#"))
    for section, keys in C.SCHEMA.items():
        listed = {k for k, key in keys.items() if key.kind != "tables"}
        computed = listed - set(raw[section])
        assert set(raw[section]) <= listed, section
        assert all(callable(keys[k].default) and k in comments for k in computed), (section, computed)
    assert set(C.SCHEMA["modules"]) - set(raw["modules"]) == {"crank_length", "pivot1", "pivot2", "platform_point1",
                                                              "platform_point2"}
    for line in text.splitlines():
        if re.match(r"^\w+ = ", line):
            assert re.search(r"# (paper: section [IVX]+|assumed: \S)", line), line


# --- [modules]: the leg geometry ----------------------------------------------------------------

def test_modules_default_is_the_notes_geometry_scaled_by_rod_length(tmp_path):
    from eelsim.mechanism import ModuleGeometry

    cfg = _load(tmp_path, "[robot]\nn_modules = 3\n[modules]\nrod_length = 0.1\n")
    m = cfg["modules"]
    r = 0.1 / np.sqrt(2.0)
    assert m["crank_length"] == r and m["pivot1"] == [-0.1, 0.0, -r] and m["platform_point2"] == [0.0, r, r]
    assert C.model_from_config(cfg).modules == (ModuleGeometry(rod_length=0.1),) * 3  # docs/model.md §9.1, exact


def test_modules_per_module_lists_and_per_motor_values(tmp_path):
    from eelsim.mechanism import ModuleGeometry

    cfg = _load(tmp_path, "[robot]\nn_modules = 3\n[modules]\nrod_length = [0.05, 0.06, 0.07]\n"
                          "rotor_inertia = [1e-5, 2e-5, 3e-5]\n"
                          "viscous_friction = [[0.1, 0.1, 0.1], [0, 0.2, 0], [0, 0, 0.3]]\n"
                          "coulomb_friction = 0.01\n")
    assert cfg["modules"]["pivot1"] == [[-L, 0.0, -L / np.sqrt(2.0)] for L in (0.05, 0.06, 0.07)]
    want = tuple(ModuleGeometry(rod_length=L, rotor_inertia=(1e-5, 2e-5, 3e-5), viscous_friction=fv,
                                coulomb_friction=0.01)
                 for L, fv in zip((0.05, 0.06, 0.07), ((0.1, 0.1, 0.1), (0, 0.2, 0), (0, 0, 0.3)), strict=True))
    assert C.model_from_config(cfg).modules == want
    assert C.resolve_config(tomllib.loads(C.dump_toml(cfg))) == cfg


def test_opposed_alternate_gives_opposed_geometries(tmp_path):
    from eelsim.mechanism import module_geometries

    cfg = _load(tmp_path, "[robot]\nn_modules = 5\n[modules]\nopposed = \"alternate\"\n")
    modules = C.model_from_config(cfg).modules
    assert modules == module_geometries(5, alternate_opposition=True)
    assert [g.opposed for g in modules] == [False, True, False, True, False]  # modules 2 and 4, paper section II


def test_legs_false_builds_no_leg_model(tmp_path):
    cfg = _load(tmp_path, "[robot]\nn_modules = 2\n[modules]\nlegs = false\n")
    assert C.model_from_config(cfg).modules == ()


def test_explicit_geometry_keys_reach_the_module(tmp_path):
    # a crank of 0.05 with pivots at z = ∓0.03: the platform points follow (A_i + (L, crank, 0)) and close
    cfg = _load(tmp_path, "[robot]\nn_modules = 2\n[modules]\ncrank_length = 0.05\n"
                          "pivot1 = [-0.06, 0.0, -0.03]\npivot2 = [-0.06, 0.0, 0.03]\n")
    np.testing.assert_allclose(cfg["modules"]["platform_point1"], [0.0, 0.05, -0.03], rtol=0, atol=1e-17)
    g = C.model_from_config(cfg).modules[1]
    assert (g.crank_length, g.pivot2) == (0.05, (-0.06, 0.0, 0.03))


@pytest.mark.parametrize("text, key, shows", [
    # leg 1 of every module: a platform point 1 cm off the closing one
    ("[modules]\nplatform_point1 = [0.01, 0.0424264068711929, -0.0424264068711929]\n", "modules.platform_point1",
     ["module 1: leg 1 does not close at home", "rod_length = 0.06"]),
    # only module 2 of 3 is wrong: the list index names it
    ("[robot]\nn_modules = 3\n[modules]\nplatform_point2 = [[0, 0.0424264068711929, 0.0424264068711929], "
     "[0, 0.05, 0.0424264068711929], [0, 0.0424264068711929, 0.0424264068711929]]\n", "modules.platform_point2[1]",
     ["module 2: leg 2 does not close at home"]),
    # a rod perpendicular to the crank's motion at home: singular
    ("[modules]\nplatform_point1 = [-0.06, -0.0175735931288071, -0.0424264068711929]\n", "modules.platform_point1",
     ["module 1: leg 1 is singular at home"]),
])
def test_geometry_errors_are_config_errors_with_the_key(tmp_path, text, key, shows):
    err = _error(tmp_path, text)  # raised when the file is loaded, before any model is built
    msg = str(err)
    assert msg.startswith(key + ": ") and err.key == key, msg
    assert "ModuleGeometry" not in msg and "\n" not in msg
    for s in shows:
        assert s in msg, (s, msg)


def test_unknown_preset():
    with pytest.raises(ConfigError, match=r"^preset: expected one of \['paper'\]"):
        C.load_preset("papper")


def test_other_strip_models_take_the_same_keys(tmp_path):
    strip = {k: c for k, c in eelsim.FLUID_MODELS.items() if issubclass(c, eelsim.fluid.StripFluid)}
    assert set(strip) >= {"morison", "kirchhoff", "lighthill"}
    for name, cls in strip.items():
        cfg = _load(tmp_path, f'[fluid]\nmodel = "{name}"\nC2 = 2.0\npoints = 5\n')
        fluid = C.model_from_config(cfg).fluid
        assert type(fluid) is cls and fluid.C2 == 2.0 and fluid.points == 5


def test_manoeuvres_and_asymmetry_build_their_laws(tmp_path):
    # [[gait.manoeuvres]] entries are JointOffsets summed with the wave (ramp_time from [gait] unless set);
    # asymmetry ≠ 0 makes the wave an AsymmetricWave; the angles equal the laws built by hand, bit for bit
    from eelsim.robot.manoeuvres import AsymmetricWave, JointOffset

    cfg = _load(tmp_path, "[robot]\nn_modules = 4\n[gait]\nramp_time = 2.0\nasymmetry = 0.3\n"
                          "[[gait.manoeuvres]]\noffset = 0.1\nstart = 5.0\nstop = 12.0\n"
                          "[[gait.manoeuvres]]\naxis = \"pitch\"\noffset = -0.05\nstart = 20.0\nramp_time = 1.0\n"
                          "modules = [1, 2]\n")
    law = C.gait_from_config(cfg)
    want = eelsim.GaitSum((AsymmetricWave(ramp_time=2.0, asymmetry=0.3),
                           JointOffset("yaw", 0.1, start=5.0, ramp_time=2.0, stop=12.0),
                           JointOffset("pitch", -0.05, modules=(1, 2), start=20.0, ramp_time=1.0)))
    assert law == want
    assert C.resolve_config(cfg) == cfg and C.resolve_config(tomllib.loads(C.dump_toml(cfg))) == cfg
    assert type(C.gait_from_config(C.load_config(None))) is eelsim.TravellingWave  # unchanged: compiled


def test_manoeuvre_module_bound_is_the_schema_bound():
    from eelsim.config.manoeuvres import MAX_MODULE
    from eelsim.config.schema import MAX_MODULES

    assert MAX_MODULE == MAX_MODULES


@pytest.mark.parametrize(("text", "key", "shows"), [
    ("[[gait.manoeuvres]]\noffset = 7.0\n", "gait.manoeuvres[0].offset", ["7.0", "≤ 6.28319 [rad]"]),
    ("[[gait.manoeuvres]]\naxis = \"yw\"\n", "gait.manoeuvres[0].axis", ['did you mean "yaw"']),
    ("[[gait.manoeuvres]]\nstart = -1.0\n", "gait.manoeuvres[0].start", ["-1.0", "≥ 0"]),
    ("[[gait.manoeuvres]]\nstart = 3.0\nramp_time = 2.0\nstop = 4.0\n", "gait.manoeuvres[0].stop",
     ["≥ start + ramp_time = 5 s", "4.0"]),
    ("[[gait.manoeuvres]]\nmodules = [13]\n", "gait.manoeuvres[0].modules", ["1..robot.n_modules = 12", "13"]),
    ("[[gait.manoeuvres]]\nmodules = [0]\n", "gait.manoeuvres[0].modules[0]", ["≥ 1", "0"]),
    ("[[gait.manoeuvres]]\nofset = 0.1\n", "gait.manoeuvres[0].ofset", ['did you mean "offset"']),
    ("[gait]\nasymmetry = 1.5\n", "gait.asymmetry", ["1.5", "≥ -1 and ≤ 1"]),
    ("[gait]\nasymmetry = 0.2\n[control]\ntype = \"cpg\"\n", "gait.asymmetry", ["symmetric travelling wave"]),
    ("[[gait.manoeuvres]]\noffset = 0.1\n[control]\ntype = \"cpg\"\n", "gait.manoeuvres", ["control.turn_offset"]),
])
def test_bad_manoeuvre_names_key_value_and_rule(tmp_path, text, key, shows):
    err = _error(tmp_path, text)
    assert str(err).startswith(key + ":") and err.key == key, str(err)
    assert all(s in str(err) for s in shows), str(err)
