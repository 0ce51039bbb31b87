"""The generated reference pages in docs/ match the code they document."""

from pathlib import Path

from eelsim import config, io

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_config_reference_is_current():
    assert config.schema_markdown().strip() in (DOCS / "config.md").read_text(encoding="utf-8")


def test_results_reference_is_current():
    assert io.results_table().strip() in (DOCS / "results.md").read_text(encoding="utf-8")
