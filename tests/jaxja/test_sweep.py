"""Sweeps: a swept setting trains what `jaxja train` trains alone with it (same seeds), the
tables equal a recomputation from metrics.csv, a finished sweep resumes without training,
settings that shape the program get programs of their own, and bad grids are named."""

import csv
import json

import numpy as np
import pytest

from jaxja.config import preset
from jaxja.run.rundir import read_metrics
from jaxja.run.runner import Run
from jaxja.run.sweep import Sweep, parse_grid, program_rows, sweep_programs

# Its module-scoped fixture is costly: keep the module on one xdist worker (--dist loadgroup).
pytestmark = pytest.mark.xdist_group("test_sweep")


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    base = preset("tiny", env="Meetup", method="ja")
    sweep = Sweep(base, parse_grid(["lr=1e-3,3e-3"]), out / "sweep", num_seeds=2, seed=5,
                  progress=False)
    sweep.train()
    return base, sweep


@pytest.mark.slow
def test_a_swept_setting_trains_what_train_trains_alone(swept, tmp_path):
    base, sweep = swept
    assert len(sweep.programs) == 1  # lr is traced: both values and both seeds in one program
    alone = Run(base.replace(lr=3e-3), tmp_path / "alone", num_seeds=2, seed=5, progress=False)
    alone.train()
    ours = [r for r in read_metrics(sweep.out / "metrics.csv") if r["lr"] == pytest.approx(3e-3)]
    theirs = read_metrics(tmp_path / "alone" / "metrics.csv")
    key = lambda r: (r["chunk"], r["seed"])  # noqa: E731
    assert [key(r) for r in sorted(ours, key=key)] == [key(r) for r in sorted(theirs, key=key)]
    for a, b in zip(sorted(ours, key=key), sorted(theirs, key=key), strict=True):
        for k in b.keys() - {"steps_per_s"}:
            # Not bitwise: 4 rows vectorise differently from 2 (last-bit differences); the
            # CSV keeps 6 decimals.
            np.testing.assert_allclose(a[k], b[k], rtol=1e-5, atol=2e-6, err_msg=k)


@pytest.mark.slow
def test_the_summary_is_the_final_and_best_return_of_each_setting(swept):
    _, sweep = swept
    rows = read_metrics(sweep.out / "metrics.csv")
    assert len(rows) == 2 * 2 * 2  # settings x seeds x evaluation points
    with open(sweep.out / "summary.csv") as f:
        summary = list(csv.DictReader(f))
    assert [float(s["lr"]) for s in summary] == pytest.approx([1e-3, 3e-3])
    for s in summary:
        mine = [r for r in rows if r["lr"] == pytest.approx(float(s["lr"]))]
        final = [r["eval_return"] for r in mine if r["chunk"] == 1]
        best = [max(r["eval_return"] for r in mine if r["seed"] == seed) for seed in (5, 6)]
        assert float(s["final_return_mean"]) == pytest.approx(np.mean(final))
        assert float(s["final_return_std"]) == pytest.approx(np.std(final))
        assert float(s["best_return_mean"]) == pytest.approx(np.mean(best))
        assert int(s["seeds"]) == 2
    assert (sweep.out / "sweep_lr.png").stat().st_size > 1000
    assert json.loads((sweep.out / "sweep.json").read_text())["grid"] == {"lr": [1e-3, 3e-3]}


@pytest.mark.slow
def test_a_finished_sweep_resumes_without_training(swept, monkeypatch):
    _, sweep = swept
    before = (sweep.out / "metrics.csv").read_text()
    monkeypatch.setattr(Run, "_compile", lambda *a: pytest.fail("a finished sweep compiled"))
    again = Sweep(None, None, sweep.out, resume=True, progress=False)
    assert again.grid == sweep.grid and again.num_seeds == 2 and again.seed == 5
    again.train()
    assert (sweep.out / "metrics.csv").read_text() == before


def test_settings_that_shape_the_program_get_programs_of_their_own():
    base = preset("tiny", env="Meetup", method="ja")
    progs = sweep_programs(base, parse_grid(["lr=1e-3,3e-3", "lstm_size=8,16",
                                             "divergence=jsd,kl"]))
    assert [(p.config.net.lstm_size, p.config.divergence) for p in progs] == [
        (8, "jsd"), (8, "kl"), (16, "jsd"), (16, "kl")]
    assert all([s["lr"] for s in p.settings] == [1e-3, 3e-3] for p in progs)
    rows = program_rows(progs[0], seed=3, num_seeds=2)
    assert rows == [{"seed": 3, "lr": 1e-3}, {"seed": 4, "lr": 1e-3},
                    {"seed": 3, "lr": 3e-3}, {"seed": 4, "lr": 3e-3}]
    maddpg = sweep_programs(preset("tiny", env="Meetup", method="maddpg"),
                            parse_grid(["maddpg_lr=1e-3,1e-2", "lr=1e-3,1e-2"]))
    assert len(maddpg) == 2  # PPO's lr is no input of MADDPG's program


@pytest.mark.parametrize("spec, message", [
    ("lr", "expected NAME=V1,V2"),
    ("learning_rate=1e-3", "is no setting; allowed:"),
    ("lr=fast", "could not convert"),
    ("lr=1e-3,1e-3", "a value is repeated"),
])
def test_bad_grids_are_named(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_grid([spec])


def test_bad_values_and_row_settings_fail_before_anything_is_written(tmp_path):
    base = preset("tiny", env="Meetup", method="ja")
    with pytest.raises(ValueError, match="num_envs"):
        Sweep(base, parse_grid(["num_envs=8,7"]), tmp_path / "s")  # 7 envs: 2 minibatches
    assert not (tmp_path / "s").exists()
    with pytest.raises(ValueError, match="lstm_size cannot vary inside one ja program"):
        Run(base, tmp_path / "r", rows=[{"seed": 0, "lstm_size": 16}])
    assert not (tmp_path / "r").exists()
    with pytest.raises(ValueError, match="needs at least one --grid"):
        parse_grid([])
