"""A short run that needs the image: one agent on Meetup-SingleTarget 8x8 must find the landmark,
which is placed at random, so where it is can only be seen in the image.

The trained greedy policy must (1) meet in almost every episode, (2) much faster than the
random policy and than the best forward-biased random walk (an image-blind policy; measured in
the test), and (3) lose that speed when the landmark is erased from its image, which a policy
ignoring the image could not. About a minute on 2 cores.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxja.algos.evaluation import make_evaluate
from jaxja.algos.ppo import make_ppo
from jaxja.config import SMALL_NET, preset
from jaxja_envs import constants as C
from tests.full_opt import compiled

SEEING = dataclasses.replace(SMALL_NET, image_encoding="onehot", own_cell_channel=True,
                             relative_coords=True, position_scale="grid")


class EraseLandmarks:
    """The env as seen by a policy that cannot see the landmark: landmark cells shown empty."""

    def __init__(self, env):
        self.env = env
        self.num_agents, self.max_steps = env.num_agents, env.max_steps
        self.event_names = env.event_names

    def _hide(self, obs):
        img = obs.image
        is_landmark = (img[..., 0] == C.DOOR)[..., None]
        return obs._replace(image=jnp.where(is_landmark, jnp.asarray(C.EMPTY_CELL), img))

    def reset(self, key):
        obs, state = self.env.reset(key)
        return self._hide(obs), state

    def step(self, key, state, actions):
        obs, state, reward, done, info = self.env.step(key, state, actions)
        return self._hide(obs), state, reward, done, info


def blind_walk_length(env, key, forward, episodes):
    """Mean episode length of a walk drawing forward / left / right with fixed probabilities."""
    logits = jnp.log(jnp.array([(1 - forward) / 2, (1 - forward) / 2, forward]))
    _, state = jax.vmap(env.reset)(jax.random.split(key, episodes))

    def step(c, k):
        state, alive, length = c
        ka, ks = jax.random.split(k)
        a = jax.random.categorical(ka, logits, shape=(episodes, 1)).astype(jnp.int32)
        _, state, _, done, _ = jax.vmap(env.step)(jax.random.split(ks, episodes), state, a)
        return (state, alive & ~done, length + alive), None

    init = (state, jnp.ones((episodes,), bool), jnp.zeros((episodes,)))
    (_, _, length), _ = jax.lax.scan(step, init, jax.random.split(key, env.max_steps))
    return float(length.mean())


def train_and_measure(seed: int = 0) -> dict:
    cfg = preset("small", env="Meetup-SingleTarget", method="ippo", net=SEEING,
                 env_overrides={"size": 8, "num_agents": 1}, total_steps=98_304,
                 num_envs=32, rollout_len=32, num_minibatches=4, ent_coef=0.003,
                 eval_every=24_576, eval_episodes=64)
    learner = make_ppo(cfg)
    env = learner.env
    blind = min(blind_walk_length(env, jax.random.PRNGKey(5), f, 256) for f in (0.5, 0.7, 0.8))
    uniform = blind_walk_length(env, jax.random.PRNGKey(6), 1 / 3, 256)
    state = jax.jit(learner.init)(jax.random.PRNGKey(seed))
    chunk = compiled(learner.chunk, state)
    for _ in range(cfg.num_chunks):
        state, metrics = chunk(state)
    meetings, length = float(metrics["eval_meetings"]), float(metrics["eval_length"])
    hidden = jax.jit(make_evaluate(EraseLandmarks(env), learner.agents, 64, stochastic=False))(
        state.params, jax.random.PRNGKey(1))
    hidden_length = float(hidden["eval_length"])
    return dict(meetings=meetings, length=length, blind=blind, uniform=uniform,
                hidden_length=hidden_length, loss=float(metrics["loss"]))


@pytest.mark.slow
def test_single_agent_learns_to_find_the_landmark_it_can_only_see():
    info = train_and_measure(0)
    meetings, length, blind = info["meetings"], info["length"], info["blind"]
    assert meetings >= 0.9, info
    assert length < 0.5 * blind and length < 0.25 * info["uniform"], info
    assert info["hidden_length"] > 2 * length, info
    assert np.isfinite(info["loss"])
