"""``eelsim sweep`` and ``eelsim optimize``: their arguments and what they print (wired in eelsim.cli).

Usage and file errors are ConfigErrors (exit 2, one line naming the key); SIGINT and SIGTERM stop
the study at once, with every finished run already committed, and print the command that resumes it.
"""

from __future__ import annotations

import shlex
import signal
import sys
import warnings

from ..errors import ConfigError, EelsimWarning, Interrupted

__all__ = ["add_parsers", "sweep_command", "optimize_command"]


def _common(p, what):
    p.add_argument("--out", required=True, metavar="DIR", help="study directory (runs.sqlite, tables, figures)")
    p.add_argument("--workers", type=int, metavar="N", help="processes of the local pool (default: every core), "
                   "or workers of --scheduler local")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster: tcp://HOST:PORT, or 'local' to "
                   "start a LocalCluster (needs the extra 'dask')")
    p.add_argument("--resume", action="store_true", help=f"continue the {what} in --out (runs only what is missing)")
    p.add_argument("--force", action="store_true", help=f"start over in --out; with --resume: continue even if "
                   f"the {what} file changed")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")


def add_parsers(sub) -> None:
    """Add the ``sweep`` and ``optimize`` subcommands to the CLI's subparsers."""
    s = sub.add_parser("sweep", help="run a gait sweep (any config keys) on all cores or a Dask cluster",
                       description="Run every run of SWEEP.toml (docs/sweeps.md): one row per run in "
                                   "DIR/runs.sqlite, committed as it finishes; DIR/results.csv, maps.png and "
                                   "parameters.png at the end. An interrupted sweep continues with --resume.")
    s.add_argument("spec", metavar="SWEEP.toml")
    _common(s, "sweep")
    s.add_argument("--no-figures", action="store_true", help="do not draw maps.png and parameters.png")
    o = sub.add_parser("optimize", help="find the fastest or cheapest gait within limits (CMA-ES)",
                       description="Maximise speed or minimise cost of transport over the parameters of OPT.toml "
                                   "with CMA-ES, subject to its constraints (docs/sweeps.md). Writes "
                                   "history.csv, best.toml (a ready-to-run config) and convergence.png.")
    o.add_argument("spec", metavar="OPT.toml")
    _common(o, "optimization")


class _Stop:
    """SIGTERM raises Interrupted like SIGINT's KeyboardInterrupt (the committed runs stay); warnings are
    printed as one line, ``eelsim: warning: …``."""

    def __enter__(self):
        self.warnings = warnings.catch_warnings()
        self.warnings.__enter__()
        warnings.simplefilter("default", EelsimWarning)  # eelsim's own warnings are part of the output
        warnings.showwarning = lambda message, *a, **k: print(f"eelsim: warning: {message}", file=sys.stderr)
        self.old = signal.getsignal(signal.SIGTERM)
        try:
            signal.signal(signal.SIGTERM, self._raise)
        except ValueError:  # not the main thread
            self.old = None
        return self

    def _raise(self, signum, frame):
        raise Interrupted(signal.Signals(signum).name)

    def __exit__(self, *exc):
        self.warnings.__exit__(*exc)
        if self.old is not None:
            signal.signal(signal.SIGTERM, self.old)


def _run(args, load, run, **kw):
    """Check the arguments, read the file (refused before anything runs), then run the study."""
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers: expected an integer ≥ 1, got {args.workers}", key="--workers")
    spec = load(args.spec)
    again = [a for a in args.argv if a not in ("--force", "--resume")]
    args.interrupt_hint = lambda: f"finished runs are saved; to continue: {shlex.join(['eelsim', *again, '--resume'])}"
    with _Stop():
        return spec, run(spec, args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                         force=args.force, progress=not args.quiet, **kw)


def sweep_command(args) -> int:
    from .driver import run_sweep
    from .spec import load_sweep

    spec, out = _run(args, load_sweep, run_sweep, figures=not args.no_figures)
    if not args.quiet:
        total = ok = 0
        best = None
        for r in out.rows:  # one pass over the database's cursor: a study may hold 10⁶ rows
            total += 1
            if r["status"] == "ok" and r["speed"] is not None:
                ok += 1
                if best is None or r["speed"] > best["speed"]:
                    best = r
        print(f"{total} runs ({out.ran} run now on {out.executor}, {total - ok} failed) in {out.elapsed:.1f} s")
        if best is not None:
            keys = ", ".join(f"{p.key} = {best[p.key]!r}" for p in spec.parameters)
            print(f"fastest: {best['speed']:.4f} m/s at {keys}")
        print(f"wrote {', '.join(sorted(out.files))} to {args.out}")
    return 0


def optimize_command(args) -> int:
    from .optimize import load_optimization, run_optimize

    spec, out = _run(args, load_optimization, run_optimize)
    if not args.quiet:
        print(f"{out.evaluations} evaluations ({out.ran} run now) in {out.elapsed:.1f} s")
        if out.best is None:
            print("no feasible run found: every evaluation failed or violated a constraint", file=sys.stderr)
        else:
            b = out.best
            keys = ", ".join(f"{k} = {b[k]!r}" for k in spec.keys)
            print(f"best: speed {b['speed']:.4f} m/s, cost of transport {b['cost_of_transport']:.4g} J/(kg m), "
                  f"peak motor torque {b['peak_motor_torque']:.3g} N m at {keys}")
        print(f"wrote {', '.join(sorted(out.files))} to {args.out}")
    return 0
