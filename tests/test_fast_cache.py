"""The numba cache of the fast path is keyed on a hash of every source compiled into it.

numba alone reuses a function's machine code while that function's own file is unchanged, so an
edit of kernels.py would leave loop.py (which has the kernels compiled in) stale. eelsim's locators
stamp every cached function of eelsim.fast with one hash of all the fast path's sources.
"""

from __future__ import annotations

import ast
import importlib
import os
import shutil
import subprocess
import sys

import pytest
from numba.core.registry import CPUDispatcher

import eelsim.fast  # noqa: F401 - imports every kernel module
from eelsim.fast.runtime import cache, compat

FAST_MODULES = tuple(sorted(".".join(p.relative_to(cache._HERE).with_suffix("").parts) for p in cache.SOURCES
                            if cache._HERE in p.parents and p.stem != "__init__"))
# the modules with compiled code (batch and entry are the Python drivers around them; pack.model holds
# the header slots the kernels read, and is itself hashed)
KERNEL_MODULES = ("runtime.cache", "kernels.fluid", "kernels.articulated", "kernels.gravity", "kernels.inertia",
                  "kernels.passes", "loops.prescribed", "kernels.motors", "kernels.rotations", "kernels.spherical",
                  "loops.torque", "loops.torque_stage", "loops.samples", "kernels.workspace", "kernels.laws",
                  "kernels.control", "loops.rk4")


def _dispatchers():
    for name in FAST_MODULES:
        mod = importlib.import_module(f"eelsim.fast.{name}")
        for attr in vars(mod).values():
            if isinstance(attr, CPUDispatcher) and attr.__module__ == mod.__name__:
                yield attr


def test_every_cached_kernel_is_stamped_with_the_source_hash():
    found = list(_dispatchers())
    assert len(found) > 30
    assert {d.__module__.removeprefix("eelsim.fast.") for d in found} <= set(KERNEL_MODULES)
    for d in found:
        assert d._cache is not None and d.targetoptions.get("cache", True), d.__name__
        locator = d._cache._impl.locator
        assert type(locator).__module__ == compat.__name__, (d.__name__, type(locator))
        assert locator.get_source_stamp() == cache.SOURCE_HASH, d.__name__


def test_the_hash_changes_with_any_source(tmp_path):
    copies = []
    for p in cache.SOURCES:
        q = tmp_path / p.parent.name / p.name  # fast/workspace.py and mechanism/workspace.py share a name
        q.parent.mkdir(exist_ok=True)
        shutil.copy(p, q)
        copies.append(q)
    assert cache.source_hash(copies) == cache.SOURCE_HASH
    for q in copies:  # one character more in any one file changes the stamp
        text = q.read_bytes()
        q.write_bytes(text + b"#")
        assert cache.source_hash(copies) != cache.SOURCE_HASH, q.name
        q.write_bytes(text)


def test_the_sources_cover_every_module_the_kernels_import():
    # any eelsim module a kernel module imports (its constants are frozen into the machine code) is hashed
    hashed = {p.resolve() for p in cache.SOURCES}
    root = cache._HERE.parent  # src/eelsim
    for name in KERNEL_MODULES:
        here = ["fast", *name.split(".")[:-1]]  # the package of the module
        path = root.joinpath(*here, name.split(".")[-1] + ".py")
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level:
                parts = here[:len(here) - node.level + 1] + (node.module.split(".") if node.module else [])
                target = root.joinpath(*parts)
                files = [target.with_suffix(".py")] if target.with_suffix(".py").exists() else \
                    [target / f"{a.name}.py" for a in node.names]
                for f in files:
                    assert f.resolve() in hashed, f"{name}.py imports {f.relative_to(root)}, which is not hashed"


# one small kernel of eelsim.fast (about a second to compile): every entry point's cache goes
# through the same locators and the same load, so a corrupted entry of any of them heals alike
_SCRIPT = ("import logging, sys\n"
           "logging.basicConfig(level=logging.WARNING, stream=sys.stderr, format='%(name)s: %(message)s')\n"
           "from eelsim.fast.kernels import rotations\n"
           "print(rotations.cos_sin(0.25))\n")


def _run(cache_dir):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env["NUMBA_CACHE_DIR"] = str(cache_dir)
    return subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("damage", ["every file overwritten", "data files truncated"])
def test_a_corrupted_cache_entry_is_removed_and_recompiled(tmp_path, damage):
    first = _run(tmp_path)
    assert first.returncode == 0, first.stderr
    files = sorted(p for p in tmp_path.rglob("*") if p.suffix in (".nbi", ".nbc"))
    assert {p.suffix for p in files} == {".nbi", ".nbc"}
    for p in files:
        data = p.read_bytes()
        if damage == "every file overwritten":
            p.write_bytes(b"\x80garbage" * 8)
        elif p.suffix == ".nbc":
            p.write_bytes(data[: len(data) // 2])
    second = _run(tmp_path)  # numba alone: UnpicklingError (or EOFError) in every later run
    assert second.returncode == 0 and second.stdout == first.stdout, second.stderr
    bad = [p for p in files if damage == "every file overwritten" or p.suffix == ".nbc"]
    assert "eelsim: corrupted numba cache file" in second.stderr, second.stderr
    assert any(str(p) in second.stderr for p in bad) and "recompiling cos_sin" in second.stderr, second.stderr
    third = _run(tmp_path)  # the entry was rewritten: loaded again, nothing to report
    assert third.returncode == 0 and third.stdout == first.stdout and "corrupted" not in third.stderr, third.stderr


def test_only_the_caches_of_eelsim_fast_are_healed():
    from numba.core import caching

    assert caching.Cache.load_overload is compat._load_or_rebuild
    assert caching.Cache._eelsim_numba_load is not compat._load_or_rebuild  # numba's own load, for every other cache


# --- numba's internals, isolated in runtime.compat ------------------------------------------------------------


def test_numba_internals_are_used_only_by_runtime_compat():
    # nothing else in eelsim reaches into numba.core.caching, numba's event module, omppool or _nrt
    root = cache._HERE.parent
    for path in root.rglob("*.py"):
        if path.name == "compat.py":
            continue
        text = path.read_text(encoding="utf-8")
        for word in ("numba.core.caching", "from numba.core import caching", "numba.core.event", "omppool",
                     '"_nrt"', "_nrt=", "load_overload", "_locator_classes", "CPUTargetOptions"):
            assert word not in text, f"{path.relative_to(root)} uses {word}: that belongs in fast/runtime/compat.py"


def test_a_numba_newer_than_tested_is_refused_by_the_probe(monkeypatch):
    assert compat.INTERNALS and compat.reason() is None  # this numba is within pyproject's cap
    monkeypatch.setattr(compat, "VERSION", (compat.NEWEST_TESTED[0], compat.NEWEST_TESTED[1] + 1))
    why = compat._probe()
    assert why is not None and "is newer than" in why and f"{compat.NEWEST_TESTED[1]}" in why
    monkeypatch.setattr(compat, "VERSION", compat.NEWEST_TESTED)
    monkeypatch.setenv("EELSIM_NUMBA_INTERNALS", "0")
    assert compat._probe() == "EELSIM_NUMBA_INTERNALS=0"


def test_the_pyproject_cap_matches_the_newest_tested_numba():
    import tomllib

    deps = tomllib.loads((cache._HERE.parents[2] / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    numba_dep = next(d for d in deps["dependencies"] if d.startswith("numba"))
    major, minor = compat.NEWEST_TESTED
    assert f"<{major}.{minor + 1}" in numba_dep, numba_dep


_FALLBACK_SCRIPT = (
    "import logging, sys\n"
    "logging.basicConfig(level=logging.WARNING, stream=sys.stderr, format='%(name)s: %(message)s')\n"
    "import numpy as np\n"
    "from eelsim.fast.runtime import cache, compat\n"
    "from numba.core import caching\n"
    "import eelsim, eelsim.fast\n"
    "m = eelsim.paper_model(3)\n"
    "th = np.linspace(-0.3, 0.3, 9).reshape(3, 3)\n"
    "a = eelsim.fast.head_acceleration(m, np.full(6, 0.1), th, -th, th**2)\n"
    "print(compat.INTERNALS, cache.CACHED, cache.JIT['cache'], '_nrt' in cache.KERNEL,\n"
    "      hasattr(caching.Cache, '_eelsim_numba_load'), repr(a.tolist()))\n")


def test_the_fallback_on_public_numba_only_computes_the_same_numbers_without_a_disk_cache(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    out = {}
    for flag in ("0", "1"):
        env["EELSIM_NUMBA_INTERNALS"] = flag
        env["NUMBA_CACHE_DIR"] = str(tmp_path / flag)
        res = subprocess.run([sys.executable, "-c", _FALLBACK_SCRIPT], env=env, capture_output=True, text=True,
                             timeout=600)
        assert res.returncode == 0, res.stderr
        out[flag] = res
    internals, cached, jit_cache, nrt, patched, twist = out["0"].stdout.split(" ", 5)
    assert (internals, cached, jit_cache, nrt, patched) == ("False", "False", "False", "False", "False")
    assert "runs on public numba only (EELSIM_NUMBA_INTERNALS=0)" in out["0"].stderr, out["0"].stderr
    assert twist == out["1"].stdout.split(" ", 5)[5]  # the same head acceleration, digit for digit
    assert out["1"].stdout.startswith("True True True True True ")
    assert not list((tmp_path / "0").rglob("*.nb[ic]"))  # nothing cached: a stamp on one file could go stale
    assert list((tmp_path / "1").rglob("*.nbi"))


_EDIT_SCRIPT = ("from eelsim.fast.runtime import notice\n"
                "seen = []\n"
                "with notice.compile_notice(seen.append):\n"
                "    from eelsim.fast.kernels import rotations\n"
                "    rotations.cos_sin(0.25)\n"
                "print(len(seen), rotations.__file__)\n")


def test_an_edit_of_a_kernel_in_a_subfolder_recompiles(tmp_path):
    # a copy of the package, its own cache: run, run again (loaded), edit a kernel file of kernels/ and of
    # pack/ (a module compiled into others), run (recompiled), run (loaded)
    src = tmp_path / "src"
    shutil.copytree(cache._HERE.parent, src / "eelsim", ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env.update(NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(src))

    def compiles():
        res = subprocess.run([sys.executable, "-c", _EDIT_SCRIPT], env=env, capture_output=True, text=True,
                             timeout=300)
        assert res.returncode == 0, res.stderr
        n, where = res.stdout.split()
        assert where == str(src / "eelsim" / "fast" / "kernels" / "rotations.py")  # the copy runs
        return int(n)

    assert [compiles(), compiles()] == [1, 0]
    for edited in ("kernels/rotations.py", "pack/model.py"):
        path = src / "eelsim" / "fast" / edited
        path.write_text(path.read_text(encoding="utf-8") + "# edited\n", encoding="utf-8")
        assert [compiles(), compiles()] == [1, 0], edited


def test_no_compiled_function_is_specialised_on_a_literal_or_an_omitted_argument():
    # numba compiles a callee once more for each literal argument value (True, 0) and for each omitted
    # default: the prescribed stage called with a literal False compiled twice (10 s of a 46 s cold
    # start). Calls between compiled functions pass runtime.cache.ON / OFF / ZERO instead.
    from numba import types

    import eelsim
    from eelsim.control import CPG, PD, ComputedTorque, Heading

    eelsim.fast.warmup()
    m = eelsim.paper_model(3)
    gait = eelsim.TravellingWave()
    for ctrl in (PD(gait), PD(gait, output="motor"), ComputedTorque(gait), CPG.from_gait(gait, m), Heading(PD(gait))):
        eelsim.simulate(m, ctrl, 0.02, 5e-3)
    bad = []
    for d in _dispatchers():
        if d.targetoptions.get("inline") == "always":  # inlined into each caller: its own signatures are not code
            continue
        for sig in d.signatures:
            odd = [f"{i}: {a}" for i, a in enumerate(sig) if isinstance(a, (types.Literal, types.Omitted))]
            if odd:
                bad.append(f"{d.__module__}.{d.__name__} ({', '.join(odd)})")
    assert bad == []


_HAS = ("import sys\nfrom eelsim.fast.runtime import compat\nfrom eelsim.fast.kernels import workspace, motors\n"
        "from eelsim.fast.loops import prescribed\n"
        "print(compat.has_entries(workspace.ray_margins), compat.has_entries(motors.motor_terms),"
        " compat.has_entries(prescribed.run))\n")


def test_the_compile_helper_fills_the_cache_a_cold_run_then_loads(tmp_path):
    """eelsim.runs.prewarm: the helper a cold `eelsim simulate` starts compiles the workspace search and the
    motor terms into the shared cache (and not the loop, which the run compiles meanwhile); a warm cache
    starts no helper."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_DISABLE_JIT", "EELSIM_PREWARM")}
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    check = subprocess.run([sys.executable, "-c", _HAS], env=env, capture_output=True, text=True, timeout=300)
    assert check.stdout.split() == ["False", "False", "False"], check.stderr
    with open(tmp_path / "helper.err", "w") as err:  # its standard input stays open: it exits by itself
        helper = subprocess.Popen([sys.executable, "-m", "eelsim.runs.prewarm", "workspace", "motors"], env=env,
                                  stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=err)
        assert helper.wait(timeout=600) == 0, (tmp_path / "helper.err").read_text()
    helper.stdin.close()
    check = subprocess.run([sys.executable, "-c", _HAS], env=env, capture_output=True, text=True, timeout=300)
    assert check.stdout.split() == ["True", "True", "False"], check.stderr
    from eelsim.runs import prewarm

    assert prewarm.start(["motors"]) is None  # this process's cache holds the loop: nothing to help with
