"""The sweep file: what to vary, read and checked before anything runs.

A sweep file (TOML) names an optional base config and the config keys to vary, each by its dotted
path (``gait.wavelength``, ``robot.n_modules``, ``control.passive.stiffness``)::

    base = "robot.toml"        # optional, relative to the sweep file; default the paper preset
    duration = 40.0            # optional overrides of [simulation]: duration, dt, record_every
    [[parameters]]
    key = "gait.wavelength"
    values = [1.0, 1.5, 2.0]   # or: range = [min, max] with num = K (linspace, both ends)
    [sample]                   # optional: draw n points over the ranges instead of the grid
    method = "lhs"             # lhs | random, seeded
    n = 200
    seed = 1
    [plot]                     # optional: the two keys of the maps (default the first two)
    x = "gait.wavelength"
    y = "gait.period"

The runs are the product of the parameters (with ``[sample]``: the samples of the range parameters
times the product of the ``values`` parameters). Each value alone is resolved when the file is read,
so a value the config rejects is refused in one line naming the key before anything runs. The runs
themselves are resolved in windows of :data:`WINDOW` (:class:`RunStream`), so a sweep of any size
starts within seconds in bounded memory: a combination the config rejects, or two runs resolving to
the same config, is refused in one line naming the run's values before that window runs (a sweep of
at most WINDOW runs is resolved whole before anything runs).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import sqlite3
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config.build import _read
from ..config.schema import SCHEMA, merge_tables, resolve_config
from ..config.values import hint, show
from ..errors import ConfigError
from .reads import check_read

__all__ = ["Parameter", "Run", "SweepSpec", "RunStream", "load_sweep", "parse_sweep", "expand", "run_id",
           "config_key", "count_runs", "spec_identity", "MAX_RUNS", "WINDOW", "PAPER_TOTAL_LENGTH"]

MAX_RUNS = 1_000_000
WINDOW = 4096  # runs resolved at a time (≈0.3 ms and ≈3 kB each: ≈1 s and ≈12 MB a window)
MAX_SAMPLES = 100_000
MAX_VALUES = 10_000  # per parameter
PAPER_TOTAL_LENGTH = 2.08  # [m] the paper's robot (section VI): kept when robot.n_modules is swept
SIMULATION_KEYS = ("duration", "dt", "record_every")
TOP_KEYS = ("base", *SIMULATION_KEYS, "parameters", "sample", "plot")
NUMERIC = ("number", "integer", "numbers", "motors")


@dataclass(frozen=True)
class Parameter:
    """One swept key: its grid ``values``, or a ``range`` (low, high) sampled or split in ``num``."""

    key: str
    kind: str
    values: tuple = ()
    low: float | None = None
    high: float | None = None

    @property
    def is_range(self) -> bool:
        return self.low is not None


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its id (hash of the resolved config), the swept values and the config."""

    run_id: str
    values: dict
    config: dict = field(repr=False)


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file (see the module docstring). ``label`` names it in errors."""

    label: str
    base: dict
    simulation: dict
    parameters: tuple
    sample: dict | None
    plot: tuple


def config_key(path: str, where: str):
    """The schema entry of a dotted config key (``section.key`` or ``section.table.key``)."""
    parts = path.split(".") if isinstance(path, str) else []
    if len(parts) < 2 or parts[0] not in SCHEMA:
        sec = parts[0] if parts else path
        raise ConfigError(f"{where}: unknown config key {path!r}: expected section.key with a section of "
                          f"{list(SCHEMA)}{hint(str(sec), SCHEMA) if parts else ''}", key=where, value=path)
    schema, key = SCHEMA[parts[0]], None
    for i, name in enumerate(parts[1:], 1):
        if schema is None or name not in schema:
            known = [f"{'.'.join(parts[:i])}.{k}" for k in (schema or {})]
            raise ConfigError(f"{where}: unknown config key {path!r}{hint(path, known)}", key=where, value=path)
        key = schema[name]
        schema = key.schema if key.kind == "table" else None
    if key.kind == "table":
        raise ConfigError(f"{where}: {path!r} is a table; sweep one of its keys ({path}.KEY)", key=where, value=path)
    if key.kind == "tables":
        raise ConfigError(f"{where}: {path!r} is an array of tables, which cannot be swept; sweep the [{parts[0]}] "
                          "keys its entries inherit, or write one base config per variant", key=where, value=path)
    if parts[0] == "output":
        raise ConfigError(f"{where}: {path!r} does not change a run (the sweep writes its own outputs); expected a "
                          f"key of {[s for s in SCHEMA if s != 'output']}", key=where, value=path)
    return key


def nested(path: str, value) -> dict:
    """``{"a": {"b": value}}`` of ``"a.b"``."""
    out = value
    for part in reversed(path.split(".")):
        out = {part: out}
    return out


def _number(where, v, integer=False):
    ok = isinstance(v, int) if integer else isinstance(v, (int, float))
    what = "an integer" if integer else "a finite number"
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 10**30:  # past every bound; float() overflows
        raise ConfigError(f"{where}: expected {what} of at most 30 digits, got an integer of {len(str(abs(v)))} "
                          "digits", key=where, value=v)
    if isinstance(v, bool) or not ok or not math.isfinite(v):
        raise ConfigError(f"{where}: expected {what}, got {show(v)}", key=where, value=v)
    return v


def _parameter(i, entry, sampled) -> Parameter:
    where = f"parameters[{i}]"
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: expected a table with key and values or range, got {show(entry)}", key=where)
    extra = set(entry) - {"key", "values", "range", "num"}
    if extra:
        name = sorted(extra)[0]
        raise ConfigError(f"{where}.{name}: unknown key; expected key, values, or range with num"
                          f"{hint(name, ['key', 'values', 'range', 'num'])}", key=f"{where}.{name}")
    if "key" not in entry:
        raise ConfigError(f"{where}.key: missing: the dotted config key to vary, e.g. \"gait.period\"",
                          key=f"{where}.key")
    path = entry["key"]
    key = config_key(path, f"{where}.key")
    where = f"{where} ({path})"
    if ("values" in entry) == ("range" in entry):
        raise ConfigError(f"{where}: give either values = [...] or range = [min, max], not "
                          f"{'both' if 'values' in entry else 'neither'}", key=path)
    integer = key.kind == "integer"
    if "values" in entry:
        vals = entry["values"]
        if "num" in entry:
            raise ConfigError(f"{where}.num: only with range (values lists every value)", key=path)
        if not isinstance(vals, list) or not vals:
            raise ConfigError(f"{where}.values: expected a non-empty list of values, got {show(vals)}", key=path)
        if len(vals) > MAX_VALUES:
            raise ConfigError(f"{where}.values: {len(vals)} values, at most {MAX_VALUES}", key=path)
        # 1 and 1.0 are one value of a real key: one run id, one column type
        if key.kind in ("number", "integer"):
            vals = [_number(f"{where}.values[{j}]", v, integer) for j, v in enumerate(vals)]
            vals = vals if integer else [float(v) for v in vals]
        elif key.kind in NUMERIC:  # a number, or a list of them (checked by the config)
            vals = [v if isinstance(v, list) else float(_number(f"{where}.values[{j}]", v)) for j, v in
                    enumerate(vals)]
        dup = [v for j, v in enumerate(vals) if v in vals[:j]]
        if dup:
            raise ConfigError(f"{where}.values: {show(dup[0])} appears twice (every run must differ)", key=path)
        return Parameter(path, key.kind, values=tuple(vals))
    if key.kind not in NUMERIC:
        raise ConfigError(f"{where}.range: {path} is a {key.kind} key; list its values instead", key=path)
    rng = entry["range"]
    if not isinstance(rng, list) or len(rng) != 2:
        raise ConfigError(f"{where}.range: expected [min, max], got {show(rng)}", key=path)
    lo, hi = (_number(f"{where}.range", v) for v in rng)
    if not lo < hi:
        raise ConfigError(f"{where}.range: expected min < max, got [{lo!r}, {hi!r}]"
                          + (" (reversed bounds)" if lo > hi else " (an empty range)"), key=path)
    if sampled:
        if integer:
            raise ConfigError(f"{where}.range: an integer key cannot be sampled; list its values (they are "
                              "crossed with the samples)", key=path)
        if "num" in entry:
            raise ConfigError(f"{where}.num: not used with [sample], which draws sample.n points over the range; "
                              "remove it", key=path)
        return Parameter(path, key.kind, low=float(lo), high=float(hi))
    if "num" not in entry:
        raise ConfigError(f"{where}.num: missing: the number of values over the range (linspace, both ends)",
                          key=path)
    num = entry["num"]
    if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_VALUES:
        raise ConfigError(f"{where}.num: expected an integer in [1, {MAX_VALUES}], got {show(num)}", key=path)
    grid = np.linspace(lo, hi, num) if num > 1 else np.array([lo])
    if integer:
        if not np.all(grid == np.round(grid)):
            raise ConfigError(f"{where}: an integer key, but linspace({lo!r}, {hi!r}, {num}) gives non-integers; "
                              "list the values instead", key=path)
        vals = tuple(int(v) for v in grid)
    else:
        vals = tuple(float(v) for v in grid)
    return Parameter(path, key.kind, values=vals, low=float(lo), high=float(hi))


def _sample(raw, label) -> dict | None:
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise ConfigError(f"{label}: sample: expected a table (method, n, seed), got {show(raw)}", key="sample")
    for name in raw:
        if name not in ("method", "n", "seed"):
            raise ConfigError(f"sample.{name}: unknown key; expected method, n, seed{hint(name, ['method', 'n'])}",
                              key=f"sample.{name}")
    method = raw.get("method", "lhs")
    if method not in ("lhs", "random"):
        raise ConfigError(f"sample.method: expected \"lhs\" or \"random\", got {show(method)}", key="sample.method")
    n, seed = raw.get("n"), raw.get("seed", 0)
    if n is None:
        raise ConfigError("sample.n: missing: the number of points to draw over the ranges", key="sample.n")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_SAMPLES:
        raise ConfigError(f"sample.n: expected an integer in [1, {MAX_SAMPLES}], got {show(n)}", key="sample.n")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise ConfigError(f"sample.seed: expected an integer in [0, 2**32), got {show(seed)}", key="sample.seed")
    return {"method": method, "n": n, "seed": seed}


def parse_sweep(raw: dict, *, label: str = "sweep", root: Path | None = None) -> SweepSpec:
    """A :class:`SweepSpec` of a sweep file's table (``root``: the folder ``base`` is relative to)."""
    for name in raw:
        if name not in TOP_KEYS:
            raise ConfigError(f"{label}: {name}: unknown top-level key; expected one of {list(TOP_KEYS)}"
                              f"{hint(name, TOP_KEYS)}", key=name)
    base = {}
    if "base" in raw:
        if not isinstance(raw["base"], str) or not raw["base"]:
            raise ConfigError(f"base: expected the path of a config file, got {show(raw['base'])}", key="base")
        path = Path(raw["base"]) if root is None else (root / raw["base"])
        base = _read(path, f"base ({path})")
    simulation = {}
    for name in SIMULATION_KEYS:
        if name in raw:
            simulation[name] = raw[name]
    try:
        resolve_config(base, {"simulation": simulation})
    except ConfigError as exc:
        raise ConfigError(f"{label}: {exc}", key=exc.key, value=exc.value) from None
    entries = raw.get("parameters")
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"{label}: parameters: expected at least one [[parameters]] table with a key to vary",
                          key="parameters")
    sample = _sample(raw.get("sample"), label)
    params = tuple(_parameter(i, e, sample is not None and "range" in e) for i, e in enumerate(entries))
    seen = [p.key for p in params]
    for i, p in enumerate(params):
        if p.key in seen[:i]:
            raise ConfigError(f"parameters[{i}] ({p.key}): the key is already swept by parameters[{seen.index(p.key)}]",
                              key=p.key)
    if sample is not None and not any(p.is_range and not p.values for p in params):
        raise ConfigError("sample: needs at least one parameter with a range to draw over", key="sample")
    plot = _plot(raw.get("plot"), params)
    spec = SweepSpec(label, base, simulation, params, sample, plot)
    for p in params:  # each value alone, so the error names the parameter rather than a combination
        for v in (p.values or (p.low, p.high)):
            _resolve(spec, {p.key: _cast(p, v)}, f"parameters[{params.index(p)}] ({p.key}) = {v!r}")
    check_read(spec)
    return spec


def _plot(raw, params) -> tuple:
    keys = [p.key for p in params]
    if raw is None:
        return tuple(keys[:2])
    if not isinstance(raw, dict) or set(raw) - {"x", "y"}:
        raise ConfigError(f"plot: expected a table with x and y (swept keys), got {show(raw)}", key="plot")
    out = []
    for axis in ("x", "y"):
        if axis in raw:
            if raw[axis] not in keys:
                raise ConfigError(f"plot.{axis}: {show(raw[axis])} is not a swept key; expected one of {keys}"
                                  f"{hint(str(raw[axis]), keys)}", key=f"plot.{axis}")
            out.append(raw[axis])
    if len(out) == 2 and out[0] == out[1]:
        raise ConfigError(f"plot: x and y are both {out[0]!r}; expected two different swept keys", key="plot")
    return tuple(out) or tuple(keys[:2])


def load_sweep(path) -> SweepSpec:
    """Read and check a sweep file (see the module docstring); ConfigError names the key."""
    path = Path(path)
    return parse_sweep(_read(path, str(path)), label=str(path), root=path.parent)


def _cast(p: Parameter, v):
    if isinstance(v, list) or p.kind not in NUMERIC:
        return v
    return int(round(v)) if p.kind == "integer" else float(v)


def _overrides(spec: SweepSpec, values: dict) -> dict:
    over = {"simulation": dict(spec.simulation)}
    for path, v in values.items():
        over = merge_tables(over, nested(path, v))
    robot = {**spec.base.get("robot", {}), **over.get("robot", {})}
    if "robot.n_modules" in values and "length" not in robot:  # keep the paper's total length
        n = int(values["robot.n_modules"])
        over = merge_tables(over, {"robot": {"length": PAPER_TOTAL_LENGTH / (n + 1)}})
    return over


def _resolve(spec: SweepSpec, values: dict, where: str) -> dict:
    try:
        cfg = resolve_config(spec.base, _overrides(spec, values))
    except ConfigError as exc:
        raise ConfigError(f"{spec.label}: {where}: {exc}", key=exc.key, value=exc.value) from None
    cfg.pop("output", None)
    return cfg


def run_id(cfg: dict) -> str:
    """The id of a run: SHA-256 of its resolved config (without [output]), 16 hex digits."""
    keep = {k: v for k, v in cfg.items() if k != "output"}
    return hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()[:16]


def _points(spec: SweepSpec):
    """The swept values of every run, in order, one dict at a time."""
    grid = [p for p in spec.parameters if not p.is_range or p.values]
    drawn = [p for p in spec.parameters if p.is_range and not p.values]
    names = [p.key for p in grid]
    combos = itertools.product(*(p.values for p in grid))
    if spec.sample is None:
        yield from (dict(zip(names, c, strict=True)) for c in combos)
        return
    s = spec.sample
    if s["method"] == "lhs":
        from scipy.stats import qmc

        u = qmc.LatinHypercube(d=len(drawn), seed=np.random.default_rng(s["seed"])).random(s["n"])
    else:
        u = np.random.default_rng(s["seed"]).random((s["n"], len(drawn)))
    for c in combos:
        for row in u:
            yield {**dict(zip(names, c, strict=True)),
                   **{p.key: _cast(p, p.low + (p.high - p.low) * float(x)) for p, x in zip(drawn, row, strict=True)}}


def count_runs(spec: SweepSpec) -> int:
    """The number of runs of the sweep (nothing resolved); ConfigError past :data:`MAX_RUNS`."""
    total = math.prod(len(p.values) for p in spec.parameters if p.values) * (spec.sample["n"] if spec.sample else 1)
    if total > MAX_RUNS:
        raise ConfigError(f"{spec.label}: the sweep has {total} runs, at most {MAX_RUNS}; fewer values or samples",
                          key="parameters")
    return total


def _sortable(v) -> str:
    return json.dumps(v, sort_keys=True)


def spec_identity(spec: SweepSpec) -> dict:
    """What the sweep's runs are made of, canonical: equal for two files of the same runs.

    The base as the schema resolves it (so spelling a default out changes nothing), each parameter's
    key, kind and values in a fixed order (read as the key's kind, as the run ids are: a range split
    in ``num`` is its values), the ranges that are sampled, the sampling. The raw base shows through
    in one place, the length kept when ``robot.n_modules`` is swept (:func:`_overrides`), so whether
    the base sets ``robot.length`` is part of it.
    """
    base = resolve_config(spec.base, {"simulation": dict(spec.simulation)})
    base.pop("output", None)
    params = [{"key": p.key, "kind": p.kind, "values": sorted(p.values, key=_sortable)} if p.values else
              {"key": p.key, "kind": p.kind, "range": [p.low, p.high]} for p in spec.parameters]
    return {"base": base, "parameters": params, "sample": spec.sample,
            "fixed_length": "length" in spec.base.get("robot", {})}


def _signed(rid: str) -> int:
    v = int(rid, 16)
    return v - (1 << 64) if v >= 1 << 63 else v  # SQLite integers are signed 64-bit


class RunStream:
    """The runs of a sweep, resolved :data:`WINDOW` at a time in bounded memory.

    ``total`` is known at once (:func:`count_runs`). :meth:`windows` yields lists of :class:`Run`, each
    config resolved (ConfigError naming the run's values) and checked against every run before it:
    two runs resolving to the same config are refused naming both. The ids seen are kept in a private
    temporary SQLite database on disk (SQLite's temporary directory, deleted on close), and as
    8-byte integers in :attr:`ids` (the study's membership, for the exports).
    """

    def __init__(self, spec: SweepSpec, window: int | None = None):
        self.spec, self.window = spec, window or WINDOW
        self.total = count_runs(spec)
        self.ids = array("Q")
        self._points = _points(spec)
        self._seen = sqlite3.connect("")  # "": a temporary database on disk, private, deleted on close
        self._seen.execute("CREATE TABLE seen (id INTEGER PRIMARY KEY, vals TEXT)")

    def windows(self):
        try:
            while True:
                points = list(itertools.islice(self._points, self.window))
                if not points:
                    return
                runs = [self._run(values) for values in points]
                with self._seen:
                    for r in runs:
                        self._check_unique(r)
                self.ids.extend(int(r.run_id, 16) for r in runs)
                yield runs
        finally:
            self.close()

    def _run(self, values: dict) -> Run:
        cfg = _resolve(self.spec, values, ", ".join(f"{k} = {v!r}" for k, v in values.items()))
        return Run(run_id(cfg), values, cfg)

    def _check_unique(self, r: Run) -> None:
        try:
            self._seen.execute("INSERT INTO seen VALUES (?, ?)", (_signed(r.run_id), json.dumps(r.values)))
        except sqlite3.IntegrityError:
            (first,), = self._seen.execute("SELECT vals FROM seen WHERE id = ?", (_signed(r.run_id),))
            raise ConfigError(f"{self.spec.label}: runs {json.loads(first)} and {r.values} resolve to the same "
                              "config (every run must differ)", key="parameters") from None

    def close(self) -> None:
        self._seen.close()


def expand(spec: SweepSpec) -> list[Run]:
    """Every run of the sweep, each config resolved (ConfigError naming the key and the run's values).
    In memory: :class:`RunStream` is the bounded form."""
    stream = RunStream(spec)
    return [r for window in stream.windows() for r in window]
