"""The checkpoint of a long run: its files, its identity, resuming from it.

A checkpoint is a directory: ``meta.json`` (the run's identity and the parts done) and one
uncompressed ``part-NNNNNN.npz`` per chunk holding only that chunk's new samples. A checkpoint
therefore costs its new samples, not the whole history, and the bytes written over a run are
about the size of its results. Each part is written atomically before ``meta.json`` lists it, so a
crash at any instant leaves the last listed state readable; unlisted parts and temporaries left
by a killed run are removed when the checkpoint is next opened.

:func:`eelsim.runs.run_in_chunks` runs :func:`eelsim.simulate` chunk by chunk into such a
directory; this module only reads and writes it.
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
import re
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..sim.results import SERIES, SimulationResult
from .atomic import TEMP, remove_orphans, write_atomic, write_text
from .npz import Pieces, read_headers, read_member, write_npz

__all__ = ["Checkpoint", "load_checkpoint", "clear_checkpoint", "remove_checkpoint", "lock_path", "parts_of",
           "resume_checkpoint", "writer_lock", "CHECKPOINT_VERSION"]

log = logging.getLogger(__name__)

CHECKPOINT_VERSION = 2  # 1: one checkpoint.npz holding the whole history (read, and converted on resume)
META = "meta.json"
LOCK = ".lock"
_PART = re.compile(r"^part-(\d{6})\.npz$")
_IDENTITY = ("dt", "method", "record_every", "fingerprint", "n_modules")


def _part_name(i: int) -> str:
    return f"part-{i:06d}.npz"


class Checkpoint:
    """The parts of a chunked run in ``directory``: ``meta`` (dt, method, record_every, fingerprint,
    n_modules, steps done, parts) and the samples of every part, read one part at a time."""

    def __init__(self, directory, meta: dict):
        self.directory = Path(directory)
        self.meta = meta
        self._headers: dict[int, dict] = {}

    # -- reading -----------------------------------------------------------------------------
    @classmethod
    def open(cls, directory, *, write: bool = False) -> Checkpoint:
        """The checkpoint in ``directory``. Reading never changes it; ``write=True`` (a run that continues
        it, holding its lock) first removes what a killed writer left: temporaries and a part written
        but not yet listed in ``meta.json``."""
        directory = Path(directory)
        try:
            meta = json.loads((directory / META).read_text(encoding="utf-8"))
            if meta.get("version") != CHECKPOINT_VERSION:
                raise ValueError(f"version {meta.get('version')!r}, expected {CHECKPOINT_VERSION}")
            count = int(meta["parts"])
            for i in range(1, count + 1):
                if not (directory / _part_name(i)).is_file():
                    raise ValueError(f"part {_part_name(i)} is missing")
        except FileNotFoundError:
            raise FileNotFoundError(f"{directory}: no checkpoint ({META} missing)") from None
        except Exception as exc:  # noqa: BLE001 - any malformed checkpoint is refused in one line
            raise ValueError(f"{directory}: not a readable eelsim checkpoint ({exc})") from None
        if write:
            remove_orphans(directory)
            for path in directory.iterdir():
                m = _PART.match(path.name)
                if m and int(m[1]) > count:  # written, then killed before meta.json listed it
                    path.unlink()
        return cls(directory, meta)

    @property
    def steps(self) -> int:
        return int(self.meta["steps"])

    @property
    def samples(self) -> int:
        return int(self.meta["samples"])

    @property
    def parts(self) -> int:
        return int(self.meta["parts"])

    def _part_headers(self, i: int) -> dict:
        """The member headers of part i (0-based), read once."""
        headers = self._headers.get(i)
        if headers is None:
            headers = self._headers[i] = read_headers(self.directory / _part_name(i + 1))
        return headers

    def _part(self, i: int, names) -> dict[str, np.ndarray]:
        """Arrays of part i (0-based), memory-mapped (the parts are uncompressed)."""
        path, headers = self.directory / _part_name(i + 1), self._part_headers(i)
        return {k: read_member(path, k, headers[k], mmap=True) for k in names if k in headers}

    def names(self) -> tuple[str, ...]:
        """The series the parts hold (those of :data:`SERIES` that the run records)."""
        if not self.parts:
            return ()
        have = self._part_headers(0)
        return tuple(k for k in SERIES if k in have)

    def final_state(self) -> np.ndarray:
        """The state at the last sample, to continue the run bit for bit: (13,), or for a torque-driven
        run the whole (13 + 6n + m,) [head, Θ, Θ̇, controller] (as ``SimulationResult.final_state``)."""
        torque = "controller_state" in self._part_headers(self.parts - 1)
        names = ("head_position", "head_orientation", "head_twist") + (
            ("theta", "theta_dot", "controller_state") if torque else ())
        last = self._part(self.parts - 1, names)
        return np.concatenate([np.ravel(last[k][-1]) for k in names])

    def last_time(self) -> float:
        return float(self._part(self.parts - 1, ("time",))["time"][-1])

    def info(self) -> dict:
        return {"method": self.meta["method"], "dt": self.meta["dt"], "record_every": self.meta["record_every"],
                **({"model_fingerprint": self.meta["model_fingerprint"]} if self.meta.get("model_fingerprint")
                   else {})}

    def pieces(self) -> dict[str, Pieces]:
        """Every series as :class:`~eelsim.io.npz.Pieces` read part by part (for a streamed results file),
        with ``motor_power`` = Γ·q̇ when the motors are recorded."""
        N, first = self.samples, self._part_headers(0)
        out = {}
        for name in self.names():
            h = first[name]
            out[name] = Pieces((N,) + h.shape[1:], h.dtype,
                               lambda name=name: (self._part(i, (name,))[name] for i in range(self.parts)))
        if "motor_torques" in out:
            def power():
                for i in range(self.parts):
                    p = self._part(i, ("motor_torques", "motor_rates"))
                    yield p["motor_torques"] * p["motor_rates"]
            out["motor_power"] = Pieces(out["motor_torques"].shape, np.dtype(float), power)
        return out

    def result(self) -> SimulationResult:
        """The whole run in memory (each series allocated once and filled part by part)."""
        names = self.names()
        if not names:
            raise ValueError(f"{self.directory}: the checkpoint holds no samples yet")
        pieces = self.pieces()
        kw = {}
        for name in names:
            p = pieces[name]
            kw[name] = arr = np.empty(p.shape, p.dtype)
            row = 0
            for block in p.blocks():
                arr[row:row + len(block)] = block
                row += len(block)
        return SimulationResult(**kw, info=self.info())

    # -- writing -----------------------------------------------------------------------------
    @classmethod
    def create(cls, directory, identity: dict) -> Checkpoint:
        """An empty checkpoint in ``directory``: an earlier eelsim checkpoint there is cleared first; a
        directory holding anything else is refused (nothing but eelsim's own files is ever deleted)."""
        directory = Path(directory)
        clear_checkpoint(directory)
        directory.mkdir(parents=True, exist_ok=True)
        ck = cls(directory, {"version": CHECKPOINT_VERSION, **identity, "steps": 0, "parts": 0, "samples": 0})
        ck._write_meta()
        return ck

    def _write_meta(self):
        write_text(self.directory / META, json.dumps(self.meta, indent=1) + "\n")

    def append(self, part: SimulationResult, steps: int):
        """Add a chunk's result (its first sample repeats the previous chunk's last, unless it is the
        first part) and the steps done after it: the part file first, then ``meta.json``."""
        drop = 1 if self.parts else 0
        arrays = {name: value[drop:] for name, value in part.series().items()}
        name = _part_name(self.parts + 1)
        write_atomic(self.directory, {name: lambda fh: write_npz(fh, arrays)})
        self.meta.update(parts=self.parts + 1, samples=self.samples + int(arrays["time"].shape[0]), steps=int(steps))
        self._write_meta()

    def remove(self):
        """Delete the checkpoint and its lock file (the run is complete: its results file supersedes it)."""
        remove_checkpoint(self.directory)


def _is_ours(path: Path) -> bool:
    """An eelsim file of a checkpoint directory: meta.json, a part, a lock or a write temporary."""
    return path.name == META or bool(_PART.match(path.name)) or bool(TEMP.match(path.name))


def clear_checkpoint(directory) -> None:
    """Delete an eelsim checkpoint directory: its own files, then the directory if that leaves it empty.

    Raises ValueError (deleting nothing) if ``directory`` holds a file that is not eelsim's, or a
    ``meta.json`` that is not an eelsim checkpoint's."""
    directory = Path(directory)
    if directory.is_symlink() or directory.is_file():
        raise ValueError(f"{directory}: expected a checkpoint directory, found a file; delete it or choose another "
                         "path")
    if not directory.is_dir():
        return
    entries = list(directory.iterdir())
    foreign = [p.name for p in entries if not _is_ours(p) or p.is_dir()]
    meta = directory / META
    if not foreign and meta.exists():
        try:
            if json.loads(meta.read_text(encoding="utf-8")).get("version") is None:
                foreign = [META]
        except (ValueError, OSError, AttributeError):
            foreign = [META]
    if foreign:
        shown = ", ".join(sorted(foreign)[:3])
        raise ValueError(f"{directory}: holds files that are not an eelsim checkpoint's ({shown}); nothing was "
                         "deleted: choose another checkpoint path")
    for p in entries:
        p.unlink(missing_ok=True)
    try:
        directory.rmdir()  # only if empty
    except OSError:
        pass


def lock_path(directory) -> Path:
    """The lock file of a checkpoint: ``.NAME.lock`` beside it (so the directory can be renamed)."""
    directory = Path(directory)
    return directory.with_name(f".{directory.name}{LOCK}")


def remove_checkpoint(directory) -> None:
    """:func:`clear_checkpoint`, then its lock file (:func:`lock_path`)."""
    clear_checkpoint(directory)
    lock_path(directory).unlink(missing_ok=True)


@contextmanager
def writer_lock(directory: Path):
    """An exclusive lock on the checkpoint (:func:`lock_path`, held while the run writes): a second run
    that would continue or restart the same checkpoint is refused instead of deleting its parts."""
    directory.parent.mkdir(parents=True, exist_ok=True)
    fh = open(lock_path(directory), "a+b")  # noqa: SIM115 - held for the whole run
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.close()
        raise ValueError(f"{directory}: another eelsim run is writing this checkpoint now") from None
    try:
        yield
    finally:
        fh.close()  # releases the lock


def _convert_v1(legacy: Path, directory: Path) -> Checkpoint:
    """A version-1 checkpoint file (the whole history in one .npz) as a one-part checkpoint directory,
    built beside it and renamed into place, so that a crash at any instant keeps one of the two."""
    result, meta = _load_v1(legacy)
    tmp = directory.with_name(f".{directory.name}.converting")
    if tmp.exists():
        clear_checkpoint(tmp)
    ck = Checkpoint.create(tmp, {k: meta.get(k) for k in _IDENTITY})
    ck.append(result, int(meta["steps"]))
    if legacy == directory:  # the same path: park the file, move the directory in, then drop the file
        parked = legacy.with_name(f".{legacy.name}.v1")
        os.replace(legacy, parked)
        os.replace(tmp, directory)
        parked.unlink()
    else:
        clear_checkpoint(directory)  # an empty (0-part) directory of an earlier conversion or start
        os.replace(tmp, directory)
        legacy.unlink()
    return Checkpoint.open(directory, write=True)


def _load_v1(path: Path) -> tuple[SimulationResult, dict]:
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files if k in SERIES or k == "_meta"}
        meta = json.loads(str(arrays.pop("_meta")))
        result = SimulationResult(**{name: arrays.get(name) for name in SERIES},
                                  info={"method": meta["method"], "dt": meta["dt"]})
    except Exception as exc:  # noqa: BLE001
        raise ValueError(f"{path}: not a readable eelsim checkpoint ({exc})") from None
    return result, meta


def load_checkpoint(path) -> tuple[SimulationResult, dict]:
    """The partial result and the metadata (steps done, dt, method, fingerprint) of a checkpoint
    (a checkpoint directory, or a version-1 ``checkpoint.npz``)."""
    path = Path(path)
    if path.is_file():
        return _load_v1(path)
    ck = Checkpoint.open(path)
    return ck.result(), dict(ck.meta)


def resume_checkpoint(path: Path, identity: dict, total: int, duration: float) -> Checkpoint | None:
    """The checkpoint at ``path`` opened to continue a run of ``identity`` (a version-1 file is converted),
    None if there is none; ValueError if it belongs to another run or cannot be continued."""
    legacy = path.with_suffix(".npz") if path.suffix != ".npz" else path
    parked = legacy.with_name(f".{legacy.name}.v1")
    if parked.is_file() and not legacy.exists() and not (path / META).exists():
        os.replace(parked, legacy)  # a conversion killed between its two renames
    if (path / META).is_file() and not (legacy.is_file() and parts_of(path) == 0):
        ck = Checkpoint.open(path, write=True)
    elif legacy.is_file():
        ck = _convert_v1(legacy, path)
        log.info("converted the version-1 checkpoint %s to %s", legacy, path)
    else:
        return None
    for key in _IDENTITY:
        if ck.meta.get(key) != identity[key]:
            raise ValueError(f"{path}: the checkpoint was written by another run ({key} = {ck.meta.get(key)!r}, "
                             f"this run has {identity[key]!r}); delete it or run without --resume")
    if ck.steps > total:
        raise ValueError(f"{path}: the checkpoint is at t = {ck.last_time():g} s, beyond the duration {duration:g} s")
    if ck.steps < total and ck.steps % identity["record_every"]:
        raise ValueError(f"{path}: the checkpoint ends at step {ck.steps}, the end of a shorter run and not a multiple "
                         f"of record_every = {identity['record_every']}; continuing it to a longer duration would "
                         "shift every later sample: rerun with its own duration or start afresh")
    return ck


def parts_of(path) -> int:
    """The parts listed in the checkpoint at ``path`` (-1: no readable checkpoint there)."""
    try:
        return int(json.loads((path / META).read_text(encoding="utf-8"))["parts"])
    except (OSError, ValueError, KeyError, TypeError):
        return -1
