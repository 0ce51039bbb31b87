"""The installed version of eelsim (layer 0: anything may import it)."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("eelsim")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0+unknown"
