"""An output directory that holds one run: what eelsim wrote there, and the rules for reusing it.

``DIR/.eelsim-manifest.json`` lists every file eelsim wrote into ``DIR`` (updated as they are
written), so a later run knows what belongs to a run and ``--force`` deletes exactly those files,
never anything else. On start, in this order:

1. temporaries left by a killed run (``.NAME.PID.RANDOM.tmp`` of a process that no longer runs) are
   removed, in ``DIR`` and in its checkpoint;
2. a directory holding another run (a manifest, a results file or a checkpoint) is refused unless
   ``resume`` (continue its checkpoint) or ``force`` (empty it of that run's files first);
3. the manifest is written at once, so an unwritable directory is refused before any work.

A run that fails before writing anything leaves no empty directory behind (:meth:`RunDir.discard`).
Commands that add files to a directory without a run of their own (``eelsim plot``,
``compare-fluids``) go through :meth:`RunDir.claim` and :meth:`RunDir.add`: they replace a file
only if the manifest lists it (or with ``--force``), and list what they wrote.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import ConfigError
from ..io.atomic import remove_orphans, write_text
from ..io.checkpoints import META, check_checkpoint_dir, parts_of, remove_checkpoint

__all__ = ["RunDir", "AlreadyFinished", "MANIFEST", "PRODUCTS"]

MANIFEST = ".eelsim-manifest.json"
CHECKPOINT = "checkpoint"
LEGACY_CHECKPOINT = "checkpoint.npz"
# what an eelsim without a manifest wrote (removed by --force when there is no manifest)
PRODUCTS = ("results.npz", "head.csv", "config.json", "summary.json", LEGACY_CHECKPOINT)


class AlreadyFinished(Exception):  # noqa: N818 - not an error: `eelsim simulate --resume` exits 0 on it
    """``--resume`` of a run folder whose run completed (its results listed, no checkpoint left)."""


def _figure_names() -> tuple[str, ...]:
    from ..viz.plots import FIGURES

    return tuple(FIGURES)


class RunDir:
    """The output directory of one run (see the module docstring)."""

    def __init__(self, path, *, key: str = "output.dir"):
        self.path = Path(path)
        self.key = key
        self.created = False
        self.files: list[str] = []

    @property
    def checkpoint(self) -> Path:
        return self.path / CHECKPOINT

    def has_checkpoint(self) -> bool:
        return (self.checkpoint / META).is_file() or (self.path / LEGACY_CHECKPOINT).is_file()

    def _read_manifest(self) -> tuple[bool, list[str] | None]:
        """(readable, files): files None without a manifest; an unreadable one (not the JSON eelsim writes)
        gives (False, []): it still marks the directory as a run's, but says nothing of which files."""
        try:
            files = json.loads((self.path / MANIFEST).read_text(encoding="utf-8"))["files"]
        except FileNotFoundError:
            return True, None
        except (ValueError, KeyError, TypeError):
            return False, []
        if not isinstance(files, list):
            return False, []
        return True, [str(f) for f in files if "/" not in str(f) and str(f) not in ("", ".", "..")]

    def _manifest(self) -> list[str] | None:
        return self._read_manifest()[1]

    def _known(self) -> set[str]:
        return set(PRODUCTS) | set(_figure_names()) | {CHECKPOINT} | set(self._manifest() or ())

    def is_eelsims(self) -> bool:
        """Whether the directory holds an eelsim run: a manifest, eelsim's config.json, or a checkpoint."""
        if (self.path / MANIFEST).is_file() or (self.checkpoint / META).is_file():
            return True
        try:
            return "eelsim_version" in json.loads((self.path / "config.json").read_text(encoding="utf-8"))
        except (OSError, ValueError, TypeError):
            return False

    def held(self) -> list[str]:
        """The names in the directory that belong to an earlier run (empty: none)."""
        if not self.path.is_dir():
            return []
        known = self._known()
        return sorted(p.name for p in self.path.iterdir() if p.name in known)

    def _not_ours(self, names, advice: str) -> ConfigError:
        """The refusal of files of eelsim's names that eelsim did not write there (never replaced)."""
        return ConfigError(f"{self.key}: {self.path} holds files that eelsim did not write but would replace "
                           f"({', '.join(names[:5])}); {advice}", key=self.key, value=str(self.path))

    def _unreadable(self) -> ConfigError:
        """The refusal when the manifest cannot be read: which files are eelsim's is then unknown."""
        return ConfigError(f"{self.key}: {self.path / MANIFEST} is unreadable, so eelsim cannot tell its files from "
                           "yours; restore it or choose another --out", key=self.key, value=str(self.path))

    def finished(self, config: dict | None = None) -> bool:
        """Whether the folder holds a completed run — its results file listed and present, no checkpoint —
        of ``config`` (the resolved config, as its config.json stores it; None: of any config)."""
        if self.has_checkpoint() or "results.npz" not in (self._manifest() or ()) or \
                not (self.path / "results.npz").is_file():
            return False
        if config is None:
            return True
        try:
            stored = json.loads((self.path / "config.json").read_text(encoding="utf-8"))["config"]
        except (OSError, ValueError, KeyError, TypeError):
            return False

        def same(c):
            return json.dumps({k: v for k, v in c.items() if k != "output"}, sort_keys=True, default=str)
        return isinstance(stored, dict) and same(stored) == same(config)

    def _failed(self) -> str | None:
        """summary.json's status when it says the run failed mid-run (its results are partial), else None."""
        try:
            status = json.loads((self.path / "summary.json").read_text(encoding="utf-8")).get("status")
        except (OSError, ValueError, AttributeError):
            return None
        return status[len("failed: "):] if isinstance(status, str) and status.startswith("failed: ") else None

    def prepare(self, *, resume: bool = False, force: bool = False, config: dict | None = None) -> None:
        """Orphans removed, the no-overwrite rule applied, the manifest written (see module docstring)."""
        if self.path.is_symlink():
            raise ConfigError(f"{self.key}: {self.path} is a symbolic link; give the folder itself", key=self.key,
                              value=str(self.path))
        held = self.held()
        links = [n for n in {*held, CHECKPOINT, MANIFEST} if (self.path / n).is_symlink()]
        if links:  # eelsim writes and deletes only its own files here, never through a link
            raise ConfigError(f"{self.key}: {self.path / sorted(links)[0]} is a symbolic link; eelsim does not write "
                              "or delete through links: remove it or choose another --out", key=self.key,
                              value=str(self.path))
        if held and not self.is_eelsims():  # files of eelsim's names that eelsim did not write: never touched
            raise self._not_ours(held, "choose another --out")
        readable, listed = self._read_manifest()
        if held and not readable:  # which files are ours?
            raise self._unreadable()
        try:
            check_checkpoint_dir(self.checkpoint)  # before the run, not when it removes its checkpoint at the end
        except ValueError as exc:
            raise ConfigError(f"{self.key}: {exc}", key=self.key, value=str(self.path)) from None
        failed = self._failed() if resume and self.finished(config) else None
        if failed is not None:  # its results end where it failed; resuming would fail there again
            raise ConfigError(f"--resume: {self.path} holds a run that failed ({failed}); its results end there "
                              "and resuming would fail at the same step: change the config and pass --force",
                              key="--resume", value=str(self.path))
        if resume and self.finished(config):  # the same run, complete: nothing to do
            if self.checkpoint.is_dir():
                remove_checkpoint(self.checkpoint)  # what a crash left of the finished run's checkpoint removal
            raise AlreadyFinished(f"{self.path}: the run is already finished (results.npz); nothing to resume")
        for d in (self.path, self.checkpoint):
            if d.is_dir():
                remove_orphans(d)
        held = self.held()
        foreign = [n for n in held if listed is not None and n not in listed and n not in (CHECKPOINT, MANIFEST)
                   and (self.path / n).is_file()]
        if foreign and (force or resume):  # the run would write these names over files it did not write
            raise self._not_ours(foreign, "move them or choose another --out")
        if held and force:
            self.clear()
        elif held and not (resume and self.has_checkpoint()):
            shown = ", ".join(held[:5]) + (", …" if len(held) > 5 else "")
            why = (f"--resume: {self.path} has no checkpoint to continue, but holds a finished run ({shown}); "
                   if resume else f"{self.key}: {self.path} holds another run ({shown}); ")
            raise ConfigError(why + "pass --force to replace it" + ("" if resume else ", --resume to continue its "
                              "checkpoint") + ", or choose another --out", key=self.key, value=str(self.path))
        self.created = not self.path.exists()
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self.files = [n for n in (self._manifest() or []) if (self.path / n).exists()] if resume else []
            self._write()
        except OSError as exc:
            self.discard()
            raise OSError(f"{self.key}: cannot write into {self.path}: {exc.strerror or exc}") from None

    def claim(self, names, *, force: bool = False) -> None:
        """Before writing ``names`` into the directory outside a run (plot, compare-fluids): a file of one
        of those names is replaced only if eelsim wrote it (the manifest lists it), or with ``force``; a
        manifest eelsim cannot read is refused whenever such a file exists (whose file is it?)."""
        present = sorted(n for n in names if (self.path / n).exists() or (self.path / n).is_symlink())
        if not present:
            return
        readable, listed = self._read_manifest()
        if not readable:
            raise self._unreadable()
        foreign = [n for n in present if n not in (listed or ())]
        if foreign and not force:
            raise self._not_ours(foreign, "pass --force to replace them, move them or choose another --out")

    def add(self, *names: str) -> None:
        """List ``names`` in the manifest on disk, keeping what it lists (see :meth:`claim`)."""
        readable, listed = self._read_manifest()
        if readable:
            self.files = sorted(set(listed or ()) | set(names))
            self._write()

    def _write(self):
        write_text(self.path / MANIFEST, json.dumps({"files": sorted(set(self.files))}, indent=1) + "\n")

    def record(self, *names: str) -> None:
        """Add files (names in the directory) to the manifest."""
        self.files.extend(n for n in names if n not in self.files)
        self._write()

    def forget(self, name: str) -> None:
        """Remove a name from the manifest (a file of the run that is gone, e.g. the checkpoint)."""
        self.files = [f for f in self.files if f != name]
        self._write()

    def clear(self) -> None:
        """Delete the files of the run held here (the manifest's, or eelsim's known names), and nothing else."""
        listed = self._manifest()
        names = listed if listed else list(PRODUCTS) + list(_figure_names())  # an eelsim run without a manifest
        try:
            remove_checkpoint(self.checkpoint)  # only a checkpoint's own files, or nothing
        except ValueError as exc:
            raise ConfigError(f"{self.key}: {exc}", key=self.key, value=str(self.path)) from None
        for name in set(names) - {CHECKPOINT}:
            p = self.path / name
            if p.is_file() or p.is_symlink():
                p.unlink()
        (self.path / MANIFEST).unlink(missing_ok=True)

    def discard(self) -> None:
        """After a failure: a checkpoint without a single part is deleted (there is nothing to resume);
        then, if the run wrote nothing else, its manifest, and the directory if the run created it."""
        if parts_of(self.checkpoint) == 0:
            try:
                remove_checkpoint(self.checkpoint)
            except (OSError, ValueError):
                pass
        if not self.path.is_dir() or self.held():
            return
        (self.path / MANIFEST).unlink(missing_ok=True)
        if self.created:
            try:
                self.path.rmdir()  # only if empty
            except OSError:
                pass
