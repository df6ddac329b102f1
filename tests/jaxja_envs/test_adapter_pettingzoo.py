"""PettingZoo: every paper environment and variant passes PettingZoo's own parallel API and seed
tests, with every warning an error, and its observations lie in the declared spaces.

Each configuration's reset and step are compiled once (the adapters share them, the seed
test's two envs included), with the cheaper compile options of helpers.FAST.
"""

import warnings

import numpy as np
import pytest

pettingzoo = pytest.importorskip("pettingzoo")
with warnings.catch_warnings():  # pettingzoo.test imports its deprecated classic envs
    warnings.simplefilter("ignore", DeprecationWarning)
    from pettingzoo.test import parallel_api_test, parallel_seed_test

import jaxja_envs  # noqa: E402
from jaxja_envs.adapters.pettingzoo import PettingZooEnv  # noqa: E402
from tests.jaxja_envs.helpers import FAST  # noqa: E402

PAPER = [n for n in jaxja_envs.registered() if not n.startswith("MultiGrid-")]


def _env(name, **kw):
    return PettingZooEnv(jaxja_envs.make(name), name=name, compiler_options=FAST, **kw)


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("name", PAPER)
def test_parallel_api_and_seed(name):
    env = _env(name)
    parallel_api_test(env, num_cycles=1000)
    parallel_seed_test(lambda: _env(name))

    # Observations along a random episode lie in the per-agent spaces (Gymnasium's) and,
    # stacked over agents, in the env's own observation_space().
    full = env.env.observation_space()
    obs, _ = env.reset(seed=3)
    for a in env.possible_agents:
        env.action_space(a).seed(3)
    steps = 0
    while True:
        assert all(env.observation_space(a).contains(obs[a]) for a in obs), name
        stacked = {k: np.stack([obs[a][k] for a in env.possible_agents]) for k in full.spaces}
        assert bool(full.contains(stacked)), name
        if not env.agents:
            break
        obs, rewards, term, trunc, infos = env.step(
            {a: env.action_space(a).sample() for a in env.agents})
        steps += 1
        assert set(rewards) == set(infos) == set(env.possible_agents)
        assert all(isinstance(r, float) for r in rewards.values())
    assert steps <= env.env.max_steps


def test_entry_point_render_and_state():
    env = jaxja_envs.pettingzoo_env("StagHunt", render_mode="rgb_array", size=6)
    assert isinstance(env, pettingzoo.ParallelEnv)
    assert env.possible_agents == ["agent_0", "agent_1"]
    assert env.metadata["name"] == "jaxja/StagHunt"
    obs, infos = env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (6 * 32, 6 * 32, 3) and frame.dtype == np.uint8
    assert env.state().shape == (6, 6, 3)
    assert env.state_space.contains(env.state())
    np.testing.assert_array_equal(env.state(), obs["agent_0"]["image"])
    env.step({a: 2 for a in env.agents})
    assert not np.array_equal(env.render(), np.zeros_like(frame))


def test_bad_use_is_refused():
    env = _env("StagHunt")
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"agent_0": 0, "agent_1": 0})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="agent_1"):
        env.step({"agent_0": 0})
    with pytest.raises(ValueError, match="0..6"):
        env.step({"agent_0": 0, "agent_1": 7})
    with pytest.raises(ValueError, match="render_mode"):
        _env("StagHunt", render_mode="human")
