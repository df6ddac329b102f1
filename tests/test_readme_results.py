"""The README's table of results is written from the committed results.json, by the code
that writes the report's: a number changed in one place shows here."""

import json
import pathlib
import re

from jaxja.study.report import readme_verdicts

ROOT = pathlib.Path(__file__).resolve().parent.parent


def test_the_readme_verdicts_are_the_committed_studys():
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"<!-- verdicts:(\S+) -->\n(.*?)\n<!-- /verdicts -->", text, re.S)
    assert blocks, "the README has no verdicts table"
    for study, table in blocks:
        results = json.loads((ROOT / study / "results.json").read_text())
        expected = readme_verdicts(results, f"{study}/REPORT.md")
        assert table.splitlines() == expected, f"rewrite the README's table from {study}"


def test_the_bars_table_is_the_committed_baselines():
    """docs/learning.md's random and blind bars are bench/results/baselines.json's, written
    by bench/baselines.py's own table code, each row naming its settings."""
    import sys

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        from baselines import markdown
    finally:
        sys.path.remove(str(ROOT / "bench"))
    text = (ROOT / "docs" / "learning.md").read_text()
    found = re.findall(r"<!-- baselines:(\S+) -->\n(.*?)\n<!-- /baselines -->", text, re.S)
    assert found, "docs/learning.md has no baselines table"
    for source, table in found:
        records = json.loads((ROOT / source).read_text())["records"]
        assert table.splitlines() == markdown(records), f"rewrite the table from {source}"
        assert all(r["episodes"] == 256 for r in records)


def test_the_bench_tables_are_the_committed_records():
    """bench/README.md's tables are written from bench/results/*.json by bench/tables.py."""
    import sys

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import tables
    finally:
        sys.path.remove(str(ROOT / "bench"))
    text = tables.README.read_text()
    assert set(re.findall(r"<!-- table:(\w+) -->", text)) == set(tables.TABLES)
    assert tables.fill(text) == text, "rewrite them: python bench/tables.py"
