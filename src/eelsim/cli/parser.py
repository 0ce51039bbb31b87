"""The command line's arguments: every subcommand's parser (the handlers are in :mod:`eelsim.cli`)."""

from __future__ import annotations

import argparse

from ..version import __version__

__all__ = ["build_parser", "CHECK_STEP", "EXPORT_FORMATS"]

EXPORT_FORMATS = ("mjcf", "urdf")
CHECK_STEP = 0.01  # [s] sampling step of the workspace check (exit times lag the crossing by less)


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line (no usage dump) via an exception."""

    def error(self, message):
        raise _UsageError(f"{message} (see '{self.prog} --help')")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="eelsim", description="Simulate the 3-D hybrid eel-like robot of Gallot, Ibrahim & Khalil.")
    p.add_argument("--version", action="version", version=f"eelsim {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks and debug messages")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    s = sub.add_parser("simulate", help="run a swim and write results and figures",
                       description="Run a swim. Without CONFIG: the paper's example (20 s, dt = 5 ms).")
    s.add_argument("config", nargs="?", metavar="CONFIG", help="TOML config file (default: the paper preset)")
    s.add_argument("--duration", type=float, metavar="S", help="simulated time [s] (simulation.duration)")
    s.add_argument("--dt", type=float, metavar="S", help="time step [s] (simulation.dt)")
    s.add_argument("--out", metavar="DIR", help="output directory (output.dir, default eelsim-out)")
    s.add_argument("--no-figures", action="store_true", help="do not draw figures (output.figures = false)")
    s.add_argument("--quiet", action="store_true", help="no progress bar, no summary on stdout")
    s.add_argument("--record-every", type=int, metavar="K", help="keep every K-th step in the results "
                   "(simulation.record_every; default: every step for dt ≥ 5 ms, else at most 200 per second)")
    s.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint of an interrupted run")
    s.add_argument("--force", action="store_true",
                   help="replace the run held in --out (deletes only the files eelsim wrote there)")
    s.add_argument("--no-check", action="store_true",
                   help="skip the workspace pre-check of the gait (see check-gait) before simulating")
    s.add_argument("--workspace-report", action="store_true",
                   help="run the full workspace check (check-gait) and store its margins with the results")

    w = sub.add_parser("check-gait", help="check that every module stays in its workspace along the gait",
                       description="Sample the gait of CONFIG (default: the paper preset) and report, for each "
                                   "module, whether the path from home to its pose stays reachable and "
                                   "non-singular; if not, which module leaves, when, by which leg and why, and the "
                                   "largest amplitude scale that stays inside. Exit status: 0 inside, 1 outside, "
                                   "2 usage or config error.")
    w.add_argument("config", nargs="?", metavar="CONFIG", help="TOML config file (default: the paper preset)")
    w.add_argument("--duration", type=float, metavar="S", help="checked time span [s] (simulation.duration)")
    w.add_argument("--step", type=float, default=CHECK_STEP, metavar="S",
                   help=f"sampling step of the check [s] ({CHECK_STEP:g})")

    r = sub.add_parser("plot", help="redraw the figures of a results.npz",
                       description="Redraw the figures from a results file written by 'eelsim simulate'.")
    r.add_argument("results", metavar="RESULTS.npz")
    r.add_argument("--out", metavar="DIR", help="figure directory (default: the results file's directory)")
    r.add_argument("--snapshots", type=int, default=6, metavar="K", help="body outlines in snapshots.png (6)")
    r.add_argument("--dpi", type=int, default=120, help="figure resolution (120)")
    r.add_argument("--force", action="store_true", help="replace figures of the same names that eelsim did not write")

    a = sub.add_parser("animate", help="write an animation (GIF or MP4) of a results.npz",
                       description="Animate a swim written by 'eelsim simulate': the body with its elliptic sections "
                                   "in a 3-D view beside a top and a side view, the head's path and the time. "
                                   "A .gif (Pillow) or an .mp4 (needs imageio-ffmpeg: pip install 'eelsim[video]').")
    a.add_argument("results", metavar="RESULTS.npz")
    a.add_argument("--out", required=True, metavar="FILE", help="animation to write: .gif or .mp4 (atomically)")
    a.add_argument("--frames", type=int, default=200, metavar="N", help="at most N frames (200)")
    a.add_argument("--max-mb", type=float, default=10.0, metavar="M",
                   help="size cap [MB]: lower resolution, then fewer frames, to fit (10)")
    a.add_argument("--fps", type=float, metavar="F", help="frames per second (default: real time, 2 to 30)")
    a.add_argument("--force", action="store_true", help="replace --out if it exists")
    a.add_argument("--quiet", action="store_true", help="no progress bar")

    v = sub.add_parser("view", help="write an interactive 3-D viewer (one HTML page) of a results.npz",
                       description="Write a self-contained HTML page (plotly.js inside, no network needed) that "
                                   "plays the swim in 3-D: orbit and zoom, a time slider, play and pause. "
                                   "Needs plotly: pip install 'eelsim[view]'.")
    v.add_argument("results", metavar="RESULTS.npz")
    v.add_argument("--out", required=True, metavar="FILE", help="HTML page to write (atomically)")
    v.add_argument("--frames", type=int, default=100, metavar="N", help="at most N frames on the slider (100)")
    v.add_argument("--force", action="store_true", help="replace --out if it exists")

    f = sub.add_parser("compare-fluids", help="swim the paper's gait with each fluid model and compare",
                       description="Swim the paper's robot and gait with each fluid model; print one table (speed "
                                   "per period, settled speed, lateral head amplitude, mean motor power, net cost of "
                                   "transport, power bookkeeping) and write compare_fluids.{csv,json,png} "
                                   "into --out. The three 60 s swims take a few seconds.")
    f.add_argument("config", nargs="?", metavar="CONFIG",
                   help="TOML config whose robot and gait are swum (default: the paper preset)")
    f.add_argument("--models", nargs="+", default=["morison", "kirchhoff", "lighthill"], metavar="NAME",
                   help="fluid models to swim (default: morison kirchhoff lighthill)")
    f.add_argument("--duration", type=float, default=60.0, metavar="S", help="swim length [s] (60)")
    f.add_argument("--dt", type=float, default=5e-3, metavar="S", help="RK4 step [s] (0.005)")
    f.add_argument("--no-drag", dest="drag", action="store_false", help="switch the resistive drag off")
    f.add_argument("--workers", type=int, default=1, metavar="N", help="models swum in parallel (processes)")
    f.add_argument("--out", default="eelsim-out", metavar="DIR", help="output directory (eelsim-out)")
    f.add_argument("--force", action="store_true", help="replace compare_fluids.* files that eelsim did not write")

    e = sub.add_parser("export", help="write the robot of a config as MuJoCo MJCF or URDF",
                       description="Write the rigid robot of CONFIG (default: the paper preset) as MuJoCo MJCF (a "
                                   "free head, three hinges per module, time step simulation.dt; see "
                                   "eelsim.export.to_mjcf) or URDF (the head as root link, three revolute joints and "
                                   "two massless links per module; see eelsim.export.to_urdf): exact masses and "
                                   "inertias, no gravity. The legs and the config's fluid model are not exported. "
                                   "--format defaults from --out's suffix (.urdf: urdf; .xml, .mjcf: mjcf); "
                                   "--mjcf FILE is the alias of --format mjcf --out FILE.")
    e.add_argument("config", nargs="?", metavar="CONFIG", help="TOML config file (default: the paper preset)")
    e.add_argument("--format", choices=EXPORT_FORMATS, help="file format (default: from the suffix of --out)")
    e.add_argument("--out", metavar="FILE", help="file to write (atomically; - for standard output)")
    e.add_argument("--mjcf", metavar="FILE", help="MJCF file to write (.xml or .mjcf): the same as --format mjcf "
                   "--out FILE")
    e.add_argument("--force", action="store_true", help="replace --out if it exists")
    e.add_argument("--mujoco-fluid", action="store_true",
                   help="MJCF only: add MuJoCo's own ellipsoid fluid model (not the paper's Morison strips)")
    e.add_argument("--actuators", choices=("torque", "position"),
                   help="MJCF only: a torque motor (ctrl = the joint torque, N m) or a position servo (needs "
                   "--position-gain) on every hinge; default none")
    e.add_argument("--torque-limit", type=float, metavar="T",
                   help="the joint torque limit [N m]: the torque motors' ctrlrange ±T (MJCF, --actuators torque), "
                   "each joint's effort (URDF)")
    e.add_argument("--position-gain", type=float, metavar="K",
                   help="MJCF only: the position servos' stiffness [N m/rad] (--actuators position)")

    c = sub.add_parser("config", help="print a config as TOML (default: the paper preset, commented)",
                       description="Print the paper preset (to start a config from), or the resolved CONFIG.")
    c.add_argument("config", nargs="?", metavar="CONFIG", help="TOML file to validate and print resolved")
    from ..sweep.commands import add_parsers

    add_parsers(sub)
    return p
