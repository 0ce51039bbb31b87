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
from eelsim.fast import cache

FAST_MODULES = tuple(sorted(p.stem for p in cache.SOURCES if p.parent.name == "fast" and p.stem != "__init__"))
# the modules with compiled code (batch and entry are the Python drivers around them; layout holds
# the header slots the kernels read, and is itself hashed)
KERNEL_MODULES = ("cache", "fluid", "forward", "gravity", "inertia", "kernels", "loop", "motors", "rotations",
                  "spherical", "torque_loop", "torque_samples", "workspace")


def _dispatchers():
    for name in FAST_MODULES:
        mod = importlib.import_module(f"eelsim.fast.{name}")
        for attr in vars(mod).values():
            if isinstance(attr, CPUDispatcher) and attr.__module__ == mod.__name__:
                yield attr


def test_every_cached_kernel_is_stamped_with_the_source_hash():
    found = list(_dispatchers())
    assert len(found) > 30
    assert {d.__module__.split(".")[-1] for d in found} <= set(KERNEL_MODULES)
    for d in found:
        assert d._cache is not None and d.targetoptions.get("cache", True), d.__name__
        locator = d._cache._impl.locator
        assert type(locator).__module__ == cache.__name__, (d.__name__, type(locator))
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
    root = cache.SOURCES[0].parent.parent  # src/eelsim
    for name in KERNEL_MODULES:
        path = root / "fast" / f"{name}.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level:
                parts = ["fast"][:max(0, 2 - node.level)] + (node.module.split(".") if node.module else [])
                target = root.joinpath(*parts)
                files = [target.with_suffix(".py")] if target.with_suffix(".py").exists() else \
                    [target / f"{a.name}.py" for a in node.names]
                for f in files:
                    assert f.resolve() in hashed, f"{name}.py imports {f.relative_to(root)}, which is not hashed"


# one small kernel of eelsim.fast (about a second to compile): every entry point's cache goes
# through the same locators and the same load, so a corrupted entry of any of them heals alike
_SCRIPT = ("import logging, sys\n"
           "logging.basicConfig(level=logging.WARNING, stream=sys.stderr, format='%(name)s: %(message)s')\n"
           "from eelsim.fast import rotations\n"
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

    assert caching.Cache.load_overload is cache._load_or_rebuild
    assert caching.Cache._eelsim_numba_load is not cache._load_or_rebuild  # numba's own load, for every other cache
