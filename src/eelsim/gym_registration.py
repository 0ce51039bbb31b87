"""Gymnasium learns ``"eelsim/EelSwim-v1"`` once both are imported, in either order, without ``import
eelsim`` importing Gymnasium (docs/control.md §9).

``import eelsim`` calls :func:`register_lazily`: with Gymnasium already imported the id is registered at
once; with Gymnasium installed but not imported, a one-shot import hook registers it right after
``import gymnasium`` completes (then removes itself); without Gymnasium nothing happens. The id's
entry point is a string, so the environment's module (:mod:`eelsim.envs.swim`) is imported only when
``gymnasium.make`` builds one. Cost measured on ``import eelsim``: one ``importlib.util.find_spec``
lookup (≈0.1 ms), no module imported.

Imports the standard library only.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys

__all__ = ["ENV_ID", "ENTRY_POINT", "register", "register_lazily"]

ENV_ID = "eelsim/EelSwim-v1"
ENTRY_POINT = "eelsim.envs.swim:EelSwimEnv"


def register() -> None:
    """Register :data:`ENV_ID` in Gymnasium's registry (once: importing again does not register twice)."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT)


def register_lazily() -> None:
    """Register now if Gymnasium is imported, at its import if it is installed, else never."""
    if "gymnasium" in sys.modules:
        register()
        return
    try:
        installed = importlib.util.find_spec("gymnasium") is not None
    except (ImportError, ValueError):
        installed = False
    if installed and not any(isinstance(f, _Hook) for f in sys.meta_path):
        sys.meta_path.insert(0, _Hook())


class _Hook(importlib.abc.MetaPathFinder):
    """Finds ``gymnasium`` through the other finders and registers the id once its module has run."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)  # one shot; the other finders find the real module
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None:
            return spec
        loader = spec.loader
        run = loader.exec_module

        def exec_module(module):
            run(module)
            try:
                register()
            except Exception:  # noqa: BLE001 — a Gymnasium that cannot register must still import
                pass

        loader.exec_module = exec_module
        return spec
