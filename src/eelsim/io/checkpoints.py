"""The checkpoint of a long run: its files, its identity, resuming from it.

A checkpoint is a directory: ``meta.json`` (the run's identity and the parts done) and one
uncompressed ``part-NNNNNN.npz`` per chunk holding only that chunk's new samples. A checkpoint
therefore costs its new samples, not the whole history, and the bytes written over a run are
about the size of its results. Each part is written atomically before ``meta.json`` lists it, so a
crash at any instant leaves the last listed state readable; unlisted parts and temporaries left
by a killed run are removed when the checkpoint is next opened.

Nothing in it is trusted unread (docs/results.md, "Checkpoints"). Every part holds a small member
``_part`` (the run's id, eelsim version and fingerprints, its index, the steps before and after it,
its first and last time and sample count, and the previous part's CRC), and ``meta.json`` holds
the last part's CRC: the CRC of a part is one CRC-32 over its members' zip CRC-32s, each of which
covers the member's ``.npy`` header and data. Opening a checkpoint (to resume it, to load it, to
assemble its results) reads every part through zipfile, which checks each member's CRC, and checks
the chain: a damaged, foreign, missing, swapped or reordered part, or counts in ``meta.json`` that
the parts do not add up to, is refused naming the file — except a damaged or missing *last* part,
which a resume drops with a warning, continuing exactly from the part before.

:func:`eelsim.runs.run_in_chunks` runs :func:`eelsim.simulate` chunk by chunk into such a
directory; this module only reads and writes it.
"""

from __future__ import annotations

import json
import logging
import os
import stat
import uuid
import zipfile
import zlib
from pathlib import Path

import numpy as np

from ..sim.results import SERIES, SimulationResult
from .atomic import remove_orphans, sync_directory, write_atomic, write_text
from .checkpoint_dir import (
    META,
    PART,
    check_checkpoint_dir,
    clear_checkpoint,
    lock_path,
    parts_of,
    remove_checkpoint,
    writer_lock,
)
from .npz import Pieces, read_headers, read_member, verify_crcs, write_npz

__all__ = ["Checkpoint", "DamagedPart", "PART_RECORD", "part_crc", "load_checkpoint", "clear_checkpoint",
           "remove_checkpoint", "lock_path", "parts_of", "resume_checkpoint", "writer_lock", "check_checkpoint_dir",
           "CHECKPOINT_VERSION"]

log = logging.getLogger(__name__)

CHECKPOINT_VERSION = 3  # 1: one checkpoint.npz holding the whole history (read, and converted on resume);
#                        2: parts without their _part record (refused: they cannot be verified)
PART_RECORD = "_part"  # the member of a part that ties it to its run and its place
_IDENTITY = ("dt", "method", "record_every", "fingerprint", "n_modules", "model_fingerprint", "eelsim_version",
             "stop_ranges")  # the stops: a run resumed under other stops (or none) would change its physics
_RECORD_IDENTITY = ("run_id", "fingerprint", "model_fingerprint", "eelsim_version")  # what each part repeats


class DamagedPart(ValueError):
    """A part that fails its checks (:meth:`Checkpoint.verify`); ``index`` is its number (1-based)."""

    def __init__(self, path: Path, index: int, why: str):
        super().__init__(f"{path}: {why}")
        self.index = index


def part_crc(crcs: dict) -> int:
    """The CRC of a part: one CRC-32 over its members' CRC-32s, by sorted name."""
    return zlib.crc32("".join(f"{n}:{c:08x};" for n, c in sorted(crcs.items())).encode())


def _part_name(i: int) -> str:
    return f"part-{i:06d}.npz"


class Checkpoint:
    """The parts of a chunked run in ``directory``: ``meta`` (dt, method, record_every, fingerprint,
    n_modules, steps done, parts) and the samples of every part, read one part at a time."""

    def __init__(self, directory, meta: dict):
        self.directory = Path(directory)
        self.meta = meta
        self._headers: dict[int, dict] = {}
        self._chain: list[dict] = []  # the records of the parts verified so far (or written by this process)

    # -- reading -----------------------------------------------------------------------------
    @classmethod
    def open(cls, directory, *, write: bool = False) -> Checkpoint:
        """The checkpoint in ``directory``, verified (:meth:`verify`); reading never changes it. With
        ``write=True`` (a run that continues it, holding its lock) the caller verifies it, then calls
        :meth:`remove_unlisted` (see :func:`resume_checkpoint`)."""
        directory = Path(directory)
        try:
            meta = json.loads((directory / META).read_text(encoding="utf-8"))
            if not isinstance(meta, dict):
                raise ValueError("not a JSON object")
            if meta.get("version") != CHECKPOINT_VERSION:
                older = isinstance(meta.get("version"), int) and meta["version"] < CHECKPOINT_VERSION
                raise ValueError(f"version {meta.get('version')!r}, expected {CHECKPOINT_VERSION}"
                                 + ("; written by an older eelsim, its parts cannot be verified: start afresh"
                                    if older else ""))
            int(meta["parts"]), int(meta["steps"]), int(meta["samples"]), str(meta["run_id"])  # noqa: B018 - present and typed
        except FileNotFoundError:
            raise FileNotFoundError(f"{directory}: no checkpoint ({META} missing)") from None
        except Exception as exc:  # noqa: BLE001 - any malformed checkpoint is refused in one line
            raise ValueError(f"{directory / META}: not a readable eelsim checkpoint ({exc})") from None
        ck = cls(directory, meta)
        if not write:
            ck.verify()
        return ck

    def remove_unlisted(self) -> None:
        """Remove what a killed writer left — temporaries, and a part written but not yet listed in
        ``meta.json`` — once the listed parts and meta.json have passed :meth:`verify` (a damaged meta.json
        must not make good parts look unlisted)."""
        remove_orphans(self.directory)
        for path in self.directory.iterdir():
            m = PART.match(path.name)
            if m and int(m[1]) > self.parts:
                path.unlink()

    def verify(self) -> None:
        """Check every part not checked yet, in order (see the module docstring), then meta.json's counts
        against them. Raises :class:`DamagedPart` (a part) or ValueError (meta.json), naming the file."""
        prev = self._chain[-1] if self._chain else None
        for i in range(len(self._chain), self.parts):
            prev = self._verify_part(i, prev)
            self._chain.append(prev)
        steps, samples, crc = self._chain_counts()
        if (self.steps, self.samples, self.meta.get("last_crc")) != (steps, samples, crc):
            raise ValueError(f"{self.directory / META}: says {self.steps} steps, {self.samples} samples and last "
                             f"CRC {self.meta.get('last_crc')!r}, but its parts hold {steps} steps, {samples} "
                             f"samples and end with CRC {crc!r}: edited or damaged; start afresh")

    def _chain_counts(self) -> tuple:
        """(steps, samples, last CRC) that the parts verified or written so far add up to."""
        last = self._chain[-1] if self._chain else {"steps": 0, "crc": None}
        return last["steps"], sum(r["samples"] for r in self._chain), last["crc"]

    def _verify_part(self, i: int, prev: dict | None) -> dict:
        """Part i (0-based) checked after ``prev`` (the record of part i − 1, with its "crc"); its record."""
        path, index = self.directory / _part_name(i + 1), i + 1
        try:
            mode = os.lstat(path).st_mode
        except FileNotFoundError:
            raise DamagedPart(path, index, "is missing") from None
        if not stat.S_ISREG(mode):
            raise DamagedPart(path, index, "is not a regular file (a link?): a checkpoint's parts are its own files")
        try:
            crcs = verify_crcs(path)
            with zipfile.ZipFile(path) as zf, zf.open(PART_RECORD + ".npy") as fh:
                rec = json.loads(np.lib.format.read_array(fh, allow_pickle=False).tobytes().decode("utf-8"))
            rows = rec["samples"]  # what the header of `time` says is checked when the part is read
        except (ValueError, KeyError, TypeError, UnicodeDecodeError, AttributeError, zipfile.BadZipFile) as exc:
            raise DamagedPart(path, index, f"is damaged ({exc})") from None
        if not isinstance(rec, dict) or not all(isinstance(rec.get(k), int) and not isinstance(rec.get(k), bool)
                                                for k in ("index", "start_step", "steps", "samples")):
            raise DamagedPart(path, index, "is damaged (its _part record is not what eelsim writes)")
        mine = {k: self.meta.get(k) for k in _RECORD_IDENTITY}
        theirs = {k: rec.get(k) for k in mine}
        if theirs != mine:
            key = next(k for k in mine if theirs[k] != mine[k])
            raise DamagedPart(path, index, f"belongs to another run ({key} {theirs[key]!r}, this checkpoint's is "
                                           f"{mine[key]!r})")
        want = {"index": index, "start_step": prev["steps"] if prev else 0,
                "previous_crc": prev["crc"] if prev else None}
        got = {k: rec.get(k) for k in want}
        if got != want:
            key = next(k for k in want if got[k] != want[k])
            raise DamagedPart(path, index, f"is out of place: its {key} is {got[key]!r}, part {index} needs "
                                           f"{want[key]!r} (parts swapped, copied or renamed?)")
        if prev is not None and rows and prev["last_time"] is not None and not rec["first_time"] > prev["last_time"]:
            raise DamagedPart(path, index, f"starts at t = {rec['first_time']!r}, not after the previous part's "
                                           f"{prev['last_time']!r}")
        return {**rec, "crc": part_crc(crcs)}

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
            path = self.directory / _part_name(i + 1)
            headers = read_headers(path)
            if i < len(self._chain) and any(h.shape[:1] != (self._chain[i]["samples"],) for k, h in headers.items()
                                            if k in SERIES):
                raise DamagedPart(path, i + 1, f"holds series of other lengths than its {self._chain[i]['samples']} "
                                               "samples")
            self._headers[i] = headers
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
        run the whole (13 + 6n + m + d,) [head, Θ, Θ̇, controller, stops] (as ``SimulationResult.final_state``)."""
        have = self._part_headers(self.parts - 1)
        names = ("head_position", "head_orientation", "head_twist") + (
            ("theta", "theta_dot", "controller_state") if "controller_state" in have else ()) + (
            ("stop_dissipation",) if "stop_dissipation" in have else ())
        last = self._part(self.parts - 1, names)
        return np.concatenate([np.ravel(last[k][-1]) for k in names])

    def last_time(self) -> float:
        return float(self._part(self.parts - 1, ("time",))["time"][-1])

    def info(self) -> dict:
        return {"method": self.meta["method"], "dt": self.meta["dt"], "record_every": self.meta["record_every"],
                **({"model_fingerprint": self.meta["model_fingerprint"]} if self.meta.get("model_fingerprint")
                   else {}), **({"stop_ranges": self.meta["stop_ranges"]} if self.meta.get("stop_ranges") else {})}

    def pieces(self) -> dict[str, Pieces]:
        """Every series as :class:`~eelsim.io.npz.Pieces` read part by part (for a streamed results file),
        with ``motor_power`` = Γ·q̇ when the motors are recorded."""
        self.verify()  # what the results file certifies with fresh CRCs must have passed the parts' own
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
        ck = cls(directory, {"version": CHECKPOINT_VERSION, **identity, "run_id": uuid.uuid4().hex, "steps": 0,
                             "parts": 0, "samples": 0, "last_crc": None})
        ck._write_meta()
        return ck

    def _write_meta(self):
        write_text(self.directory / META, json.dumps(self.meta, indent=1) + "\n")

    def append(self, part: SimulationResult, steps: int):
        """Add a chunk's result (its first sample repeats the previous chunk's last, unless it is the
        first part) and the steps done after it: the part file first, then ``meta.json``."""
        drop = 1 if self.parts else 0
        arrays = {name: value[drop:] for name, value in part.series().items()}
        t = arrays["time"]
        self.verify()  # the chain this part extends (free when this process wrote it)
        rec = {k: self.meta.get(k) for k in _RECORD_IDENTITY}
        rec.update(index=self.parts + 1, start_step=self.steps, steps=int(steps), samples=int(t.shape[0]),
                   first_time=float(t[0]) if t.size else None, last_time=float(t[-1]) if t.size else None,
                   previous_crc=self.meta.get("last_crc"))
        arrays[PART_RECORD] = np.frombuffer(json.dumps(rec).encode("utf-8"), dtype=np.uint8)
        crcs = {}
        write_atomic(self.directory, {_part_name(self.parts + 1): lambda fh: crcs.update(write_npz(fh, arrays))})
        self._chain.append({**rec, "crc": part_crc(crcs)})
        self.meta.update(parts=self.parts + 1, samples=self.samples + rec["samples"], steps=int(steps),
                         last_crc=self._chain[-1]["crc"])
        self._write_meta()

    def drop_last(self) -> None:
        """Forget the last part (damaged or missing: a resume continues exactly from the one before it)."""
        n = self.parts - 1
        self._chain = self._chain[:n]
        steps, samples, crc = self._chain_counts()
        self.meta.update(parts=n, samples=samples, steps=steps, last_crc=crc)
        self._headers.pop(n, None)
        self._write_meta()  # first: a crash now leaves a consistent checkpoint and an orphan part
        (self.directory / _part_name(n + 1)).unlink(missing_ok=True)
        sync_directory(self.directory)

    def remove(self):
        """Delete the checkpoint and its lock file (the run is complete: its results file supersedes it)."""
        remove_checkpoint(self.directory)


def _convert_v1(legacy: Path, directory: Path, identity: dict) -> Checkpoint:
    """A version-1 checkpoint file (the whole history in one .npz) as a one-part checkpoint directory,
    built beside it and renamed into place, so that a crash at any instant keeps one of the two."""
    result, meta = _load_v1(legacy)
    tmp = directory.with_name(f".{directory.name}.converting")
    if tmp.exists():
        clear_checkpoint(tmp)
    # a version-1 file has no model fingerprint nor eelsim version: the resuming run's stand in
    ck = Checkpoint.create(tmp, {k: meta.get(k, identity.get(k)) for k in _IDENTITY})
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
        ck = _convert_v1(legacy, path, identity)
        log.info("converted the version-1 checkpoint %s to %s", legacy, path)
    else:
        return None
    for key in _IDENTITY:
        if ck.meta.get(key) != identity.get(key):
            raise ValueError(f"{path}: the checkpoint was written by another run ({key} = {ck.meta.get(key)!r}, "
                             f"this run has {identity.get(key)!r}); delete it or run without --resume")
    try:
        ck.verify()
    except DamagedPart as exc:
        if exc.index != ck.parts:  # only the last part may be dropped: the one a crash or a full disk hits
            raise
        log.warning("%s; resuming from the part before it", exc)
        ck.drop_last()
        ck.verify()
    ck.remove_unlisted()
    if ck.steps > total:
        raise ValueError(f"{path}: the checkpoint is at t = {ck.last_time():g} s, beyond the duration {duration:g} s")
    if ck.steps < total and ck.steps % identity["record_every"]:
        raise ValueError(f"{path}: the checkpoint ends at step {ck.steps}, the end of a shorter run and not a multiple "
                         f"of record_every = {identity['record_every']}; continuing it to a longer duration would "
                         "shift every later sample: rerun with its own duration or start afresh")
    return ck
