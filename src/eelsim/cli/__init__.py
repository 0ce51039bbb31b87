"""The ``eelsim`` command line: ``simulate``, ``check-gait``, ``plot``, ``animate``, ``view``, ``config``,
``compare-fluids``, ``export``, ``sweep``, ``optimize`` (the last two in :mod:`eelsim.sweep.commands`).

Every failure reaches the user as one line on stderr, ``eelsim: error: …``, and an exit status:
2 for a usage or config error, 1 for a runtime failure (simulation, files, a gait that leaves the
workspace), 130 when interrupted. ``--debug`` shows the traceback instead.

``check-gait`` prints the workspace check of a gait (:func:`eelsim.check_gait`) and exits
0 when every module stays inside, 1 when one leaves. ``simulate`` runs the same check first and
refuses such a gait before simulating or writing anything (``--no-check`` skips it).
"""

from __future__ import annotations

import logging
import os
import shlex
import signal
import sys
from pathlib import Path

from ..errors import ConfigError, EelsimError, Interrupted
from .parser import EXPORT_FORMATS, _UsageError, build_parser

__all__ = ["main", "build_parser"]

log = logging.getLogger("eelsim")

EXIT_RUNTIME, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_TERMINATED = 1, 2, 130, 143  # 128 + SIGINT, 128 + SIGTERM
EXIT_OUTSIDE = 1  # check-gait: the gait leaves the workspace


def _scale_advice(report, cfg) -> str:
    """The largest amplitude scale, and what it means for the config's amplitude(s)."""
    S, g = report.max_amplitude_scale, cfg["gait"]
    if S >= report.s_max:
        return f"at least {S:.4g} (no failure found up to {report.s_max:g} times the amplitudes)"
    if g.get("manoeuvres"):  # the scale multiplies the offsets of [[gait.manoeuvres]] too
        return f"{S:.4g} (every angle of the gait, waves and [[gait.manoeuvres]] offsets, times ≤ {S:.4g})"
    if not g["waves"]:
        return f"{S:.4g} (gait.amplitude ≤ {S * abs(g['amplitude']):.4g} rad, now {g['amplitude']:g})"
    return f"{S:.4g} (every amplitude of [[gait.waves]] times ≤ {S:.4g})"


def _refuse(report, cfg):
    """The one-line error of a gait that leaves the workspace, as the simulator's exception class."""
    e = report.first
    msg = (f"the gait leaves the workspace: module {e.module}, leg {e.leg} ({e.reason}) at t = {e.time:.4g} s; "
           f"largest amplitude scale that stays inside: {_scale_advice(report, cfg)}; "
           "details: eelsim check-gait")
    return e.error_class(msg, module=e.module, leg=e.leg, pose=e.pose, time=e.time)


def _check(args) -> int:
    from .. import config as C

    for name, v in (("--duration", args.duration), ("--step", args.step)):
        if v is not None and not 0 < v < float("inf"):
            raise _UsageError(f"{name}: expected a finite number of seconds > 0, got {v}")
    cfg = C.load_config(args.config)  # --duration need not be a whole number of simulation.dt steps here
    model, gait = C.model_from_config(cfg), C.gait_from_config(cfg)
    if not model.modules:
        raise ConfigError("modules.legs: is false, so the model has no legs and no workspace to check; "
                          "set modules.legs = true", key="modules.legs", value=False)
    duration = cfg["simulation"]["duration"] if args.duration is None else args.duration
    from ..api import check_gait

    report = check_gait(model, gait, duration, dt=min(args.step, duration))
    print(report.summary())
    print(f"largest amplitude scale that stays inside: {_scale_advice(report, cfg)}")
    return 0 if report.ok else EXIT_OUTSIDE


class _Signals:
    """SIGINT and SIGTERM during a run: the first one stops the run at its next checkpoint (at most one
    chunk's work later; at once when there is no checkpoint to wait for), a second one at once."""

    def __init__(self):
        self.pending: str | None = None
        self.defer = False
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: leave the handlers alone
                pass
        return self

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)

    def _handle(self, signum, frame):
        name = signal.Signals(signum).name
        if self.pending or not self.defer:
            raise Interrupted(name)
        self.pending = name
        # os.write: print() could re-enter a stderr write (the progress bar's) that the signal interrupted
        os.write(2, f"\neelsim: {name}: stopping at the next checkpoint (send it again to stop at once)\n".encode())

    def poll(self) -> str | None:
        return self.pending


def _simulate(args) -> int:
    from .. import config as C
    from ..runs.swim import run_swim

    overrides: dict = {"simulation": {}, "output": {}}
    for name, key in (("duration", "duration"), ("dt", "dt"), ("record_every", "record_every")):
        if getattr(args, name) is not None:
            overrides["simulation"][key] = getattr(args, name)
    if args.out is not None:
        overrides["output"]["dir"] = args.out
    if args.no_figures:
        overrides["output"]["figures"] = False
    if args.resume and args.force:
        raise _UsageError("--resume and --force exclude each other: continue the run in --out, or replace it")
    cfg = C.load_config(args.config, overrides)
    # the compile notice (eelsim.fast.runtime.notice): its WARNING and the INFO every 5 s, unless --quiet
    logging.getLogger("eelsim.compile").setLevel(logging.ERROR if args.quiet else logging.INFO)
    again = [a for a in args.argv if a != "--force"]  # the command that continues it (--force would refuse)
    resume_cmd = shlex.join(["eelsim", *again, *([] if args.resume else ["--resume"])])

    def started(out):  # from here a signal waits for the next checkpoint (when there are checkpoints)
        args.interrupt_hint = lambda: (f"to continue: {resume_cmd}" if out.has_checkpoint() else None)
        signals.defer = cfg["output"]["checkpoint_every"] > 0

    from ..runs.rundir import AlreadyFinished

    try:
        with _Signals() as signals:
            swim = run_swim(cfg, resume=args.resume, force=args.force, progress=not args.quiet,
                            check=not args.no_check, full_report=args.workspace_report,
                            refuse=lambda r: _refuse(r, cfg), should_stop=signals.poll, on_start=started,
                            on_chunks_done=lambda: setattr(signals, "defer", False))  # assembling: stop at once
    except AlreadyFinished as done:  # --resume of a run that completed: nothing to do, and no error
        print(done)
        return 0
    if not args.quiet:
        from ..analysis.metrics import format_summary

        print("\n".join(format_summary(swim.summary)))
        print(f"wall time: {swim.elapsed:.1f} s")
        print(f"wrote {len(swim.files)} files to {swim.out.path}: {', '.join(sorted(swim.files))}")
    return 0


def _plot(args) -> int:
    from ..io import load_results
    from ..viz.plots import save_figures

    if args.snapshots < 0:
        raise _UsageError(f"--snapshots: expected an integer ≥ 0, got {args.snapshots}")
    if not 20 <= args.dpi <= 1200:
        raise _UsageError(f"--dpi: expected an integer in [20, 1200], got {args.dpi}")
    data = load_results(args.results, mmap=True)  # only what the figures use is read
    out = Path(args.out) if args.out else Path(args.results).parent
    from ..io.folderlock import lock_folder
    from ..runs.rundir import RunDir
    from ..viz.plots import FIGURES

    with lock_folder(out, key="--out"):  # not into a folder a live run is writing
        folder = RunDir(out, key="--out")
        folder.claim(FIGURES, force=args.force)  # a user's file of a figure's name is not replaced unasked
        paths = save_figures(data, out, snapshots=args.snapshots, dpi=args.dpi)
        folder.add(*(p.name for p in paths))
    print(f"wrote {len(paths)} figures to {out}: {', '.join(p.name for p in paths)}")
    return 0


def _output_file(path, args, inputs, option="--out") -> Path:
    """A single file a command writes, by the rule of :mod:`eelsim.io.outputs` (_UsageError otherwise)."""
    from ..io.outputs import check_output

    try:
        return check_output(path, replace=args.force, inputs=inputs, option=option)
    except (ValueError, FileExistsError) as exc:
        raise _UsageError(str(exc)) from None


def _new_output(args, suffixes):
    """--out: one of ``suffixes``, a regular file name that is not the results read, existing only with --force."""
    if Path(args.out).suffix.lower() not in suffixes:
        raise _UsageError(f"--out: expected a file name ending in {' or '.join(suffixes)}, got {args.out!r}")
    out = _output_file(args.out, args, (args.results,))
    if args.frames < 2:
        raise _UsageError(f"--frames: expected an integer ≥ 2, got {args.frames}")
    return out


def _animate(args) -> int:
    from ..viz.animate import animate

    out = _new_output(args, (".gif", ".mp4"))
    if not 0 < args.max_mb < float("inf"):
        raise _UsageError(f"--max-mb: expected a finite number of megabytes > 0, got {args.max_mb}")
    if args.fps is not None and not 0 < args.fps <= 100:
        raise _UsageError(f"--fps: expected a number of frames per second in (0, 100], got {args.fps}")
    path = animate(args.results, out, frames=args.frames, max_mb=args.max_mb, fps=args.fps, progress=not args.quiet,
                   replace=args.force)
    print(f"wrote animation: {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return 0


def _view(args) -> int:
    from ..viz.view import view

    path = view(args.results, _new_output(args, (".html", ".htm")), frames=args.frames, replace=args.force)
    print(f"wrote viewer: {path} ({path.stat().st_size / 1e6:.2f} MB; open it in a browser)")
    return 0


def _config(args) -> int:
    from .. import config as C

    if args.config is None:
        text = C.preset_text("paper")
        C.load_preset("paper")  # the printed preset is always a valid config
    else:
        text = C.dump_toml(C.load_config(args.config))
    sys.stdout.write(text)
    return 0


def _compare_fluids(args) -> int:
    from ..analysis.studies import compare_fluids
    from ..fluid import FLUID_MODELS
    from ..runs.comparison import write_comparison

    bad = [m for m in args.models if m not in FLUID_MODELS]
    if bad:
        raise _UsageError(f"--models: unknown fluid model {bad[0]!r}; expected some of {sorted(FLUID_MODELS)}")
    if args.workers < 1:
        raise _UsageError(f"--workers: expected an integer ≥ 1, got {args.workers}")
    from ..sim.options import plan_run

    try:
        plan_run(args.duration, args.dt)
    except ValueError as exc:
        raise _UsageError(f"--{exc}") from None
    kw = {}
    if args.config is not None:
        from .. import config as C

        cfg = C.load_config(args.config)
        kw["gait"] = C.gait_from_config(cfg)
        kw["models"] = {name: C.model_from_config({**cfg, "fluid": {**cfg["fluid"], "model": name,
                                                                    "drag": cfg["fluid"]["drag"] and args.drag}})
                        for name in args.models}
    from ..io.folderlock import lock_folder
    from ..runs.comparison import comparison_names
    from ..runs.rundir import RunDir

    folder = RunDir(args.out, key="--out")
    folder.claim(comparison_names(), force=args.force)  # refused before the swims, not after
    comp = compare_fluids(args.models, duration=args.duration, dt=args.dt, drag=args.drag, workers=args.workers, **kw)
    print(comp.table())
    with lock_folder(args.out, key="--out"):
        folder.claim(comparison_names(), force=args.force)  # again: the folder may have changed meanwhile
        written = write_comparison(comp, args.out)
        folder.add(*(p.name for p in written.values()))
    for kind, path in written.items():
        print(f"wrote {kind}: {path}")
    return 0


EXPORT_SUFFIXES = {".urdf": "urdf", ".xml": "mjcf", ".mjcf": "mjcf"}  # export --out FILE → --format


def _export_target(args):
    """(format, path) of ``eelsim export`` from --format, --out and the --mjcf alias; _UsageError otherwise."""
    if args.mjcf is not None:
        if args.out is not None:
            raise _UsageError(f"--mjcf: an alias of --format mjcf --out FILE, so it excludes --out; got --mjcf "
                              f"{args.mjcf!r} and --out {args.out!r}")
        if args.format not in (None, "mjcf"):
            raise _UsageError(f"--format: {args.format!r} contradicts --mjcf (an alias of --format mjcf --out FILE)")
        if Path(args.mjcf).suffix.lower() not in (".xml", ".mjcf"):
            raise _UsageError(f"--mjcf: expected a file name ending in .xml or .mjcf, got {args.mjcf!r}")
        return "mjcf", args.mjcf
    if args.out is None:
        raise _UsageError("--out: expected the file to write, e.g. --format urdf --out eel.urdf "
                          "(or --mjcf FILE for MJCF)")
    fmt = args.format or EXPORT_SUFFIXES.get(Path(args.out).suffix.lower())
    if fmt is None and args.out == "-":
        raise _UsageError("--format: expected one of " + ", ".join(EXPORT_FORMATS) + " with --out - (standard output)")
    if fmt is None:
        raise _UsageError(f"--format: expected one of {', '.join(EXPORT_FORMATS)}; it cannot be told from --out "
                          f"{args.out!r} (suffixes: {', '.join(sorted(EXPORT_SUFFIXES))})")
    return fmt, args.out


def _export(args) -> int:
    from .. import config as C
    from ..export import write_mjcf, write_urdf

    fmt, out = _export_target(args)
    if args.mujoco_fluid and fmt != "mjcf":
        raise _UsageError(f"--mujoco-fluid: only for --format mjcf (MuJoCo's fluid model), got --format {fmt}")
    for opt, value in (("--actuators", args.actuators), ("--position-gain", args.position_gain)):
        if value is not None and fmt != "mjcf":
            raise _UsageError(f"{opt}: only for --format mjcf (URDF has no actuators), got --format {fmt}")
    if args.torque_limit is not None and fmt == "mjcf" and args.actuators != "torque":
        raise _UsageError(f"--torque-limit: the torque motors' range, so it needs --actuators torque (got "
                          f"--actuators {args.actuators})")
    if args.position_gain is not None and args.actuators != "position":
        raise _UsageError(f"--position-gain: the position servos' stiffness, so it needs --actuators position (got "
                          f"--actuators {args.actuators})")
    option = "--mjcf" if args.mjcf is not None else "--out"
    if out != "-":
        out = _output_file(out, args, (args.config,), option)
    cfg = C.load_config(args.config)
    model = C.model_from_config(cfg)
    try:
        if fmt == "urdf":
            options = dict(torque_limit=args.torque_limit)
        else:
            options = dict(fluid=args.mujoco_fluid, timestep=cfg["simulation"]["dt"], actuators=args.actuators,
                           torque_limit=args.torque_limit, position_gain=args.position_gain)
        if out == "-":  # the text on standard output
            from ..export import to_mjcf, to_urdf

            sys.stdout.write(to_urdf(model, **options) if fmt == "urdf" else to_mjcf(model, **options))
            return 0
        path = (write_urdf if fmt == "urdf" else write_mjcf)(model, out, replace=args.force, **options)
    except ValueError as exc:
        name = str(exc).split(":")[0]
        if name in ("torque_limit", "position_gain"):  # the CLI's spelling of the argument
            raise _UsageError("--" + name.replace("_", "-") + str(exc)[len(name):]) from None
        raise
    print(f"wrote {fmt.upper()}: {path}")
    return 0


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename and str(exc.filename) not in text:
        text = f"{exc.filename}: {text}"
    return text


class _StderrHandler(logging.Handler):
    """Writes to the current sys.stderr (looked up at each record, so redirections are honoured)."""

    def emit(self, record):
        try:
            print(self.format(record), file=sys.stderr)
        except Exception:  # noqa: BLE001 - logging must never raise
            self.handleError(record)


def _setup_logging(debug: bool):
    if not any(isinstance(h, _StderrHandler) for h in log.handlers):
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("eelsim: %(levelname)s: %(message)s"))
        log.addHandler(handler)
        log.propagate = False
    log.setLevel(logging.DEBUG if debug else logging.WARNING)


def _partial_note(err) -> str:
    """What a swim that failed mid-run wrote (eelsim.runs.swim: ``err.swim``), for its one line."""
    swim = getattr(err, "swim", None)
    if swim is None:
        return ""
    end = swim.summary.get("duration")
    upto = f" up to t = {end:.6g} s" if isinstance(end, (int, float)) else ""
    files = sorted(n for n in swim.files if not n.endswith(".png"))
    figures = len(swim.files) - len(files)
    shown = ", ".join(files) + (f" and {figures} figure{'s' * (figures != 1)}" if figures else "")
    return f"; the swim{upto} is in {swim.out.path} ({shown}; summary.json's status says it failed)"


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 on success)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    _setup_logging(debug)
    from ..sweep.commands import optimize_command, sweep_command

    commands = {"simulate": _simulate, "check-gait": _check, "plot": _plot, "animate": _animate, "view": _view,
                "config": _config, "compare-fluids": _compare_fluids, "export": _export, "sweep": sweep_command,
                "optimize": optimize_command}
    args = None
    try:
        args = build_parser().parse_args(argv)
        args.argv = [a for a in argv if a != "--debug"]
        if args.command is None:
            raise _UsageError(f"no command given: expected one of {', '.join(commands)} (see 'eelsim --help')")
        for opt in ("out", "mjcf"):  # an empty path would write into the working directory
            if getattr(args, opt, None) is not None and not str(getattr(args, opt)).strip():
                raise _UsageError(f"--{opt}: expected a path, got {getattr(args, opt)!r}")
        return commands[args.command](args)
    except (_UsageError, ConfigError) as exc:
        status = EXIT_USAGE
        err = exc
    except KeyboardInterrupt as exc:
        status = EXIT_TERMINATED if getattr(exc, "signal", None) == "SIGTERM" else EXIT_INTERRUPTED
        err = exc
    except (EelsimError, ValueError, TypeError, OSError, ImportError) as exc:  # ImportError: a missing extra
        status = EXIT_RUNTIME
        err = exc
    except Exception as exc:  # a bug: still one line, unless --debug
        status = EXIT_RUNTIME
        err = exc
    if debug and not isinstance(err, _UsageError):
        raise err
    if isinstance(err, KeyboardInterrupt):
        hint = getattr(args, "interrupt_hint", None)
        hint = hint() if callable(hint) else None
        msg = f"interrupted by {getattr(err, 'signal', None) or 'SIGINT'}" + (f"; {hint}" if hint else "")
    elif isinstance(err, (_UsageError, ConfigError, EelsimError, ValueError, TypeError, OSError, ImportError)):
        msg = _one_line(err) + _partial_note(err)
    else:
        msg = f"internal error ({type(err).__name__}: {_one_line(err)}); rerun with --debug for the traceback" + \
            _partial_note(err)
    print(f"eelsim: error: {msg}", file=sys.stderr)
    return status
