"""GAE against a NumPy reference, with terminations, truncations and episode resets."""

import jax.numpy as jnp
import numpy as np

from jaxja.algos.gae import gae


def gae_numpy(rewards, values, next_values, terminated, done, gamma, lam):
    T = len(rewards)
    adv = np.zeros_like(values)
    acc = np.zeros_like(values[0])
    for t in reversed(range(T)):
        for n in range(values.shape[1]):
            boot = 0.0 if terminated[t, n] else gamma * next_values[t, n]
            delta = rewards[t, n] + boot - values[t, n]
            acc[n] = delta + gamma * lam * (0.0 if done[t, n] else 1.0) * acc[n]
        adv[t] = acc
    return adv, adv + values


def test_gae_matches_numpy_with_terminations_and_truncations():
    rng = np.random.default_rng(0)
    T, N = 12, 5
    rewards = rng.normal(size=(T, N)).astype(np.float32)
    values = rng.normal(size=(T, N)).astype(np.float32)
    next_values = rng.normal(size=(T, N)).astype(np.float32)
    terminated = rng.random((T, N)) < 0.15
    truncated = (rng.random((T, N)) < 0.15) & ~terminated
    done = terminated | truncated
    adv, targets = gae(jnp.asarray(rewards), jnp.asarray(values), jnp.asarray(next_values),
                       jnp.asarray(terminated), jnp.asarray(done), 0.97, 0.9)
    ref_adv, ref_targets = gae_numpy(rewards, values, next_values, terminated, done, 0.97, 0.9)
    np.testing.assert_allclose(np.asarray(adv), ref_adv, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(targets), ref_targets, rtol=1e-5, atol=1e-5)


def test_truncation_bootstraps_and_termination_does_not():
    # One step episodes: the advantage is r + gamma * V(next) - V for a time-out, r - V else.
    r, v, nv = jnp.ones((1, 2)), jnp.full((1, 2), 0.5), jnp.full((1, 2), 2.0)
    terminated = jnp.array([[True, False]])
    done = jnp.array([[True, True]])
    adv, _ = gae(r, v, nv, terminated, done, 0.9, 0.95)
    np.testing.assert_allclose(np.asarray(adv), [[1 - 0.5, 1 + 0.9 * 2 - 0.5]], rtol=1e-6)


def test_advantages_do_not_leak_across_episode_boundaries():
    T = 6
    rewards = jnp.zeros((T, 1)).at[4, 0].set(10.0)  # a reward in the second episode only
    done = jnp.zeros((T, 1), bool).at[2, 0].set(True)  # first episode ends at t = 2
    adv, _ = gae(rewards, jnp.zeros((T, 1)), jnp.zeros((T, 1)), done, done, 0.99, 0.95)
    assert np.all(np.asarray(adv[:3]) == 0.0)
    assert np.all(np.asarray(adv[3:5]) > 0.0)
