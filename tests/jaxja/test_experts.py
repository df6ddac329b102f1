"""Frozen experts (the paper's section 5.3): loaded from a finished run, never learning, their
maps in the bonus; the novices beside them learn."""

import shutil

import chex
import jax
import numpy as np
import pytest

from jaxja.algos.experts import keep_frozen
from jaxja.config import preset
from jaxja.run.finished import load_run
from jaxja.run.runner import Run

# Its module-scoped fixture is costly: keep the module on one xdist worker (--dist loadgroup).
pytestmark = pytest.mark.xdist_group("test_experts")

TASKLIST = (("size", 6),)


def tiny(**kw):
    return preset("tiny", **{"env_overrides": TASKLIST, **kw})


@pytest.fixture(scope="module")
def expert_runs(tmp_path_factory):
    """A three-agent expert run (TaskList-Experts) and novices trained beside its agents 0, 1."""
    root = tmp_path_factory.mktemp("experts")
    trio = Run(tiny(env="TaskList-Experts", method="ja"), root / "trio", num_seeds=2,
               seed=5, progress=False)
    trio.train()
    return root, novices(root / "trio", root / "novices", expert_seed=1)


def novices(expert_dir, out, **kw):
    cfg = tiny(env="TaskList-Experts", method="ja", experts=str(expert_dir), **kw)
    run = Run(cfg, out, num_seeds=2, progress=False)
    first = jax.device_get(run.initial_state(truncate=False)[0].params)
    return run, first, jax.device_get(run.train().params)


def expert_params(run_dir, seed=0):
    run, state = load_run(run_dir)
    return jax.tree.map(lambda x: np.asarray(x[seed]), run.learner.policy_params(state))


def rows(tree, agents, seed=None):
    return jax.tree.map(lambda x: x[agents] if seed is None else x[seed, agents], tree)


def test_experts_stay_bitwise_equal_and_novices_learn(expert_runs):
    """Default positions (all but the last) from a 3-agent run: agents 0 and 1 end equal to the
    expert run's agents 0 and 1 (of its seed 1) in every seed; agent 2 changes."""
    root, (_, first, final) = expert_runs
    loaded = expert_params(root / "trio", seed=1)
    for s in range(2):
        chex.assert_trees_all_equal(rows(final, np.array([0, 1]), s),
                                    rows(loaded, np.array([0, 1])))
    changed = jax.tree.map(lambda a, b: bool(np.any(a[:, 2] != b[:, 2])), first, final)
    assert any(jax.tree.leaves(changed)), "the novice did not learn"


def test_a_one_agent_expert_fills_any_position(tmp_path):
    Run(tiny(env="TaskList", method="attention", env_overrides=TASKLIST + (("num_agents", 1),)),
        tmp_path / "solo", progress=False).train()
    _, first, final = novices(tmp_path / "solo", tmp_path / "n", expert_agents=(1,))
    solo = rows(expert_params(tmp_path / "solo"), 0)
    for s in range(2):
        chex.assert_trees_all_equal(rows(final, 1, s), solo)
    for agent in (0, 2):
        changed = jax.tree.map(lambda a, b, i=agent: bool(np.any(a[:, i] != b[:, i])),
                               first, final)
        assert any(jax.tree.leaves(changed)), f"novice {agent} did not learn"


def test_resume_keeps_the_experts(expert_runs):
    root, (_, _, final) = expert_runs
    _, state = load_run(root / "novices")
    chex.assert_trees_all_equal(jax.device_get(state.params), final)


def test_an_expert_beside_the_run_moves_with_it(expert_runs, tmp_path):
    """experts='../trio' is read from the novices' own directory, so both directories move
    together: the moved pair resumes with the same experts."""
    root, _ = expert_runs
    shutil.copytree(root / "trio", tmp_path / "a" / "trio")
    cfg = tiny(env="TaskList-Experts", method="ja", experts="../trio", expert_seed=1)
    Run(cfg, tmp_path / "a" / "novices", num_seeds=2, progress=False).train(stop_after=1)
    shutil.move(tmp_path / "a", tmp_path / "b")
    final = jax.device_get(Run(None, tmp_path / "b" / "novices", resume=True,
                               progress=False).train().params)
    loaded = expert_params(tmp_path / "b" / "trio", seed=1)
    for s in range(2):
        chex.assert_trees_all_equal(rows(final, np.array([0, 1]), s),
                                    rows(loaded, np.array([0, 1])))


@pytest.mark.parametrize("kw, message", [
    (dict(expert_agents=(0, 1, 2)), "at least one"),
    (dict(expert_agents=(3,)), "0..2"),
    (dict(expert_agents=(1, 1)), "distinct"),
    (dict(method="maddpg"), "maddpg"),
    (dict(expert_seed=4), "expert_seed"),
])
def test_bad_expert_settings_are_named(expert_runs, tmp_path, kw, message):
    cfg = tiny(**{"env": "TaskList-Experts", "method": "ja",
                  "experts": str(expert_runs[0] / "trio"), **kw})
    with pytest.raises(ValueError, match=message):
        Run(cfg, tmp_path / "n", progress=False)
    assert not (tmp_path / "n" / "checkpoints").exists()


def test_an_expert_of_another_network_or_method_is_refused(expert_runs, tmp_path):
    other = tiny(env="TaskList-Experts", method="ja", experts=str(expert_runs[0] / "trio"))
    wider = other.replace(net=other.net.__class__(**{**other.net.__dict__, "lstm_size": 16}))
    with pytest.raises(ValueError, match="lstm_size"):
        Run(wider, tmp_path / "a", progress=False)
    with pytest.raises(ValueError, match="method 'ja'"):
        Run(other.replace(method="ippo"), tmp_path / "b", progress=False)


def test_an_unfinished_expert_run_is_refused(expert_runs, tmp_path):
    """The expert run without its final checkpoint (as if interrupted before its end)."""
    shutil.copytree(expert_runs[0] / "trio", tmp_path / "half")
    last = max(int(p.name) for p in (tmp_path / "half" / "checkpoints").iterdir()
               if p.name.isdigit())
    shutil.rmtree(tmp_path / "half" / "checkpoints" / str(last))
    cfg = tiny(env="TaskList-Experts", method="ja", experts=str(tmp_path / "half"))
    with pytest.raises(ValueError, match="not finished"):
        Run(cfg, tmp_path / "n", progress=False)


def test_keep_frozen_takes_frozen_rows_from_old():
    new = {"w": np.arange(6, dtype=np.float32).reshape(3, 2), "count": np.int32([5, 5, 5])}
    old = {"w": -np.ones((3, 2), np.float32), "count": np.int32([1, 1, 1])}
    out = keep_frozen(np.array([True, False, True]), new, old)
    np.testing.assert_array_equal(out["w"], [[-1, -1], [2, 3], [-1, -1]])
    np.testing.assert_array_equal(out["count"], [1, 5, 1])


def test_per_agent_holds_frozen_rows_and_steps_the_others_as_their_own_optimiser():
    import jax.numpy as jnp
    import optax

    from jaxja.algos.experts import per_agent

    tx = optax.adam(0.1)
    params = {"w": jnp.arange(6, dtype=jnp.float32).reshape(3, 2)}
    grads = {"w": jnp.array([[1.0, -2.0], [0.5, 3.0], [-1.0, 1.0]])}
    frozen = np.array([False, True, False])
    stacked = per_agent(tx, frozen)
    state = stacked.init(params)
    updates, new_state = stacked.update(grads, state, params)
    np.testing.assert_array_equal(updates["w"][1], 0.0)
    chex.assert_trees_all_equal(jax.tree.map(lambda x: x[1], new_state),
                                jax.tree.map(lambda x: x[1], state))  # its state is kept
    for row in (0, 2):  # as each agent's own Adam would
        own = jax.tree.map(lambda x, r=row: x[r], params)
        want, _ = tx.update(jax.tree.map(lambda x, r=row: x[r], grads), tx.init(own), own)
        np.testing.assert_allclose(updates["w"][row], want["w"], rtol=1e-6)
    assert jax.tree.leaves(new_state)[0][0] == 1  # the others' step counts moved
    free, _ = per_agent(tx).update(grads, state, params)
    assert float(jnp.abs(free["w"][1]).max()) > 0
