"""The PPO learner end to end on tiny configurations: the bonus reaches training, episode
boundaries, time-out bootstrapping, determinism, and resume equals uninterrupted."""

import csv

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxja.algos.hparams import settings
from jaxja.algos.learner import training_env
from jaxja.algos.ppo import add_bonus, collect_trajectory, make_ppo
from jaxja.config import preset
from jaxja.run.machine import code_version, cpu_model, read_machines
from jaxja.run.rundir import RunDirError
from jaxja.run.runner import Run

# Its module-scoped fixture is costly: keep the module on one xdist worker (--dist loadgroup).
pytestmark = pytest.mark.xdist_group("test_ppo")


def tiny(**kw):
    return preset("tiny", **kw)


def rollout(learner):
    """One rollout of the learner's config, as a function of its state."""
    env = training_env(learner.env)
    return lambda s: collect_trajectory(env, learner.agents, learner.config.rollout_len, s)


def leaves_equal(a, b):
    try:
        chex.assert_trees_all_equal(a, b)
    except AssertionError:
        return False
    return True


@pytest.fixture(scope="module")
def one_update():
    """Params after one update from the same initial state, for ja, attention, ja beta=0."""
    out = {}
    for name, cfg in {"ja": tiny(method="ja", beta_warmup_steps=0),
                      "attention": tiny(method="attention", beta_warmup_steps=0),
                      "ja_beta0": tiny(method="ja", beta_max=0.0)}.items():
        learner = make_ppo(cfg)
        state = jax.jit(learner.init)(jax.random.PRNGKey(3))
        new, metrics = jax.jit(learner.update)(state)
        out[name] = (state, new, metrics)
    return out


def test_bonus_changes_what_ppo_trains_on(one_update):
    """Regression for the released code's bug: the bonus was added to a copy that was thrown
    away, so 'ja' trained exactly like 'attention'. Same seed, same rollout: only the bonus can
    make the updated parameters differ."""
    s_ja, new_ja, m_ja = one_update["ja"]
    s_att, new_att, m_att = one_update["attention"]
    _, new_b0, _ = one_update["ja_beta0"]
    assert leaves_equal(s_ja.params, s_att.params)
    assert float(m_ja["beta"]) == pytest.approx(1e-2)
    assert float(m_att["beta"]) == 0.0
    assert float(m_ja["ja_bonus"]) < 0.0  # minus a divergence
    assert not leaves_equal(new_ja.params, new_att.params)
    assert leaves_equal(new_b0.params, new_att.params)


def test_train_rewards_add_beta_times_the_bonus():
    learner = make_ppo(tiny(method="ja", beta_warmup_steps=1000, beta_max=0.5))
    state = jax.jit(learner.init)(jax.random.PRNGKey(0))
    _, traj = jax.jit(rollout(learner))(state)
    rewards, r_ja_mean, div, top, entropy, beta = add_bonus(
        learner.config, settings(learner.config), traj, jnp.int32(500))
    cells = np.prod(traj.maps.shape[-2:])
    assert 0.0 <= float(top) <= 1.0 and 0.0 < float(entropy) <= np.log(cells) + 1e-5
    assert float(beta) == pytest.approx(0.25)
    from jaxja.agents import bonus

    per_step = traj.maps  # [T, N, A, H, W]
    r_ja = bonus.ja_bonus(per_step, "jsd", "shared").transpose(2, 0, 1)
    np.testing.assert_allclose(np.asarray(rewards), np.asarray(traj.rewards + 0.25 * r_ja),
                               rtol=1e-6, atol=1e-7)
    # shared aggregation: every agent gets the same bonus
    np.testing.assert_allclose(np.asarray(r_ja[0]), np.asarray(r_ja[1]), rtol=1e-6)


def test_rollout_marks_episode_starts_and_bootstraps_time_outs():
    cfg = tiny(method="attention", env_overrides=(("size", 5), ("max_steps", 3)))
    learner = make_ppo(cfg)
    state = jax.jit(learner.init)(jax.random.PRNGKey(1))
    after, traj = jax.jit(rollout(learner))(state)
    starts, done = np.asarray(traj.starts), np.asarray(traj.done)
    assert starts[0].all()
    np.testing.assert_array_equal(starts[1:], done[:-1])  # reset right after every end
    np.testing.assert_array_equal(np.asarray(after.starts), done[-1])
    truncated = np.asarray(traj.truncated)
    # max_steps 3: an env that did not meet first times out at its third step
    assert (truncated[2] | np.asarray(traj.terminated)[:3].any(0)).all() and truncated.any()
    assert not (truncated & np.asarray(traj.terminated)).any()
    fv = np.asarray(traj.final_values)
    assert np.all(fv[:, truncated] != 0.0)  # the value net ran on the final observations
    assert np.all(fv[:, ~truncated.any(1)] == 0.0)  # and only on steps where some env timed out


def test_same_seed_same_metrics_different_seeds_differ():
    """Two lanes of one seed end with the same parameters and metrics, bit for bit; a third
    seed's parameters differ in every leaf and its rollouts in their rewards and bonus."""
    learner = make_ppo(tiny(method="ja"))
    init, chunk = jax.jit(jax.vmap(learner.init)), jax.jit(jax.vmap(learner.chunk))
    keys = jax.vmap(jax.random.PRNGKey)(jnp.array([0, 0, 1]))
    state, m = chunk(init(keys))
    for leaf in jax.tree.leaves(state.params):
        leaf = np.asarray(leaf)
        np.testing.assert_array_equal(leaf[0], leaf[1])
        assert not np.array_equal(leaf[0], leaf[2]), leaf.shape
    for k, v in m.items():
        v = np.asarray(v)
        np.testing.assert_array_equal(v[0], v[1], err_msg=k)
    for k in ("ja_bonus", "env_reward", "loss"):
        assert not np.array_equal(np.asarray(m[k])[0], np.asarray(m[k])[2]), k


def _rows(path):
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k != "steps_per_s"} for r in csv.DictReader(f)]


def test_resume_equals_uninterrupted(tmp_path):
    cfg = tiny(method="ja", total_steps=512)
    full = Run(cfg, tmp_path / "full", num_seeds=2, progress=False)
    state_full = full.train()
    part = Run(cfg, tmp_path / "part", num_seeds=2, progress=False)
    part.train(stop_after=2)
    resumed = Run(None, tmp_path / "part", resume=True, progress=False)
    state_resumed = resumed.train()
    assert leaves_equal(state_full.params, state_resumed.params)
    assert _rows(tmp_path / "full" / "metrics.csv") == _rows(tmp_path / "part" / "metrics.csv")
    assert len(_rows(tmp_path / "full" / "metrics.csv")) == 2 * cfg.num_chunks
    # each train call says where it ran, from the chunk it started at
    machines = read_machines(tmp_path / "part")
    assert [m["first_chunk"] for m in machines] == [0, 2]
    assert machines[0]["cpu"] == cpu_model() and machines[0]["cores"] >= 1
    assert machines[0]["devices"] == jax.device_count()
    assert machines[0]["jaxja"] == code_version()


def test_existing_run_dir_is_refused(tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "notes.txt").write_text("keep me")
    with pytest.raises(RunDirError, match="--resume.*--overwrite"):
        Run(tiny(), tmp_path / "run", progress=False)
    assert (tmp_path / "run" / "notes.txt").read_text() == "keep me"
    with pytest.raises(RunDirError, match="holds no run"):
        Run(None, tmp_path / "empty", resume=True, progress=False)


def test_bad_config_fails_before_the_directory_is_touched(tmp_path):
    with pytest.raises(ValueError, match="not divisible"):
        Run(tiny(num_envs=6, num_minibatches=4), tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()
