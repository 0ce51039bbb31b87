"""The durable record of a sweep: ``DIR/runs.sqlite``, and the tables exported from it.

``runs.sqlite`` (SQLite, WAL journal, ``synchronous = FULL``) holds a table ``runs`` with one row per
finished run, ok or failed: ``run_id`` (the hash of its resolved config, the primary key), one
column per swept key named by its dotted path, then ``status``, ``error`` and the metric columns of
:mod:`eelsim.sweep.metrics`. Only the sweep's driver writes it, one transaction per finished task (a
few runs), so a killed driver loses at most the runs in flight, and a resumed sweep runs only the
ids it does not find. A second table ``sweep`` (key, value) records what the rows belong to: the
sweep file's digest, the swept keys, the kind of study. Floats are stored as IEEE doubles, exactly.

``results.csv`` (and ``results.parquet`` when pyarrow is installed) are written from the database
atomically (temporary file + rename), sorted by the swept keys; floats in the CSV are ``repr``-exact.
They, the figures and :class:`StudyRows` read the rows through a cursor, sorted by SQLite, so a study
of 10⁶ runs is never held in memory.
"""

from __future__ import annotations

import csv
import io
import json
import os
import sqlite3
import stat
import time
from array import array
from collections.abc import Sequence
from itertools import islice
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..io.atomic import write_atomic
from .evaluate import LOST
from .metrics import METRIC_COLUMNS

__all__ = ["RunStore", "StudyRows", "DATABASE", "CSV", "PARQUET", "columns_of"]

DATABASE = "runs.sqlite"
CSV = "results.csv"
PARQUET = "results.parquet"
LOCK_TIMEOUT = 30.0  # [s] SQLite's busy wait per attempt
LOCK_TRIES = 10
FETCH = 2048  # rows read at a time through a cursor
BATCH = 500  # ids per IN (...) query (SQLite's default variable limit is 32766)
_KEPT = "(error IS NULL OR error NOT LIKE ?)"  # a recorded run that counts as done (its worker was not lost)


def columns_of(keys) -> list[str]:
    """The columns of the runs table for the swept ``keys``."""
    return ["run_id", *keys, "status", "error", *METRIC_COLUMNS]


def _q(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


class RunStore:
    """The runs database of a study directory (see the module docstring)."""

    def __init__(self, directory, keys, *, kind: str = "sweep", booleans=()):
        self.path = Path(directory) / DATABASE
        self.keys = list(keys)
        self.columns = columns_of(self.keys)
        self.booleans = {"settled", *booleans}  # SQLite stores booleans as 0/1: read back as bools
        self.kind = kind
        existed = self._check_file()
        self.db = None
        cols = ", ".join(f"{_q(c)}{' TEXT PRIMARY KEY' if c == 'run_id' else ''}" for c in self.columns)

        def open_db():
            self.db = sqlite3.connect(self.path, timeout=LOCK_TIMEOUT, isolation_level=None)
            if existed:
                self._check_contents()
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=FULL")
            self.db.execute(f"CREATE TABLE IF NOT EXISTS runs ({cols})")
            self.db.execute("CREATE TABLE IF NOT EXISTS sweep (key TEXT PRIMARY KEY, value TEXT)")
            return [r[1] for r in self.db.execute("PRAGMA table_info(runs)")]

        def close():
            if self.db is not None:
                self.db.close()
                self.db = None

        try:
            have = self._retry("opening it", open_db, undo=close)
        except sqlite3.Error as exc:
            close()
            raise ConfigError(f"--out: {self.path}: cannot open the study database ({exc}); restore it, or choose "
                              "another --out", key="--out") from None
        except OSError as exc:
            close()
            raise ConfigError(f"--out: {exc}", key="--out") from None
        if set(have) != set(self.columns):  # the order does not matter: columns are named in every statement
            self.db.close()
            old = ", ".join(have[1:len(have) - len(METRIC_COLUMNS) - 2])
            raise ConfigError(f"--resume: {self.path} holds a study of other keys ({old}); --force without "
                              "--resume starts over, or choose another --out", key="--out")

    def _check_file(self) -> bool:
        """Whether the database exists; ConfigError when it is not a regular SQLite file (a directory, a
        link, another file under its name): opened read-write only once it is ours."""
        try:
            st = os.lstat(self.path)
        except FileNotFoundError:
            return False
        what = None
        if not stat.S_ISREG(st.st_mode):
            what = "not a regular file"
        else:
            with open(self.path, "rb") as fh:
                if fh.read(16) != b"SQLite format 3\x00":
                    what = "not a SQLite database"
        if what is not None:
            raise ConfigError(f"--out: {self.path} is {what}; restore the study's database, or choose another --out",
                              key="--out")
        return True

    def _check_contents(self) -> None:
        """An existing database holds only what a study creates (the runs and sweep tables, their index) and
        passes SQLite's quick check; else ConfigError naming what is wrong."""
        objects = self.db.execute("SELECT type, name FROM sqlite_master").fetchall()
        ours = {("table", "runs"), ("table", "sweep")}
        foreign = [f"{t} {n}" for t, n in objects if (t, n) not in ours and
                   not (t == "index" and n.startswith("sqlite_autoindex_"))]
        if foreign:
            self.db.close()
            raise ConfigError(f"--out: {self.path} holds objects a study does not create ({', '.join(foreign[:3])}); "
                              "eelsim does not open it", key="--out")
        check = [r[0] for r in self.db.execute("PRAGMA quick_check").fetchall()]
        if check != ["ok"]:
            self.db.close()
            raise ConfigError(f"--out: {self.path} is damaged (SQLite's quick_check: {'; '.join(check[:2])}); "
                              "restore it, or choose another --out", key="--out")

    def _retry(self, what: str, fn, undo=None):
        return retry(self.path, what, fn, undo)

    # --- metadata ---------------------------------------------------------------------------
    def meta(self, key: str):
        row = self._retry("reading the study's metadata", lambda: self.db.execute(
            "SELECT value FROM sweep WHERE key = ?", (key,)).fetchone())
        return None if row is None else json.loads(row[0])

    def set_meta(self, **values) -> None:
        def write():
            with self.db:
                self.db.execute("BEGIN IMMEDIATE")
                for k, v in values.items():
                    self.db.execute("INSERT OR REPLACE INTO sweep VALUES (?, ?)", (k, json.dumps(v)))

        self._retry("recording the study's metadata", write)

    # --- rows -------------------------------------------------------------------------------
    def done(self) -> set[str]:
        """The ids of the runs recorded (but those whose worker was lost: a resumed study runs them again)."""
        return self._retry("reading the runs done", lambda: {r[0] for r in self.db.execute(
            f"SELECT run_id FROM runs WHERE {_KEPT}", (LOST + "%",))})

    def done_of(self, ids) -> set[str]:
        """Those of ``ids`` that :meth:`done` holds, asked :data:`BATCH` at a time (nothing else read)."""
        ids, out = list(ids), set()
        for i in range(0, len(ids), BATCH):
            part = ids[i:i + BATCH]
            sql = f"SELECT run_id FROM runs WHERE run_id IN ({', '.join('?' * len(part))}) AND {_KEPT}"
            out |= self._retry("reading the runs done", lambda sql=sql, part=part: {
                r[0] for r in self.db.execute(sql, (*part, LOST + "%"))})
        return out

    def count(self) -> int:
        """Rows in the runs table."""
        return self._retry("counting the runs", lambda: self.db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    def add(self, rows) -> None:
        """Commit finished runs in one transaction. A run already recorded keeps its first row, unless
        that row says its worker was lost. A locked database is retried for ≈LOCK_TRIES × 30 s."""
        names = ", ".join(map(_q, self.columns))
        update = ", ".join(f"{_q(c)} = excluded.{_q(c)}" for c in self.columns[1:])
        sql = (f"INSERT INTO runs ({names}) VALUES ({', '.join('?' * len(self.columns))}) ON CONFLICT(run_id) "
               f"DO UPDATE SET {update} WHERE runs.error LIKE '{LOST}%'")
        values = [tuple(_sql(row.get(c)) for c in self.columns) for row in rows]

        def write():
            with self.db:
                self.db.execute("BEGIN IMMEDIATE")
                self.db.executemany(sql, values)

        self._retry("recording the runs of a task (resume to run them)", write)

    def rows(self, ids=None) -> list[dict]:
        """Recorded rows (of ``ids`` only, when given) sorted by the swept keys, then run_id, in memory
        (an optimisation's generation; a sweep reads :class:`StudyRows`)."""
        return list(StudyRows(self.path, self.keys, self.booleans, ids=ids))

    def close(self) -> None:
        self.db.close()

    # --- exports ----------------------------------------------------------------------------
    def export(self, directory, rows) -> dict[str, Path]:
        """``results.csv`` (and ``results.parquet`` with pyarrow) of ``rows`` (an iterable that can be
        read twice, e.g. :class:`StudyRows`: the Parquet schema is one pass, its row groups another),
        atomically, in bounded memory."""
        directory = Path(directory)

        def write_csv(fh):
            text = io.TextIOWrapper(fh, encoding="utf-8", newline="")
            w = csv.writer(text, lineterminator="\n")
            w.writerow(self.columns)
            for r in rows:
                w.writerow([_text(r[c]) for c in self.columns])
            text.flush()
            text.detach()

        files = write_atomic(directory, {CSV: write_csv})
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            return files
        schema = _arrow_schema(pa, self.columns, rows)
        text = {f.name for f in schema if f.type == pa.string()}  # mixed columns (0.0 and "[…]"): as in the CSV

        def write_parquet(fh):
            with pq.ParquetWriter(fh, schema) as writer:
                it = iter(rows)
                while batch := list(islice(it, 65536)):
                    writer.write_table(pa.Table.from_pylist(
                        [{c: (_text(r[c]) if c in text and r[c] is not None else r[c]) for c in self.columns}
                         for r in batch], schema=schema))

        files.update(write_atomic(directory, {PARQUET: write_parquet}))
        return files


def retry(path, what: str, fn, undo=None):
    """``fn()`` with every SQLite statement in it retried while the database is locked by another
    process: SQLite's own busy wait of LOCK_TIMEOUT s per attempt, LOCK_TRIES attempts, then OSError
    naming the file. ``undo()`` runs before a retry (a half-done open is closed first)."""
    for attempt in range(LOCK_TRIES):
        try:
            return fn()
        except sqlite3.OperationalError as exc:
            if "locked" not in str(exc) and "busy" not in str(exc):
                raise OSError(f"{path}: {what}: {exc}") from None
            if undo is not None:
                undo()
            if attempt == LOCK_TRIES - 1:
                raise OSError(f"{path}: the database stayed locked by another process for "
                              f"{LOCK_TRIES * LOCK_TIMEOUT:.0f} s ({what}); close the program that holds it, "
                              "then resume") from None
            time.sleep(min(1.0, LOCK_TIMEOUT))
        except sqlite3.Error as exc:  # e.g. "database disk image is malformed", met mid-study
            raise OSError(f"{path}: {what}: {exc}; restore the study's database or start over with "
                          "--force") from None


class StudyRows(Sequence):
    """The rows of a study's database, sorted by the swept keys then run_id, read on demand.

    Iterating reads through a read-only cursor, :data:`FETCH` rows at a time, SQLite doing the sort
    (its sorter spills to disk): a study of 10⁶ runs is never held in memory. ``ids`` (any iterable of
    run ids, or ``None`` for every row) keeps the rows of one study when the database also holds rows
    of an earlier one (a ``--resume --force`` with other runs); they are held as a sorted array of
    8-byte integers. ``len`` counts once. Indexing reads up to the index: for a few rows, not a loop.
    """

    def __init__(self, path, keys, booleans=(), *, ids=None):
        self.path, self.keys = Path(path), list(keys)
        self.columns = columns_of(self.keys)
        self.booleans = set(booleans) | {"settled"}
        if ids is not None:  # run ids (hex), or their integers (eelsim.sweep.spec.RunStream.ids)
            ids = np.asarray(ids, dtype=np.uint64) if isinstance(ids, (array, np.ndarray)) else \
                np.fromiter((int(i, 16) for i in ids), dtype=np.uint64)
        self._ids = None if ids is None else np.unique(ids)
        self._len = None

    def _query(self, what: str, sql: str):
        """(connection, cursor) of ``sql`` on a read-only connection, through :func:`retry`."""
        import urllib.parse

        def run():
            db = sqlite3.connect(f"file:{urllib.parse.quote(str(self.path))}?mode=ro", uri=True,
                                 timeout=LOCK_TIMEOUT)
            try:
                return db, db.execute(sql)
            except BaseException:
                db.close()
                raise

        return retry(self.path, what, run)

    def _batches(self):
        order = ", ".join([*map(_q, self.keys), "run_id"])
        sql = f"SELECT {', '.join(map(_q, self.columns))} FROM runs ORDER BY {order}"
        db, cur = self._query("reading the runs", sql)
        try:
            while batch := cur.fetchmany(FETCH):
                if self._ids is not None:
                    want = np.fromiter((int(r[0], 16) for r in batch), dtype=np.uint64, count=len(batch))
                    at = np.minimum(np.searchsorted(self._ids, want), max(len(self._ids) - 1, 0))
                    keep = self._ids[at] == want if len(self._ids) else np.zeros(len(batch), bool)
                    batch = [r for r, k in zip(batch, keep, strict=True) if k]
                yield batch
        finally:
            db.close()

    def __iter__(self):
        bools = [i for i, c in enumerate(self.columns) if c in self.booleans]
        for batch in self._batches():
            for r in batch:
                row = dict(zip(self.columns, r, strict=True))
                for i in bools:
                    v = r[i]
                    row[self.columns[i]] = None if v is None else bool(v)
                yield row

    def __len__(self) -> int:
        if self._len is None:
            if self._ids is None:
                db, cur = self._query("counting the runs", "SELECT COUNT(*) FROM runs")
                try:
                    self._len = cur.fetchone()[0]
                finally:
                    db.close()
            else:
                self._len = sum(len(b) for b in self._batches())
        return self._len

    def __getitem__(self, i):
        if isinstance(i, slice):
            return list(self)[i]
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"row {i} of {n}")
        return next(islice(iter(self), i % n, None))

    def __repr__(self) -> str:
        return f"StudyRows({str(self.path)!r}, {len(self)} rows)"


def _sql(v):
    if isinstance(v, bool):
        return int(v)
    if hasattr(v, "item"):  # numpy scalars
        return v.item()
    return v


def _text(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)  # shortest string that reads back as the same double
    return str(v)


def _arrow_schema(pa, columns, rows):
    """Each column's Arrow type, from one pass over ``rows``."""
    seen = {c: [False, True, True] for c in columns}  # any value, all ints, all numbers
    for r in rows:
        for c in columns:
            v = r[c]
            if v is None:
                continue
            f = seen[c]
            f[0] = True
            num = isinstance(v, (int, float)) and not isinstance(v, bool)
            f[1] = f[1] and num and isinstance(v, int)
            f[2] = f[2] and num
    fields = []
    for c in columns:
        anyv, ints, nums = seen[c]
        if c == "settled":
            t = pa.bool_()
        elif anyv and ints and c != "wall_time":
            t = pa.int64()
        elif anyv and nums or c in METRIC_COLUMNS:
            t = pa.float64()
        else:
            t = pa.string()
        fields.append(pa.field(c, t))
    return pa.schema(fields)
