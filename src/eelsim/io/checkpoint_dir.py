"""The checkpoint directory as files: what belongs to a checkpoint, deleting it, its writer's lock.

:mod:`eelsim.io.checkpoints` reads and writes the checkpoint itself; this module only decides which
files in its directory are a checkpoint's (so nothing else is ever deleted), and holds the lock a
writer takes.
"""

from __future__ import annotations

import fcntl
import json
import re
from contextlib import contextmanager
from pathlib import Path

from .atomic import TEMP, sync_directory

__all__ = ["META", "LOCK", "PART", "check_checkpoint_dir", "clear_checkpoint", "lock_path", "remove_checkpoint",
           "writer_lock", "parts_of"]

META = "meta.json"
LOCK = ".lock"
PART = re.compile(r"^part-(\d{6})\.npz$")


def _is_ours(path: Path) -> bool:
    """An eelsim file of a checkpoint directory: meta.json, a part, a lock or a write temporary."""
    return path.name == META or bool(PART.match(path.name)) or bool(TEMP.match(path.name))


def check_checkpoint_dir(directory) -> None:
    """ValueError unless ``directory`` is absent or a directory (not a link) holding only an eelsim
    checkpoint's files: what :func:`clear_checkpoint` checks before deleting, checked before a run starts."""
    _foreign_or_none(Path(directory))


def _foreign_or_none(directory: Path) -> list | None:
    """The entries of a checkpoint directory (None: there is none); ValueError if it is not all eelsim's."""
    if directory.is_symlink() or directory.is_file():
        raise ValueError(f"{directory}: expected a checkpoint directory, found a file or a link; delete it or choose "
                         "another path")
    if not directory.is_dir():
        return None
    entries = list(directory.iterdir())
    foreign = [p.name for p in entries if not _is_ours(p) or p.is_dir() or p.is_symlink()]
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
    return entries


def clear_checkpoint(directory) -> None:
    """Delete an eelsim checkpoint directory: its own files, then the directory if that leaves it empty.
    ``meta.json`` goes first, so that a crash meanwhile leaves no checkpoint that claims missing parts
    (the run whose results are written is then recognised as finished).

    Raises ValueError (deleting nothing) if ``directory`` holds a file that is not eelsim's, or a
    ``meta.json`` that is not an eelsim checkpoint's."""
    directory = Path(directory)
    entries = _foreign_or_none(directory)
    if entries is None:
        return
    entries.sort(key=lambda p: p.name != META)
    for p in entries:
        p.unlink(missing_ok=True)
        if p.name == META:
            sync_directory(directory)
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


def parts_of(path) -> int:
    """The parts listed in the checkpoint at ``path`` (-1: no readable checkpoint there)."""
    try:
        return int(json.loads((path / META).read_text(encoding="utf-8"))["parts"])
    except (OSError, ValueError, KeyError, TypeError):
        return -1
