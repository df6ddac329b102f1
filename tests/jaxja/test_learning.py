"""Short runs learn: on a 6x6 StagHunt (plants are an individual, dense reward) every PPO
method's policy clearly beats the random policy's return within a minute on 2 cores."""

import jax
import numpy as np
import pytest

from jaxja.algos.evaluation import random_policy_return
from jaxja.algos.hparams import hparams
from jaxja.algos.ppo import make_ppo
from jaxja.config import SMALL_NET, preset
from tests.full_opt import compiled

# One worker runs the three in turn: attention and ja are then one compiled program (their
# settings are traced inputs, as in `jaxja train`), the second loaded from the suite's cache.
pytestmark = pytest.mark.xdist_group("test_learning")


@pytest.mark.slow
@pytest.mark.parametrize("method", ["ippo", "attention", "ja"])
def test_short_run_beats_the_random_policy(method):
    cfg = preset("small", env="StagHunt", method=method, total_steps=65_536, num_envs=32,
                 rollout_len=32, num_minibatches=2, eval_every=16_384, lr=1e-3,
                 env_overrides=(("size", 6),), net=SMALL_NET, eval_episodes=10, ent_coef=0.01)
    learner = make_ppo(cfg)
    random_return = float(jax.jit(random_policy_return, static_argnums=(0, 2))(
        learner.env, jax.random.PRNGKey(7), 64))
    state = jax.jit(learner.init)(jax.random.PRNGKey(0))
    hp = hparams(cfg)
    chunk = compiled(learner.chunk, state, hp)
    returns = []
    for _ in range(cfg.num_chunks):
        state, metrics = chunk(state, hp)
        returns.append(float(metrics["train_return"]))
    assert np.isfinite(returns).all()
    # The last chunk's episodes (stochastic policy) against random actions on the same env.
    assert returns[-1] > 2.0 * random_return and returns[-1] > random_return + 5.0, (
        returns, random_return)
