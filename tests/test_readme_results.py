"""The README's table of results is written from the committed results.json, by the code
that writes the report's: a number changed in one place shows here."""

import json
import pathlib
import re

from jaxja.study.report import verdict_table

ROOT = pathlib.Path(__file__).resolve().parent.parent


def test_the_readme_verdicts_are_the_committed_studys():
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"<!-- verdicts:(\S+) -->\n(.*?)\n<!-- /verdicts -->", text, re.S)
    assert blocks, "the README has no verdicts table"
    for study, table in blocks:
        results = json.loads((ROOT / study / "results.json").read_text())
        expected = verdict_table(results["claims"], results.get("missing", {}),
                                 f"{study}/REPORT.md")
        assert table.splitlines() == expected, f"rewrite the README's table from {study}"
