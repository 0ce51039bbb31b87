"""The public functions of eelsim.fast refuse bad input with the reference's one-line ValueError or
TypeError (same class, same message), never a numba TypingError or an AttributeError."""

from __future__ import annotations

import numpy as np
import pytest

import eelsim
from eelsim import fast
from eelsim.dynamics import passes
from eelsim.sim import reference

N = 2
Z = np.zeros((N, 3))
H = np.zeros(6)
_RO = np.zeros((N, 3))
_RO.setflags(write=False)

# argument name → bad value: wrong shapes, dtypes, kinds and memory layouts
BAD = {
    "head_twist": [np.zeros(5), 0.0, np.zeros((6, 1)), H.astype(complex), "abc", [[0.0], [0.0, 1.0]]],
    "theta": [np.zeros((N + 1, 3)), np.zeros((N, 2)), Z[None], Z.astype(np.complex64), "abc", None,
              [[0, 0, 0], [0, 0]], np.zeros(3 * N)],
    "theta_dot": [np.zeros((N, 3, 1)), Z.astype(complex) + 1j, {"a": 1}],
    "theta_ddot": [np.zeros(0), np.zeros((3, N)), "1.0"],
}
# accepted by both (converted): other dtypes, layouts and read-only arrays
GOOD = [Z.astype(np.float32), Z.astype(int), Z.astype(bool), np.asfortranarray(np.full((N, 3), 0.01)),
        np.zeros((N, 6))[:, ::2], Z.tolist(), _RO, Z.astype(">f8")]


@pytest.fixture(scope="module")
def model():
    return eelsim.paper_model(N)


def _outcome(fn, *args, **kw):
    try:
        fn(*args, **kw)
    except Exception as exc:  # noqa: BLE001 - the class and message are what is compared
        return type(exc), str(exc)
    return None


def _cases():
    for arg, values in BAD.items():
        for i, v in enumerate(values):
            yield pytest.param(arg, v, id=f"{arg}-{i}")


@pytest.mark.parametrize("check", [True, False])
@pytest.mark.parametrize("name", ["head_acceleration", "inverse_dynamics"])
@pytest.mark.parametrize("arg, bad", list(_cases()))
def test_fast_entries_refuse_bad_arrays_as_the_reference_does(model, name, check, arg, bad):
    args = dict(head_twist=H, theta=Z, theta_dot=Z, theta_ddot=Z)
    args[arg] = bad
    ref = _outcome(lambda: getattr(passes, name)(model, **args, check=check))
    got = _outcome(lambda: getattr(fast, name)(model, **args, check=check))
    api = _outcome(lambda: getattr(eelsim, name)(model, **args, check=check))
    assert ref is not None and ref[0] in (ValueError, TypeError), ref
    assert got == ref == api
    assert ref[1].startswith(f"{arg}: expected") and "\n" not in ref[1]


@pytest.mark.parametrize("name", ["head_acceleration", "inverse_dynamics"])
@pytest.mark.parametrize("i", range(len(GOOD)))
def test_fast_entries_accept_what_the_reference_accepts(model, name, i):
    ref = getattr(passes, name)(model, H, GOOD[i], Z, Z)
    got = getattr(fast, name)(model, H, GOOD[i], Z, Z)
    a, b = (ref, got) if name == "head_acceleration" else (ref.head_acceleration, got.head_acceleration)
    np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("out", [np.zeros(6, np.float32), np.zeros(5), [0.0] * 6, np.zeros(12)[::2]])
def test_head_acceleration_refuses_a_bad_out_buffer_as_the_reference_does(model, out):
    ref = _outcome(lambda: passes.head_acceleration(model, H, Z, Z, Z, out=out))
    assert ref is not None and ref[1].startswith("out: expected")
    assert _outcome(lambda: fast.head_acceleration(model, H, Z, Z, Z, out=out)) == ref


@pytest.mark.parametrize("bad", [None, "model", 3, np.zeros(3)])
def test_fast_entries_refuse_what_is_not_a_model_with_the_api_type_error(bad):
    want = (TypeError, f"model: expected an EelModel (eelsim.paper_model / build_model), got {type(bad).__name__}")
    for name in ("head_acceleration", "inverse_dynamics"):
        assert _outcome(getattr(fast, name), bad, H, Z, Z, Z) == want
        assert _outcome(getattr(eelsim, name), bad, H, Z, Z, Z) == want
    assert _outcome(lambda: fast.simulate(bad, eelsim.TravellingWave(), 0.02, 0.01)) == want
    assert _outcome(lambda: reference.simulate(bad, eelsim.TravellingWave(), 0.02, 0.01)) == want
    assert _outcome(lambda: fast.unsupported_reason(bad)) == want


@pytest.mark.parametrize("kw", [dict(initial_state=np.zeros(5)), dict(initial_state="x"), dict(record_every=0),
                                dict(record_every=1.5), dict(t0="a"), dict(dt="a"), dict(duration=-1.0),
                                dict(start_step=-1), dict(gait=None), dict(gait="wave"),
                                dict(gait=eelsim.TravellingWave(alpha=50.0))])
def test_fast_simulate_refuses_bad_options_as_the_reference_does(model, kw):
    args = dict(gait=eelsim.TravellingWave(), duration=0.02, dt=0.01)
    args.update(kw)
    ref = _outcome(lambda: reference.simulate(model, **args))
    assert ref is not None and ref[0] in (ValueError, TypeError) and "\n" not in ref[1], ref
    assert _outcome(lambda: fast.simulate(model, **args)) == ref
