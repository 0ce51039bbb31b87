"""The layout: layers in folders, a one-way import graph, small files, one signature per algorithm.

Every import of every module under src/eelsim is read from its source (function-level imports
included), resolved to the eelsim module it names, and checked:

* no import cycle between modules;
* a module imports only from its own layer or the layers below (the list in eelsim/__init__.py),
  and not across packages of one layer (mechanism and fluid are independent);
* eelsim.fast imports no private (``_``-prefixed) name of another package;
* no source file is longer than 450 lines.
"""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

import eelsim
import eelsim.fast
from eelsim.dynamics import forward, passes
from eelsim.sim import reference

SRC = Path(eelsim.__file__).resolve().parent
# the layer of each top-level part of the package (eelsim/__init__.py's docstring)
LAYERS = {"errors": 0, "version": 0, "gym_registration": 0, "core": 0, "mechanism": 1, "fluid": 1, "robot": 2,
          "dynamics": 3, "control": 4,
          "sim": 5, "fast": 6, "api": 7, "analysis": 8, "io": 9, "config": 9, "envs": 11, "": 10, "viz": 10,
          "export": 10, "sweep": 10, "runs": 11, "cli": 12, "__main__": 13}
EDGES = ("io", "config", "viz", "export", "sweep", "runs", "envs", "cli", "__main__")


def _modules():
    """Module name → path of every .py file in the package."""
    out = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC).with_suffix("")
        parts = ["eelsim", *rel.parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _resolve(module, node):
    """The eelsim modules an import node of ``module`` names (its package, or a submodule it imports)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "eelsim"], []
    is_pkg = MODULES[module].name == "__init__.py"
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    if node.level:
        base = base[:len(base) - node.level + 1]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if target.split(".")[0] != "eelsim":
        return [], []
    names = [f"{target}.{a.name}" for a in node.names]
    found = [n for n in names if n in MODULES] or [target]
    private = [a.name for a in node.names if a.name.startswith("_") and f"{target}.{a.name}" not in MODULES]
    return found, [(target, p) for p in private]


def _graph():
    graph, private = {}, {}
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        edges, priv = set(), []
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                found, p = _resolve(module, node)
                edges.update(found)
                priv += p
        graph[module] = {e for e in edges if e != module}
        private[module] = priv
    return graph, private


GRAPH, PRIVATE = _graph()


def _layer(module):
    top = module.split(".")[1] if module.count(".") else ""
    return top, LAYERS[top]


def test_every_part_has_a_layer():
    assert {_layer(m)[0] for m in MODULES} <= set(LAYERS)
    assert len(MODULES) > 40 and all(m in MODULES for g in GRAPH.values() for m in g)


def test_no_import_cycle():
    # Tarjan's strongly connected components over the module graph
    index, low, stack, on, sccs, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            sccs.append(comp)

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    cycles = [sorted(c) for c in sccs if len(c) > 1]
    assert cycles == []


def test_imports_go_down_the_layers():
    bad = []
    for module, targets in GRAPH.items():
        top, rank = _layer(module)
        for t in targets:
            ttop, trank = _layer(t)
            if trank > rank or (trank == rank and ttop != top and module != "eelsim"):
                bad.append(f"{module} (layer {rank}) imports {t} (layer {trank})")
    assert bad == []


def test_the_core_never_imports_an_edge():
    core = [m for m in MODULES if _layer(m)[0] not in EDGES + ("",)]
    assert not [(m, t) for m in core for t in GRAPH[m] if _layer(t)[0] in EDGES]


def test_fast_imports_no_private_name():
    bad = [(m, p) for m, priv in PRIVATE.items() if _layer(m)[0] == "fast" for p in priv
           if _layer(p[0])[0] != "fast"]
    assert bad == []


def test_no_source_file_over_450_lines():
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text(encoding="utf-8").splitlines())) > 450}
    assert long == {}


# called from Python once per eelsim.forward_dynamics: a record would cost its unboxing on every call
PYTHON_FACING = {"kernels/articulated.py:forward_entry", "kernels/articulated.py:forward_oriented_entry"}


def _compiled_functions():
    """(file under eelsim/fast, function node, its body's length in lines without the docstring)."""
    import ast

    for p in sorted((SRC / "fast").rglob("*.py")):
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef) and any(
                    ast.unparse(d).startswith(("njit", "jit")) for d in node.decorator_list):
                body = node.body[1:] if isinstance(node.body[0], ast.Expr) and isinstance(
                    node.body[0].value, ast.Constant) else node.body
                yield f"{p.relative_to(SRC / 'fast').as_posix()}:{node.name}", node, \
                    node.end_lineno - body[0].lineno + 1


def test_compiled_functions_are_short_and_take_few_parameters():
    """Issue 21: the compiled ABI passes named records; no kernel takes more than 8 parameters or is longer
    than 60 lines (the two Python-facing forward entries take the caller's arrays one by one)."""
    fns = list(_compiled_functions())
    assert len(fns) > 100  # the scan sees the kernels
    many = {name: len(node.args.args) for name, node, _ in fns if len(node.args.args) > 8}
    assert set(many) == PYTHON_FACING and max(many.values()) == 9, many
    assert {name: n for name, _, n in fns if n > 60} == {}


def _params(fn, drop=("backend",)):
    sig = inspect.signature(fn)
    return [(p.name, p.kind, p.default) for p in sig.parameters.values() if p.name not in drop]


@pytest.mark.parametrize("name, fast, ref", [
    ("inverse_dynamics", eelsim.fast.inverse_dynamics, passes.inverse_dynamics),
    ("head_acceleration", eelsim.fast.head_acceleration, passes.head_acceleration),
    ("simulate", eelsim.fast.simulate, reference.simulate),
    ("forward_dynamics", eelsim.fast.forward_dynamics, forward.forward_dynamics),
])
def test_one_signature_per_algorithm(name, fast, ref):
    top = getattr(eelsim, name)
    assert "backend" in inspect.signature(top).parameters
    assert inspect.signature(top).parameters["backend"].default == "auto"
    assert _params(top) == _params(fast) == _params(ref)


def test_simulate_batch_shows_its_signature():
    top = inspect.signature(eelsim.simulate_batch).parameters
    assert not any(p.kind is p.VAR_KEYWORD for p in top.values())
    assert _params(eelsim.simulate_batch) == _params(eelsim.fast.simulate_batch)
