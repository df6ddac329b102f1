"""The runner's failure handling: a non-finite loss stops the run, names the update and keeps
the last good checkpoint."""

import csv

import jax
import pytest

import jaxja.run.programs as programs_mod
from jaxja.config import preset
from jaxja.run.runner import NonFiniteLossError, Run


def test_non_finite_loss_stops_and_keeps_the_last_good_checkpoint(tmp_path, monkeypatch):
    real = programs_mod.make_learner

    def poisoned(config, mesh=None, experts=None):
        learner = real(config, mesh, experts)

        def chunk(state, hp=None):
            state, metrics = learner.chunk(state, hp)
            # From the second chunk on, pretend update 3 of it produced a NaN loss.
            bad = jax.numpy.where(state.updates > config.updates_per_chunk,
                                  state.updates - 1, -1)
            return state, {**metrics, "first_nonfinite_update": bad}

        return learner._replace(chunk=chunk)

    monkeypatch.setattr(programs_mod, "make_learner", poisoned)
    cfg = preset("tiny", method="attention", total_steps=512)
    run = Run(cfg, tmp_path / "run", progress=False)
    with pytest.raises(NonFiniteLossError, match=r"update 3 .*chunk 1.*last good checkpoint"):
        run.train()
    assert run.checkpoints.latest() == 1  # the chunk before the bad one
    with open(tmp_path / "run" / "metrics.csv", newline="") as f:
        assert [int(r["chunk"]) for r in csv.DictReader(f)] == [0]
