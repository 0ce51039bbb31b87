"""The catalogue of swims (tests/catalogue.py) ends where it ended before the engine's redesign.

Regression values, recorded on the tree before issue 21 (commit 05b9fa5): every case's final state and
sampled series must agree to 1e-12 of each quantity's scale (its largest magnitude), 1e-9 for swims
whose actuators saturate (docs/control.md §6: two correct loops drift apart there by rounding).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import catalogue
import numpy as np
import pytest

pytestmark = pytest.mark.regression

DATA = Path(__file__).parent / "data" / "catalogue.npz"
CASES = catalogue.cases()


@pytest.fixture(scope="module")
def stored():
    with np.load(DATA) as f:
        return dict(f)


def test_every_case_is_stored(stored):
    names = {key.split("/")[0] for key in stored}
    assert names == set(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_case_ends_where_it_ended(name, stored):
    spec = CASES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the reference-path and fallback notices are not under test here
        got = catalogue.run(name, spec)
    bound = spec[3]
    keys = sorted(k.split("/", 1)[1] for k in stored if k.split("/")[0] == name)
    assert keys == sorted(got)
    for key in keys:
        want = stored[f"{name}/{key}"]
        scale = max(float(np.max(np.abs(want))), 1e-300)
        assert got[key].shape == want.shape, key
        err = float(np.max(np.abs(got[key] - want))) / scale
        assert err <= bound, f"{name}: {key} differs by {err:.3g} of its scale {scale:.3g} (bound {bound:g})"
