"""Every Python block of the README runs as written (so the README cannot rot)."""

from __future__ import annotations

import contextlib
import re
from pathlib import Path

import pytest

import eelsim

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def test_the_readme_has_its_examples():
    assert len(BLOCKS) >= 3
    assert "eelsim.inverse_dynamics(robot" in BLOCKS[0]  # "Python in ten lines"
    assert any("FluidModel" in b for b in BLOCKS)  # a custom fluid model


@pytest.mark.parametrize("i", range(len(BLOCKS)))
def test_readme_block_runs(i, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a block that writes files writes them here
    code = compile(BLOCKS[i], f"README.md block {i + 1}", "exec")
    namespace: dict = {}
    # a fluid model of one's own runs on the reference path and says so, once
    expect = pytest.warns(eelsim.EelsimWarning, match="reference path") if "FluidModel" in BLOCKS[i] else \
        contextlib.nullcontext()
    with expect:
        exec(code, namespace)  # noqa: S102 - the README's own code
    if i == 0:  # the printed claim of the first block
        assert abs(namespace["swim"].head_position[-1][0] + 5.86) < 0.01
    if "FluidModel" in BLOCKS[i]:
        assert namespace["swim"].info["backend"] == "reference"


# --- the shell commands -------------------------------------------------------------------------------

SHELL = re.findall(r"```bash\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
# installing, the whole test suite and the benchmark are exempt (CI and benchmarks/ run them)
EXEMPT = ("python -m pip install", "python benchmarks/")
COMMANDS = [line.strip() for block in SHELL for line in block.splitlines()
            if line.strip() and not line.strip().startswith(EXEMPT)]


# a ```toml block whose first line is "# NAME.toml" is a file the commands read: written before they run
FILES = dict(re.findall(r"```toml\n# (\S+\.toml)\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S))


def test_the_readme_has_its_commands():
    assert {c.split()[1] for c in COMMANDS} == {"check-gait", "simulate", "plot", "config", "compare-fluids",
                                                "export", "sweep", "optimize", "animate", "view"}
    assert set(FILES) == {"sweep.toml", "opt.toml"}


def test_readme_commands_run_in_order(tmp_path, monkeypatch, capsys):
    import shlex

    from eelsim.cli import main

    monkeypatch.chdir(tmp_path)
    for name, text in FILES.items():
        Path(name).write_text(text, encoding="utf-8")
    for line in COMMANDS:
        words = shlex.split(line)
        assert words[0] == "eelsim", line
        target = None
        if ">" in words:
            words, target = words[:words.index(">")], words[words.index(">") + 1]
        capsys.readouterr()
        assert main(words[1:]) == 0, f"{line}: {capsys.readouterr().err}"
        if target is not None:
            Path(target).write_text(capsys.readouterr().out, encoding="utf-8")
    assert (tmp_path / "swim" / "results.npz").is_file() and (tmp_path / "eel.xml").is_file()
    assert len(list((tmp_path / "swim" / "figures").glob("*.png"))) == 7
    assert (tmp_path / "study" / "results.csv").read_text().count("\n") == 7  # header + 6 runs
    assert (tmp_path / "best-swim" / "results.npz").is_file()
    assert (tmp_path / "swim.gif").stat().st_size > 0 and "<script src" not in (tmp_path / "swim.html").read_text()
