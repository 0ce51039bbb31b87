"""The numba cache of the fast path is keyed on a hash of every source compiled into it.

numba alone reuses a function's machine code while that function's own file is unchanged, so an
edit of kernels.py would leave loop.py (which has the kernels compiled in) stale. eelsim's locators
stamp every cached function of eelsim.fast with one hash of all the fast path's sources.
"""

from __future__ import annotations

import ast
import importlib
import shutil

from numba.core.registry import CPUDispatcher

import eelsim.fast  # noqa: F401 - imports every kernel module
from eelsim.fast import cache

FAST_MODULES = ("batch", "cache", "entry", "fluid", "kernels", "layout", "loop", "motors", "rotations")
# the modules with compiled code (batch and entry are the Python drivers around them; layout holds
# the header slots the kernels read, and is itself hashed)
KERNEL_MODULES = ("cache", "fluid", "kernels", "loop", "motors", "rotations")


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
        q = tmp_path / p.name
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
