"""The lock of an output folder: one live writer at a time, ``--force`` included.

A command that writes a run or study folder takes ``flock(LOCK_EX | LOCK_NB)`` on ``DIR/.eelsim.lock``
before it inspects or deletes anything there, and holds it until it returns (results, summary and
figures included). The file is opened with ``O_NOFOLLOW`` (a symlink there is refused) and is never
deleted by ``--force`` or by a cleanup; after locking, the acquirer checks that the path still names
the file it locked (same device and inode), so a file replaced meanwhile cannot hand two writers two
different locks. The holder writes who it is (pid, host, command, start time) into the file; a refused
writer names it. A folder the lock created and the command left empty is removed at release.

Forked children (the sweep's pool workers) inherit the descriptor, and with it the lock: they call
:func:`close_inherited` first. One host only: flock does not reach across machines sharing a folder
(neither does SQLite's WAL); a filesystem where flock fails is refused.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import sys
import time
from pathlib import Path

from ..errors import FolderBusyError

__all__ = ["LOCK_NAME", "FolderLock", "lock_folder", "close_inherited"]

LOCK_NAME = ".eelsim.lock"
_HELD: set[int] = set()  # the descriptors of the locks this process holds


class FolderLock:
    """A held lock (see the module docstring); :meth:`release` (or leaving the ``with``) lets it go."""

    def __init__(self, path: Path, fd: int, created: bool):
        self.path, self.fd, self.created = path, fd, created

    def release(self) -> None:
        if self.fd < 0:
            return
        try:
            if self.created and [p.name for p in self.path.iterdir()] == [LOCK_NAME]:
                (self.path / LOCK_NAME).unlink()  # before the close: a new acquirer re-checks the inode
                self.path.rmdir()
        except OSError:
            pass
        _HELD.discard(self.fd)
        os.close(self.fd)
        self.fd = -1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def _holder(fd: int) -> dict | None:
    """What the holder wrote in the lock; a holder that has just locked may not have written it yet, so a
    few tries over ≈0.1 s before giving up."""
    for _ in range(20):
        try:
            h = json.loads(os.pread(fd, 4096, 0).decode("utf-8"))
            if isinstance(h, dict):
                return h
        except (OSError, ValueError, UnicodeDecodeError):
            pass
        time.sleep(0.005)
    return None


def _describe(h: dict | None) -> str:
    if not isinstance(h, dict):
        return "another eelsim process"
    return (f"pid {h.get('pid')} on {h.get('host')} ({h.get('command')!r}, since "
            f"{time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(h.get('start', 0)))})")


def lock_folder(path, *, key: str = "--out", command: str | None = None) -> FolderLock:
    """Take the lock of folder ``path`` (created if missing), or raise :class:`~eelsim.FolderBusyError`
    naming the live holder (``key`` names the option or config key of the folder)."""
    path = Path(path)
    created = not path.exists()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(f"{key}: cannot write into {path}: {exc.strerror or exc}") from None
    lock = path / LOCK_NAME
    for _ in range(10):  # another acquirer may remove or replace the file between our open and our flock
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise FolderBusyError(f"{key}: cannot open the lock {lock} ({exc.strerror or exc}; a symlink there is "
                                  "refused)", path=path) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise FolderBusyError(f"{key}: {path} is being written by {_describe(holder)}; wait for it to finish or "
                                  "choose another folder", path=path, holder=holder) from None
        except OSError as exc:
            os.close(fd)
            raise FolderBusyError(f"{key}: cannot lock {lock} ({exc.strerror or exc}); eelsim needs a filesystem "
                                  "with flock for its output folders", path=path) from None
        try:
            st, fst = os.stat(lock, follow_symlinks=False), os.fstat(fd)
            same = (st.st_dev, st.st_ino) == (fst.st_dev, fst.st_ino)
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    else:
        raise FolderBusyError(f"{key}: the lock {lock} keeps changing; another process is replacing it", path=path)
    me = {"pid": os.getpid(), "host": socket.gethostname(), "start": time.time(),
          "command": command or " ".join(["eelsim", *sys.argv[1:]])}
    os.ftruncate(fd, 0)  # an earlier holder's record must not be read as ours (readers retry an empty one)
    os.pwrite(fd, (json.dumps(me) + "\n").encode("utf-8"), 0)
    _HELD.add(fd)
    return FolderLock(path, fd, created)


def close_inherited() -> None:
    """In a forked child: close the lock descriptors inherited from the parent (else the child would hold
    the parent's folders locked after the parent's death)."""
    for fd in list(_HELD):
        try:
            os.close(fd)
        except OSError:
            pass
        _HELD.discard(fd)
