"""Atomic file writing and the one JSON encoder of eelsim.

Every file eelsim writes goes through :func:`write_atomic`: it is written under a temporary name in
its own directory, flushed to disk, then renamed with ``os.replace``, so a reader never sees a
half-written file; if anything fails the temporaries are removed and no new file appears.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import socket
import uuid
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["write_atomic", "write_text", "write_bytes", "publish", "sync_directory", "jsonable", "json_text",
           "remove_orphans", "temp_name", "TEMP", "finish_writes"]

log = logging.getLogger(__name__)

TEMP = re.compile(r"^\.(?P<name>.+)\.(?:(?P<host>[A-Za-z0-9-]{1,32})-)?(?P<pid>\d+)\.[0-9a-f]{8}\.tmp$")


def _host() -> str:
    """This machine's name as it appears in temporary names (letters, digits and '-', ≤ 32)."""
    return (re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname()) or "host")[:32]


def temp_name(name: str) -> str:
    """The temporary name under which ``name`` is written: ``.NAME.HOST-PID.RANDOM.tmp`` (the host,
    so that a run on another machine sharing the folder is never taken for a dead local process)."""
    return f".{name}.{_host()}-{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def remove_orphans(directory) -> list[Path]:
    """Delete the temporaries of :func:`write_atomic` left in ``directory`` by a process that no longer
    runs (a killed run: SIGKILL leaves no chance to clean up); returns the paths removed."""
    removed, host = [], _host()
    try:
        entries = list(Path(directory).iterdir())
    except FileNotFoundError:
        return removed
    for path in entries:
        m = TEMP.match(path.name)
        if not m or m["host"] not in (None, host):  # another machine's: its PIDs mean nothing here
            continue
        if int(m["pid"]) != os.getpid() and not _alive(int(m["pid"])) and path.is_file():
            try:
                path.unlink()
                removed.append(path)
            except FileNotFoundError:
                pass
    if removed:
        log.info("removed %d temporary file(s) of a killed run in %s", len(removed), directory)
    return removed


def write_atomic(directory, writers: dict[str, Callable], *, replace: bool = True) -> dict[str, Path]:
    """Write several files of ``directory`` all-or-nothing.

    ``writers`` maps a file name to ``write(fh)`` filling a binary file object. Every file is written
    to a temporary name in the same directory (so the rename is atomic), flushed and fsynced, then
    all are renamed with ``os.replace`` — or, without ``replace``, published with ``os.link``, which
    fails with :class:`eelsim.io.outputs.OutputExistsError` if the name exists meanwhile. A name that
    is a symlink, a FIFO, a device or a directory is refused before anything is written (ValueError):
    it is neither followed nor replaced. On any error (or KeyboardInterrupt) the temporaries are
    deleted and the error is re-raised; files renamed before the failure of a later rename keep
    their complete new content. Returns file name → path.
    """
    from .outputs import check_output

    directory = Path(directory)
    for name in writers:
        check_output(directory / name, replace=True, option=None)
    directory.mkdir(parents=True, exist_ok=True)
    temps: dict[str, Path] = {}
    try:
        for name, write in writers.items():
            tmp = directory / temp_name(name)
            temps[name] = tmp
            with open(tmp, "xb") as fh:  # plain open honours the umask, unlike mkstemp's 0600
                write(fh)
                fh.flush()
                os.fsync(fh.fileno())
        done = {}
        for name in list(temps):
            publish(temps.pop(name), directory / name, replace=replace)
            done[name] = directory / name
        return done
    finally:
        for tmp in temps.values():
            try:
                tmp.unlink()
            except FileNotFoundError:
                pass


def publish(tmp: Path, path: Path, *, replace: bool) -> None:
    """A finished temporary ``tmp`` of the same directory becomes ``path``: renamed over it with
    ``replace``, else hard-linked (which fails, race-free, if ``path`` exists: OutputExistsError) and
    unlinked. ``tmp`` is gone afterwards either way."""
    if replace:
        try:
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        sync_directory(path.parent)
        return
    from .outputs import OutputExistsError

    try:
        os.link(tmp, path)
    except FileExistsError:
        raise OutputExistsError(f"{path} exists; pass --force to replace it") from None
    finally:
        tmp.unlink(missing_ok=True)
    sync_directory(path.parent)


def sync_directory(directory) -> None:
    """fsync a directory, so that a rename or unlink in it survives a power cut (the file's own fsync does
    not cover its name). Filesystems that cannot sync a directory are let be."""
    try:
        fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_bytes(path, data: bytes, *, replace: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically (the directory is created if missing); an existing file is
    replaced only with ``replace`` (see :func:`write_atomic`)."""
    path = Path(path)
    return write_atomic(path.parent, {path.name: lambda fh: fh.write(data)}, replace=replace)[path.name]


def write_text(path, text: str, *, replace: bool = True) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (``replace`` as :func:`write_bytes`)."""
    return write_bytes(path, text.encode("utf-8"), replace=replace)


def jsonable(obj):
    """Plain JSON values: numpy scalars and arrays converted, NaN and ±inf → None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def json_text(obj) -> str:
    """``obj`` as indented, valid JSON text (non-finite numbers written as null)."""
    return json.dumps(jsonable(obj), indent=2, ensure_ascii=False, allow_nan=False) + "\n"


def finish_writes(writer, pending, exc):
    """Shut down the one-worker ``writer`` once its write in flight (the future ``pending``) has landed
    whole, even if a second signal interrupts the wait (it is raised once the write is done); a write
    error hidden behind ``exc``, the error already leaving the caller, is logged and noted on it rather
    than lost. For a caller that writes in the background while it computes (io.checkpoints)."""
    interrupted = None
    while True:
        try:
            writer.shutdown(wait=True)
            break
        except KeyboardInterrupt as again:
            interrupted = again
    failed = None if pending is None or pending.cancelled() else pending.exception()
    if failed is not None and exc is not None and failed is not exc:
        log.error("a checkpoint chunk failed to write: %s", failed)
        exc.add_note(f"a checkpoint chunk also failed to write: {failed!r}")
    if interrupted is not None:
        raise interrupted
