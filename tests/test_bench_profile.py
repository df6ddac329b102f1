"""bench/profile_update.py times the update's parts, each called on what it reads: every part
traces on its inputs (a `tiny` config, traced, not timed), so the bench runs as written."""

import pathlib

import jax

BENCH = pathlib.Path(__file__).resolve().parents[1] / "bench"
PARTS = {"rollout", "bonus", "bootstrap + GAE", "forward (1 minibatch)",
         "forward + backward (1 minibatch)", "Adam (1 step)", "epochs", "update"}


def test_every_part_of_the_profiled_update_traces_on_its_inputs(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCH))  # the benches import their neighbours by name
    import profile_update
    import train_throughput

    monkeypatch.setitem(train_throughput.CONFIGS, "tiny", ("tiny", {}))
    inputs = profile_update.update_inputs("tiny", "ja")
    parts = profile_update.update_parts(inputs)
    assert set(parts) == PARTS
    shapes = {name: jax.eval_shape(fn, *args) for name, (fn, args) in parts.items()}
    updated, metrics = shapes["update"]
    assert jax.tree.structure(updated) == jax.tree.structure(inputs.state)
    assert "divergence" in metrics and "loss" in metrics
