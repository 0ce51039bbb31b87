"""The rule for a single file a command writes (``eelsim export``, ``animate``, ``view``).

- An empty path, a directory, and anything at the path that is not a regular file (a symlink, a FIFO,
  a device, a socket) are refused: a link is never followed nor replaced by a regular file.
- The path must not be one of the command's inputs (``export --out robot.toml`` of ``robot.toml``).
- An existing regular file is replaced only when ``replace`` (the command's ``--force``); otherwise
  the file is published with ``os.link(tmp, path)``, which fails if the path exists, so no other
  writer's file appearing meanwhile is ever overwritten (no check-then-replace race).

:func:`check_output` applies the first three rules before any work; :func:`eelsim.io.atomic.publish`
(``replace=False``) publishes without replacing.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["check_output", "OutputExistsError"]


class OutputExistsError(FileExistsError):
    """The output file exists and the command was not asked to replace it."""


def _kind(mode: int) -> str:
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISDIR(mode):
        return "a directory"
    return "not a regular file"


def check_output(path, *, replace: bool, inputs=(), option: str | None = "--out") -> Path:
    """``path`` as a Path if a command may write it (see the module docstring); ValueError naming
    ``option`` (None: the path alone names it) otherwise, or :class:`OutputExistsError` for an existing
    file without ``replace``."""
    lead = f"{option}: " if option else ""
    if path is None or str(path).strip() == "":
        raise ValueError(f"{lead}expected a file name, got {str(path or '')!r}")
    p = Path(path)
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        st = None
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{lead}{p} is {_kind(st.st_mode)}; expected a regular file name (eelsim neither "
                         "follows nor replaces it)")
    for src in inputs:
        if src is not None and _same(p, Path(src)):
            raise ValueError(f"{lead}{p} is also the command's input; write to another file")
    if st is not None and not replace:
        raise OutputExistsError(f"{lead}{p} exists; pass --force to replace it")
    return p


def _same(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        return a.resolve() == b.resolve()
