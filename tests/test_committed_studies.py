"""A committed study rebuilds from the repository alone: `--report-only` on a copy of
docs/results/NAME (its runs' config.json, metrics.csv and machines.jsonl, and the evaluations
the report rests on; no checkpoints) writes the committed REPORT.md and results.json again."""

from __future__ import annotations

import json
import pathlib
import shutil

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
STUDIES = sorted(p.parent for p in (ROOT / "docs" / "results").glob("*/runs"))


def _without_header(text: str) -> list[str]:
    """The report but its header line (when and where it was written)."""
    return [line for line in text.splitlines() if not line.startswith("Written ")]


@pytest.mark.slow
@pytest.mark.parametrize("study", STUDIES, ids=[p.name for p in STUDIES])
def test_report_only_on_a_copy_rebuilds_the_committed_report(study, tmp_path):
    from jaxja.study import reproduce

    copy = tmp_path / study.name
    shutil.copytree(study, copy)
    assert not list(copy.glob("runs/*/checkpoints")), "a committed study keeps no checkpoints"
    want = json.loads((study / "results.json").read_text())
    evals = sorted(p.name for p in (copy / "evals").iterdir())
    reproduce(want["budget"]["name"], copy, report_only=True, progress=False)
    got = json.loads((copy / "results.json").read_text())
    assert sorted(p.name for p in (copy / "evals").iterdir()) == evals, "nothing re-measured"
    assert (got["claims"], got["missing"], got["runs"]) == (
        want["claims"], want["missing"], want["runs"])
    assert _without_header((copy / "REPORT.md").read_text()) == _without_header(
        (study / "REPORT.md").read_text()), f"rewrite it: jaxja reproduce --report-only {study}"
