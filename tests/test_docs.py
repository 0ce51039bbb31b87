"""The generated reference pages in docs/ match the code they document."""

from pathlib import Path

from eelsim import config, io

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_config_reference_is_current():
    assert config.schema_markdown().strip() in (DOCS / "config.md").read_text(encoding="utf-8")


def test_results_reference_is_current():
    assert io.results_table().strip() in (DOCS / "results.md").read_text(encoding="utf-8")


# --- benchmark numbers: generated from benchmarks/results/*.json, never written by hand ----------------

ROOT = DOCS.parent


def _table_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_table", ROOT / "benchmarks" / "table.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_benchmark_tables_are_generated_from_the_results():
    """docs/benchmarks.md and the README's speed table are what benchmarks/table.py makes of the JSON."""
    table = _table_module()
    docs = table.load()
    assert {"peers", "torque", "laws", "cold_start", "optimisations"} <= set(docs)
    assert (DOCS / "benchmarks.md").read_text(encoding="utf-8") == table.document(docs)
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert table.headline(docs) in readme
    assert len(table.headline(docs).splitlines()) == len(table.HEADLINE) + 4  # every headline row was found


def test_every_benchmark_result_names_its_commit_cpu_and_date():
    import json
    import re

    for p in sorted((ROOT / "benchmarks" / "results").glob("*.json")):
        d = json.loads(p.read_text())
        s = d["stamp"]
        assert re.fullmatch(r"[0-9a-f]{10}(\+dirty)?", s["commit"]), (p.name, s["commit"])
        assert s["cpu"] and s["cpus"] >= 1 and re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", s["date"]), p.name
        assert d["rows"] and all({"measure", "value", "unit", "ratio", "note"} <= set(r) for r in d["rows"]), p.name


def test_the_specification_pages_hold_no_timings():
    """model.md and control.md hold the maths; times live in docs/benchmarks.md (generated)."""
    import re

    timing = re.compile(r"\d\s*(µs|ns)\b|\d(\.\d+)?\s*[–-]\s*\d+(\.\d+)?\s*×")
    for page in ("model.md", "control.md"):
        for i, line in enumerate((DOCS / page).read_text(encoding="utf-8").splitlines(), 1):
            assert not timing.search(line), f"docs/{page}:{i} quotes a timing: {line.strip()}"
