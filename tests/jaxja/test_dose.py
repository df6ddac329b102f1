"""The dose-response of a swept bonus setting: its table against a direct NumPy computation,
its figure, and the page of results that is written from the committed files."""

import pathlib
import re

import numpy as np
import pytest

from jaxja.study.dose import dose_table, fill_page, plot_dose, section

ROOT = pathlib.Path(__file__).resolve().parents[2]


def synthetic_rows(seed: int = 0) -> list[dict]:
    rng = np.random.default_rng(seed)
    rows = []
    for beta in (0.0, 0.1, 1.0):
        for s in range(3):
            for chunk in range(4):
                rows.append({"seed": s, "beta_max": beta, "chunk": chunk,
                             "env_steps": 100 * (chunk + 1),
                             **{k: float(rng.normal(beta, 1)) for k in (
                                 "divergence", "eval_divergence", "eval_shared_top_cell",
                                 "eval_meetings", "eval_return")}})
    return rows


def test_the_table_is_the_seeds_last_evaluations_and_rliables_statistics():
    rows = synthetic_rows()
    table = dose_table(rows, "beta_max", "Meetup", last=2, reps=200)
    assert table["values"] == [0.0, 0.1, 1.0] and table["env_steps"] == 400
    assert [k for k, _ in table["measures"]] == ["divergence", "eval_divergence",
                                                 "eval_shared_top_cell", "eval_meetings",
                                                 "eval_return"]  # no entropy in these rows

    def seeds(beta, key, last=None):
        out = []
        for s in range(3):
            mine = sorted((r for r in rows if r["beta_max"] == beta and r["seed"] == s),
                          key=lambda r: r["chunk"])
            values = [r[key] for r in mine]
            out.append(np.mean(values[-last:] if last else values))
        return np.array(out)

    for i, beta in enumerate((0.0, 0.1, 1.0)):
        for key in ("divergence", "eval_meetings"):
            e, e_all = table[key][i], table[key + "_over_training"][i]
            np.testing.assert_allclose(e["seeds"], seeds(beta, key, 2), rtol=1e-12)
            np.testing.assert_allclose(e_all["seeds"], seeds(beta, key), rtol=1e-12)
            # with 3 seeds the interquartile mean trims nothing: it is their mean
            assert e["iqm"][0] == pytest.approx(np.mean(seeds(beta, key, 2)))
            assert e["iqm"][1] <= e["iqm"][0] <= e["iqm"][2]
            if i:  # P(value > smallest) over every pair of seeds, ties counted half
                a, b = seeds(beta, key, 2), seeds(0.0, key, 2)
                p = np.mean([(x > y) + 0.5 * (x == y) for x in a for y in b])
                assert e["vs_smallest"]["p"][0] == pytest.approx(p)


def test_the_figure_and_the_section(tmp_path):
    rows = synthetic_rows(1)
    table = dose_table(rows, "beta_max", "Meetup", last=2, reps=100)
    table.update(total_steps=800)
    plot_dose(table, rows, tmp_path / "dose.png")
    assert (tmp_path / "dose.png").read_bytes()[:4] == b"\x89PNG"
    text = section(table, "x", "jaxja sweep ...", "abc1234")
    assert "400 env steps per seed of the 800 it trains to" in text
    assert text.count("\n| ") == 4  # the header and one row per value
    assert "| 0.1 | " in text and "; P " in text


def test_the_page_says_what_the_committed_results_hold():
    page = ROOT / "docs" / "joint-attention.md"
    text = page.read_text()
    assert "<!-- dose:" in text
    assert fill_page(text, ROOT / "docs" / "results" / "dose") == text, (
        "docs/joint-attention.md differs from its results: run experiments/dose_results.py")


def test_the_pages_locality_tables_are_the_committed_files():
    """Where each map goes (docs/results/dose/NAME/locality.json), tabled by the script that
    measured it."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "dose_results", ROOT / "experiments" / "dose_results.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    text = (ROOT / "docs" / "joint-attention.md").read_text()
    committed = sorted(p.parent.name for p in (ROOT / "docs" / "results" / "dose").glob(
        "*/locality.json"))
    assert sorted(re.findall(r"<!-- locality:(\S+) ", text)) == committed  # each one, once
    assert module.fill_locality(text, ROOT / "docs" / "results" / "dose") == text, (
        "rewrite them: python experiments/dose_results.py --sweeps DIR")
