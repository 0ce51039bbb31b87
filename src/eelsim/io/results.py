"""Result files, written atomically, and read back as :class:`~eelsim.SimulationResult`.

A run directory holds

* ``results.npz``  every array of :data:`RESULT_KEYS` (numpy ``.npz``, no pickles); the motor
  series when the legs are modelled (``motor_power`` = ``motor_torques * motor_rates``), and the
  workspace margins of the gait check when one was run,
* ``head.csv``     time, head position, orientation and world velocity, one row per sample,
* ``config.json``  the resolved config and the versions of eelsim, numpy, scipy and Python,
* ``summary.json`` the swim metrics, when given.

Files are written atomically (:func:`eelsim.io.atomic.write_atomic`). :func:`load_results` returns
a :class:`~eelsim.SimulationResult` that :func:`eelsim.energy_budget`, :func:`eelsim.swim_summary` and
the plots accept like the in-memory one; :func:`load_arrays` gives the validated arrays as a dict.
"""

from __future__ import annotations

import platform
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.rotations import quat_to_matrix
from ..sim.resources import MAX_STEPS
from ..sim.results import SERIES, SimulationResult
from .atomic import json_text, write_atomic
from .npz import Pieces, read_headers, read_member, write_npz

__all__ = ["ResultKey", "RESULT_KEYS", "TORQUE_KEYS", "FORMAT_VERSION", "result_arrays", "save_results", "load_results",
           "load_arrays", "results_table"]

FORMAT_VERSION = 2  # 2: uncompressed (1: compressed); the keys are the same
READABLE_VERSIONS = (1, 2)


@dataclass(frozen=True)
class ResultKey:
    """One array of ``results.npz``: shape in symbols (N samples, n modules), unit and meaning."""

    name: str
    shape: tuple
    unit: str
    doc: str
    required: bool = True


RESULT_KEYS: tuple[ResultKey, ...] = (
    ResultKey("format_version", (), "", f"results file format ({FORMAT_VERSION})"),
    ResultKey("time", ("N",), "s", "sample times"),
    ResultKey("head_position", ("N", 3), "m", "world position of the nose tip O_0"),
    ResultKey("head_orientation", ("N", 4), "", "unit quaternion of Σ_w ← Σ_0, scalar-last (x, y, z, w)"),
    ResultKey("head_twist", ("N", 6), "m/s, rad/s", "head twist [v_0; ω_0] in Σ_0"),
    ResultKey("head_acceleration", ("N", 6), "m/s², rad/s²", "classical [v̇_0; ω̇_0] in Σ_0, eq. (26)"),
    ResultKey("theta", ("N", "n", 3), "rad", "joint angles Θ_k = (θ roll, φ pitch, ψ yaw); row k−1 = module k"),
    ResultKey("theta_dot", ("N", "n", 3), "rad/s", "Θ̇_k"),
    ResultKey("theta_ddot", ("N", "n", 3), "rad/s²", "Θ̈_k"),
    ResultKey("wrenches", ("N", "n", 6), "N, N m",
              "f_k on body k by body k−1, at O_k in Σ_k; [..., 3:] = joint moment n_k"),
    ResultKey("fluid_wrenches", ("N", "n+1", 6), "N, N m", "f_ek by body k on the fluid, at O_k in Σ_k (row 0 = head)"),
    ResultKey("body_twists", ("N", "n+1", 6), "m/s, rad/s", "^kV_k of every body in Σ_k"),
    ResultKey("body_positions", ("N", "n+1", 3), "m", "world positions of O_0 … O_n"),
    ResultKey("body_rotations", ("N", "n+1", 3, 3), "", "world orientations R_wk of the bodies"),
    ResultKey("motor_angles", ("N", "n", 3), "rad", "q_k (when the legs are modelled)", required=False),
    ResultKey("motor_rates", ("N", "n", 3), "rad/s", "q̇_k (when the legs are modelled)", required=False),
    ResultKey("motor_accelerations", ("N", "n", 3), "rad/s²", "q̈_k (when the legs are modelled)", required=False),
    ResultKey("motor_torques", ("N", "n", 3), "N m", "Γ_k (when the legs are modelled)", required=False),
    ResultKey("motor_power", ("N", "n", 3), "W", "Γ_k q̇_k of each motor = motor_torques * motor_rates",
              required=False),
    ResultKey("joint_torques", ("N", "n", 3), "N m", "torque-driven: τ_Θ = ^kΩ^T n_k transmitted to the bodies",
              required=False),
    ResultKey("commanded_torques", ("N", "n", 3), "N m",
              "torque-driven: the controller's output (τ_Θ or Γ, see summary.json) before the actuators",
              required=False),
    ResultKey("applied_torques", ("N", "n", 3), "N m",
              "torque-driven: the controller's output after the limits and passive modules", required=False),
    ResultKey("tracking_error", ("N", "n", 3), "rad", "torque-driven: Θ_ref − Θ", required=False),
    ResultKey("controller_state", ("N", "m"), "", "torque-driven: the controller's internal state", required=False),
    ResultKey("stop_torques", ("N", "n", 3), "N m", "torque-driven with joint stops: their τ_Θ (0 between them)",
              required=False),
    ResultKey("stop_dissipation", ("N",), "J", "torque-driven with joint stops: the energy their dampers dissipated",
              required=False),
    ResultKey("workspace_time", ("M",), "s", "sample times of the gait's workspace check", required=False),
    ResultKey("workspace_margin", ("M", "n"), "",
              "largest s with s Θ_k(t) reachable (inside iff ≥ 1; capped at 10), from the workspace check",
              required=False),
    ResultKey("lengths", ("n+1",), "m", "body lengths ℓ_k (O_{n+1} = O_n + ℓ_n x_n is the tail tip)"),
    ResultKey("semi_y", ("n+1",), "m", "section semi-axes a along y_k"),
    ResultKey("semi_z", ("n+1",), "m", "section semi-axes b along z_k"),
    ResultKey("nose_length", (), "m", "head nose-cap length c"),
    ResultKey("dt", (), "s", "the time step of the run", required=False),
    ResultKey("stop_ranges", ("n", 3, 2), "rad", "torque-driven with joint stops: each joint axis's [lo, hi] (what "
              "energy_budget rebuilds the stops from)", required=False),
    ResultKey("record_every", (), "", "samples kept every k-th step", required=False),
    ResultKey("model_fingerprint", (), "", "hash of the model's description (EelModel.fingerprint), text",
              required=False),
)

TORQUE_KEYS = ("joint_torques", "commanded_torques", "applied_torques", "tracking_error", "controller_state",
               "stop_torques", "stop_dissipation", "stop_ranges")
"""The keys only a torque-driven swim writes."""
_MODEL_KEYS = ("lengths", "semi_y", "semi_z", "nose_length")
_EXTRA_KEYS = _MODEL_KEYS + ("workspace_time", "workspace_margin")
_INFO_KEYS = ("dt", "record_every", "model_fingerprint", "stop_ranges")


def results_table() -> str:
    """:data:`RESULT_KEYS` as a Markdown table (key, shape, unit, meaning) for the docs."""
    rows = ["| key | shape | unit | meaning |", "|---|---|---|---|"]
    for k in RESULT_KEYS:
        shape = "(" + ", ".join(map(str, k.shape)) + ("," if len(k.shape) == 1 else "") + ")"
        rows.append(f"| `{k.name}` | {shape} | {k.unit} | {k.doc}{'' if k.required else ' — optional'} |")
    return "\n".join(rows)


def _workspace_arrays(workspace) -> dict:
    if workspace is None:
        return {}
    return {"workspace_time": np.asarray(workspace.time, dtype=float),
            "workspace_margin": np.asarray(workspace.margin, dtype=float)}


def result_arrays(result, model=None, *, workspace=None) -> dict[str, np.ndarray]:
    """The arrays of :data:`RESULT_KEYS` from a :class:`SimulationResult` (and its model).

    The model arrays come from ``model`` or, for a loaded result, from ``result.extras``;
    ``workspace`` (a :class:`eelsim.robot.gait_check.GaitWorkspaceReport`, or anything with ``time``
    (M,) and ``margin`` (M, n)) adds ``workspace_time`` and ``workspace_margin``. A dict of such
    arrays (from :func:`load_arrays`) is returned with the workspace arrays added.
    """
    if isinstance(result, dict):  # load_arrays' dict, or Pieces of a checkpoint (Checkpoint.pieces)
        out = {**result, "format_version": np.array(FORMAT_VERSION)}
        if model is not None:
            out.update({name: np.asarray(getattr(model, name), dtype=float) for name in _MODEL_KEYS})
        return {**out, **_workspace_arrays(workspace)}
    out = {"format_version": np.array(FORMAT_VERSION)}
    for name, value in result.series().items():
        out[name] = np.asarray(value, dtype=float)
    if result.motor_torques is not None:
        out["motor_power"] = np.asarray(result.motor_power, dtype=float)
    out.update({k: v for k, v in result.extras.items() if k in _EXTRA_KEYS})
    if model is not None:
        for name in _MODEL_KEYS:
            out[name] = np.asarray(getattr(model, name), dtype=float)
    for name in _INFO_KEYS:
        value = result.info.get(name)
        if value is not None:
            out[name] = np.array(value if name != "model_fingerprint" else str(value),
                                 dtype=float if name == "stop_ranges" else None)
    out.update(_workspace_arrays(workspace))
    return out


def _whole(a) -> np.ndarray:
    return np.concatenate(list(a.blocks())) if isinstance(a, Pieces) else a


def _head_csv(arrays) -> Callable:
    t, p, q = (_whole(arrays[k]) for k in ("time", "head_position", "head_orientation"))
    v = np.einsum("nij,nj->ni", quat_to_matrix(q), _whole(arrays["head_twist"])[:, :3])
    table = np.column_stack([t, p, q, v, np.linalg.norm(v, axis=1)])

    def write(fh):
        # one %-format over the whole table: the text of np.savetxt(fmt="%.12g"), in 60 % of its time
        row = ",".join(["%.12g"] * table.shape[1]) + "\n"
        text = "time,x,y,z,qx,qy,qz,qw,vx,vy,vz,speed\n" + (row * len(table)) % tuple(table.ravel().tolist())
        fh.write(text.encode("ascii"))

    return write


def _versions() -> dict:
    import scipy

    from ..version import __version__

    return {"eelsim_version": __version__, "numpy_version": np.__version__, "scipy_version": scipy.__version__,
            "python_version": platform.python_version()}


def _text(obj):
    text = json_text(obj).encode("utf-8")
    return lambda fh: fh.write(text)


def save_results(result, model, config: dict | None, directory, *, summary: dict | None = None,
                 workspace=None) -> dict[str, Path]:
    """Write ``results.npz``, ``head.csv``, ``config.json`` (and ``summary.json``) into ``directory``.

    Parameters
    ----------
    result : SimulationResult (or a dict of :func:`load_arrays`)
    model : EelModel   the swum model (its lengths and sections are stored to redraw the body).
    config : dict or None  the resolved config, stored in config.json with the package versions.
    directory : path   created if missing.
    summary : dict, optional  swim metrics (:func:`eelsim.swim_summary`), to summary.json.
    workspace : GaitWorkspaceReport, optional  its margins go to results.npz (``workspace_*``).

    Returns
    -------
    dict  file name → path of every file written. All files appear together or none does.
    """
    arrays = result_arrays(result, model, workspace=workspace)
    missing = [k for k in _MODEL_KEYS if k not in arrays]
    if missing:
        raise ValueError(f"model: needed to store {', '.join(missing)} (the body shapes the figures redraw); pass the "
                         "model that was swum")
    writers = {
        "results.npz": lambda fh: write_npz(fh, arrays),
        "head.csv": _head_csv(arrays),
        "config.json": _text({**_versions(), "config": config}),
    }
    if summary is not None:
        writers["summary.json"] = _text(summary)
    return write_atomic(directory, writers)


_TEXT_KEYS = ("model_fingerprint",)
_INT_KEYS = ("format_version", "record_every")
MAX_SAMPLES = MAX_STEPS + 1  # more samples than any run writes (its steps are capped, sim.resources.MAX_STEPS)


def _dims(headers, path):
    try:
        N, n = headers["time"].shape[0], headers["theta"].shape[1]
    except (KeyError, IndexError):
        raise ValueError(f"{path}: not an eelsim results file (time and theta missing or malformed)") from None
    if N == 0:
        raise ValueError(f"{path}: holds 0 samples (time has shape (0,)): nothing to read")
    if N > MAX_SAMPLES:
        raise ValueError(f"{path}: time: {N} samples, more than the {MAX_SAMPLES} any eelsim run writes")
    wt = headers.get("workspace_time")
    M = wt.shape[0] if wt is not None and len(wt.shape) >= 1 else -1
    cs = headers.get("controller_state")
    m = cs.shape[1] if cs is not None and len(cs.shape) == 2 else -1
    return {"N": N, "n": n, "n+1": n + 1, "M": M, "m": m}


def _kind_ok(name, dtype) -> bool:
    if name in _TEXT_KEYS:
        return dtype.kind == "U"
    if name in _INT_KEYS:
        return dtype.kind in "iu"
    return dtype == np.float64


def load_arrays(path, *, mmap: bool = False) -> dict[str, np.ndarray]:
    """Read and validate a ``results.npz`` written by :func:`save_results`: its known arrays by name.

    Only the keys of :data:`RESULT_KEYS` are read, and each only after its header (shape and dtype)
    has been checked, so a wrong or oversized array is refused before a byte of it is loaded.
    ``mmap=True`` maps the arrays of an uncompressed file read-only instead of reading them (a long
    run opens at once and only what is used is paged in); compressed files are read.

    Raises
    ------
    FileNotFoundError  no such file.
    ValueError  not an npz file, a required key missing, 0 samples, or an array of the wrong shape or
        dtype (named).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: results file not found")
    with open(path, "rb") as fh:
        if fh.read(4) != b"PK\x03\x04":  # every .npz is a zip archive
            raise ValueError(f"{path}: not an .npz results file (expected a zip archive written by eelsim)")
    try:
        headers = read_headers(path)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    except Exception as exc:  # zipfile errors all mean "not our file"
        raise ValueError(f"{path}: not a readable .npz results file ({exc})") from None
    version = headers.get("format_version")
    v = None if version is None or version.shape != () or not _kind_ok("format_version", version.dtype) else \
        int(read_member(path, "format_version", version))
    if v not in READABLE_VERSIONS:
        raise ValueError(f"{path}: format_version: expected one of {list(READABLE_VERSIONS)}, got {v!r}")
    dims = _dims(headers, path)
    out = {}
    for key in RESULT_KEYS:
        h = headers.get(key.name)
        if h is None:
            if key.required:
                raise ValueError(f"{path}: {key.name}: required array missing ({key.doc})")
            continue
        want = tuple(dims.get(s, s) for s in key.shape)
        if h.shape != want:
            raise ValueError(f"{path}: {key.name}: expected shape {want} (= {key.shape}), got {h.shape}")
        if not _kind_ok(key.name, h.dtype):
            kind = "text" if key.name in _TEXT_KEYS else "integers" if key.name in _INT_KEYS else "float64"
            raise ValueError(f"{path}: {key.name}: expected {kind}, got {h.dtype}")
        out[key.name] = read_member(path, key.name, h, mmap=mmap)
    _check_values(path, out)
    return out


def _check_values(path, arrays) -> None:
    """The sample times finite and increasing, the joint angles and the head state finite: what every
    analysis and figure reads, and what no eelsim run writes otherwise (a diverging run raises)."""
    t = np.asarray(arrays["time"])
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{path}: time: sample {int(np.flatnonzero(~np.isfinite(t))[0])} is not finite")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise ValueError(f"{path}: time: not increasing at sample {int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1}")
    for name in ("theta", "head_position", "head_orientation", "head_twist"):
        a = arrays.get(name)
        if a is not None:
            bad = np.flatnonzero(~np.isfinite(np.asarray(a).reshape(len(t), -1)).all(axis=1))
            if bad.size:
                raise ValueError(f"{path}: {name}: sample {int(bad[0])} (t = {float(t[bad[0]]):.6g} s) is not finite")


def load_results(path, *, mmap: bool = False) -> SimulationResult:
    """A :class:`SimulationResult` read from a ``results.npz`` of :func:`save_results` (``mmap``: as
    :func:`load_arrays`).

    The model's lengths and sections and the gait check's margins are in ``result.extras``; the
    run's dt, record_every and model fingerprint in ``result.info`` (when the file has them).
    Analyses of the loaded result equal those of the in-memory one bit for bit (the arrays are
    stored as float64). Raises as :func:`load_arrays`.
    """
    arrays = load_arrays(path, mmap=mmap)
    result = SimulationResult(**{name: arrays.get(name) for name in SERIES})
    result.extras.update({k: arrays[k] for k in _EXTRA_KEYS if k in arrays})
    result.info["file"] = str(path)
    for name in _INFO_KEYS:
        if name in arrays:
            value = arrays[name][()]
            result.info[name] = str(value) if name == "model_fingerprint" else value.tolist()
    return result
