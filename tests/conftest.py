"""Shared fixtures of the validation suite (docs/model.md §15)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import eelsim

sys.path.insert(0, str(Path(__file__).parent))  # tests/brute_force.py


@pytest.fixture(scope="session", autouse=True)
def _compiled_fast_path():
    """Every compiled entry point loaded (or, on a cold cache, compiled) once before the first test, so
    that ``--durations`` reports the tests' own time and not numba's (a cold cache costs ≈1–2 min here)."""
    import eelsim.fast

    eelsim.fast.warmup()


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)


@pytest.fixture(scope="session")
def vacuum_model():
    """The paper's robot without fluid and without legs (the legs do not change the dynamics)."""
    return eelsim.paper_model(fluid=None, leg_length=None)


@pytest.fixture(scope="session")
def fluid_model():
    """The paper's robot in water (Morison fluid, drag on), without legs."""
    return eelsim.paper_model(leg_length=None)


@pytest.fixture(scope="session")
def legged_model():
    """The paper's robot in water with its parallel-module legs (motor torques available)."""
    return eelsim.paper_model()
