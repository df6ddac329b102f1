"""The learners' shared pieces (learner.py) and PPO's pieces (ppo.py), each on its own."""

import chex
import jax
import jax.numpy as jnp
import numpy as np

from jaxja.algos.hparams import settings
from jaxja.algos.learner import summarize_chunk, training_env
from jaxja.algos.ppo import Batch, Rollout, advantages, collect_trajectory, make_ppo, select_envs
from jaxja.config import preset


def test_summarize_chunk_against_numpy():
    per_update = {"loss": jnp.array([1.0, 2.0, 4.0]), "ja_bonus": jnp.array([jnp.nan, -1.0, -2.0]),
                  "train_return_sum": jnp.array([3.0, 0.0, 5.0]),
                  "train_episodes": jnp.array([1, 0, 3]),
                  "loss_finite": jnp.array([True, False, False])}
    out = jax.jit(lambda m: summarize_chunk(m, jnp.int32(10), ("ja_bonus",)))(per_update)
    np.testing.assert_allclose(float(out["loss"]), np.mean([1.0, 2.0, 4.0]), rtol=1e-6)
    assert float(out["ja_bonus"]) == -1.5  # NaN-ignoring where some updates have none
    assert float(out["train_return"]) == 8.0 / 4  # per finished episode, over the chunk
    assert int(out["train_episodes"]) == 4
    assert int(out["first_nonfinite_update"]) == 11
    assert not {"train_return_sum", "loss_finite"} & set(out)
    ok = summarize_chunk({**per_update, "loss_finite": jnp.ones(3, bool)}, jnp.int32(0))
    assert int(ok["first_nonfinite_update"]) == -1
    assert np.isnan(float(ok["ja_bonus"]))  # a plain mean without the nan_mean key


class AdvantagesTest(chex.TestCase):
    @chex.variants(with_jit=True, without_jit=True)
    def test_time_outs_bootstrap_from_the_final_value(self):
        cfg = preset("tiny", gamma=0.5, gae_lambda=1.0)
        T, N = 3, 2
        zeros = jnp.zeros((1, T, N))
        truncated = jnp.array([[False, False], [True, False], [False, False]])
        traj = Rollout(obs=None, starts=None, actions=None, log_probs=None, values=zeros,
                       final_values=jnp.full((1, T, N), 8.0), rewards=zeros,
                       terminated=jnp.zeros((T, N), bool), truncated=truncated,
                       done=truncated, maps=None, episode_return=None, episodes=None)
        adv, targets = self.variant(lambda t, r, v: advantages(settings(cfg), t, r, v))(
            traj, jnp.ones((1, T, N)), jnp.full((1, 1, N), 2.0))
        chex.assert_shape(adv, (1, T, N))
        # env 0: r + gamma * 8 at the time-out, and the episode before it bootstraps on it;
        # env 1: rewards 1 and the last value 2, discounted by 0.5.
        np.testing.assert_allclose(adv[0, :, 0], [1 + 0.5 * 5.0, 5.0, 1 + 0.5 * 2.0])
        np.testing.assert_allclose(adv[0, :, 1], [1.75 + 0.25, 1.5 + 0.5, 2.0])
        np.testing.assert_allclose(targets, adv)  # values are 0


def test_select_envs_takes_each_field_on_its_env_axis():
    # per-agent fields [A, T, N, ...]; the image once [T, N, H, W, 3]; the maps [T, N, A, ...]
    from jaxja_envs import Observation

    A, T, N = 2, 3, 4
    arange = jnp.arange(A * T * N).reshape(A, T, N)
    image = jnp.arange(T * N * 2 * 2 * 3).reshape(T, N, 2, 2, 3)
    maps = jnp.arange(T * N * A * 4).reshape(T, N, A, 2, 2)
    obs = Observation(image=image, direction=arange, position=arange[..., None].repeat(2, -1),
                      extra=arange[..., None])
    batch = Batch(carry0=((jnp.arange(A * N).reshape(A, N),),), obs=obs,
                  starts=jnp.arange(T * N).reshape(T, N), actions=arange, log_probs=arange,
                  values=arange, advantages=arange, targets=arange, maps=maps)
    idx = jnp.array([3, 1])
    out = select_envs(batch, idx)
    chex.assert_trees_all_equal(out.carry0[0][0], batch.carry0[0][0][:, idx])
    chex.assert_trees_all_equal(out.starts, batch.starts[:, idx])
    for x in (out.obs.direction, out.obs.extra[..., 0], out.actions, out.targets):
        chex.assert_trees_all_equal(x, arange[:, :, idx])
    chex.assert_trees_all_equal(out.obs.image, image[:, idx])
    chex.assert_trees_all_equal(out.maps, maps[:, idx])


def test_collect_trajectory_shapes_and_step_count():
    learner = make_ppo(preset("tiny", method="ja"))
    cfg, env = learner.config, training_env(learner.env)
    state = jax.jit(learner.init)(jax.random.PRNGKey(0))
    after, traj = jax.jit(lambda s: collect_trajectory(env, learner.agents, 5, s))(state)
    A, N, H = learner.env.num_agents, cfg.num_envs, learner.env.height
    chex.assert_shape([traj.actions, traj.log_probs, traj.values, traj.rewards],
                      (A, 5, N))
    chex.assert_shape(traj.maps, (5, N, A, H, H))
    chex.assert_shape(traj.obs.image, (5, N, H, H, 3))  # once: every agent sees it
    chex.assert_shape(traj.obs.direction, (A, 5, N))
    np.testing.assert_array_equal(np.asarray(traj.obs.image[0]),
                                  np.asarray(state.obs.image[:, 0]))  # agent 0's, at step 0
    chex.assert_shape([traj.starts, traj.done], (5, N))
    assert int(after.env_steps) == 5 * N
    np.testing.assert_allclose(np.asarray(traj.maps).sum((-2, -1)), 1.0, rtol=1e-5)


def test_the_bonus_gradient_makes_attention_joint():
    # The bonus as a reward barely moves the maps within a few updates; descended through each
    # agent's attention (bonus_grad_coef) it pulls them together. Same seed, same env draws.
    import jaxja

    def final_divergence(coef: float) -> float:
        cfg = preset("tiny", env="Meetup", method="ja", total_steps=1024, eval_every=512,
                     bonus_grad_coef=coef)
        _, metrics = jaxja.jit(jaxja.make_train(cfg))(jax.random.PRNGKey(0))
        return float(metrics["divergence"][-1])

    off, on = final_divergence(0.0), final_divergence(1.0)
    assert on < 0.5 * off, (on, off)


def test_the_bonus_gradient_is_a_term_of_ja_only():
    import pytest

    with pytest.raises(ValueError, match="bonus_grad_coef.*method 'ja'"):
        preset("tiny", env="Meetup", method="attention", bonus_grad_coef=0.1).validate()


def test_finished_episodes_sums_the_returns_of_the_episodes_that_ended():
    from jaxja.algos.learner import finished_episodes

    returns = jnp.array([[1.0, 2.0], [10.0, 20.0], [100.0, 200.0]])  # [N, A]
    done = jnp.array([True, False, True])
    total, count = finished_episodes({"episode": {"returns": returns}}, done)
    assert float(total) == 303.0 and int(count) == 2
