"""The core installs and runs without the optional extras (dask, cma, tomli-w, pyarrow, plotly,
imageio-ffmpeg, gymnasium, Pinocchio, MuJoCo): each is imported only by what needs it, and what needs
it says which extra to install."""

from __future__ import annotations

import subprocess
import sys
import textwrap

OPTIONAL = ("dask", "distributed", "cma", "tomli_w", "pyarrow", "plotly", "imageio_ffmpeg", "gymnasium",
            "pinocchio", "mujoco")

BLOCK = textwrap.dedent(f"""
    import sys
    class _Block:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in {OPTIONAL!r}:
                raise ImportError(f"{{name}} is not installed (blocked by the test)")
    sys.meta_path.insert(0, _Block())
""")


def _run(code, tmp_path):
    return subprocess.run([sys.executable, "-c", BLOCK + textwrap.dedent(code)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=600)


def test_core_cli_and_a_sweep_run_without_the_extras(tmp_path):
    r = _run("""
        import warnings
        import eelsim
        from eelsim.cli import build_parser
        build_parser()  # every subcommand's parser, the sweep's included
        from eelsim.sweep import parse_sweep, run_sweep
        warnings.simplefilter("ignore")
        spec = parse_sweep({"duration": 2.0, "dt": 0.01, "parameters": [{"key": "gait.period", "values": [2.0]}]})
        out = run_sweep(spec, "s", workers=1, progress=False)
        assert out.rows[0]["status"] == "ok", out.rows
        assert "results.csv" in out.files and "results.parquet" not in out.files  # no pyarrow: CSV only
        swim = eelsim.simulate(eelsim.paper_model(), eelsim.TravellingWave(), 0.5, 0.01)
        print("ok", len(swim.time))
    """, tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("ok 51")


def test_what_needs_an_extra_names_it(tmp_path):
    (tmp_path / "opt.toml").write_text('duration = 2.0\n[[parameters]]\nkey = "gait.period"\nbounds = [2.0, 3.0]\n'
                                       '[[parameters]]\nkey = "gait.wavelength"\nbounds = [1.0, 2.0]\n')
    r = _run("""
        from eelsim.cli import main
        import sys
        sys.exit(main(["optimize", "opt.toml", "--out", "o"]))
    """, tmp_path)
    assert r.returncode != 0 and "pip install 'eelsim[sweep]'" in r.stderr and r.stderr.count("\n") == 1
    r = _run("""
        from eelsim.sweep import parse_sweep, run_sweep
        run_sweep(parse_sweep({"duration": 2.0, "dt": 0.01, "parameters": [{"key": "gait.period", "values": [2.0]}]}),
                  "d", scheduler="local", progress=False)
    """, tmp_path)
    assert r.returncode != 0 and "pip install 'eelsim[dask]'" in r.stderr
