"""JaxMARL: the adapter meets JaxMARL's base-API expectations (its
tests/test_envs_implement_base_api.py and tests/test_jaxmarl_api.py, restated here because the
jaxmarl wheel does not ship its tests), auto-resets as JaxMARL's MultiAgentEnv.step does, is
pure under jit and vmap, and runs under JaxMARL's LogWrapper the way its IPPO baseline
batches agents. Without jaxmarl the same interface stands on jaxja's spaces."""

import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxja_envs
from jaxja_envs.adapters import jaxmarl as adapter

jaxmarl = pytest.importorskip("jaxmarl")
from jaxmarl.environments import MultiAgentEnv  # noqa: E402
from jaxmarl.environments.spaces import Space  # noqa: E402

SMALL = {"StagHunt": {}, "TaskList": {"size": 6}}  # an extra-free and an extra-carrying env


@pytest.fixture(scope="module", params=[("StagHunt", "flat"), ("TaskList", "dict")],
                ids=["StagHunt-flat", "TaskList-dict"])
def env(request):
    name, obs = request.param
    return jaxja_envs.jaxmarl_env(name, obs=obs, **SMALL[name])


def _actions(env, key):
    keys = jax.random.split(key, env.num_agents)
    return {a: env.action_space(a).sample(keys[i]) for i, a in enumerate(env.agents)}


def test_base_api(env):
    """JaxMARL's test_envs_implement_base_api: inherits MultiAgentEnv, spaces are JaxMARL
    Spaces reachable both ways, reset's and step's observations lie in them, step returns a
    5-tuple of dicts with dones["__all__"]."""
    assert isinstance(env, MultiAgentEnv)
    assert env.agents == [f"agent_{i}" for i in range(env.num_agents)]
    for agent in env.agents:
        assert env.observation_spaces[agent] == env.observation_space(agent)
        assert isinstance(env.observation_spaces[agent], Space)
        assert env.action_spaces[agent] == env.action_space(agent)
        assert isinstance(env.action_spaces[agent], Space)
        assert env.action_space(agent).n == 7
    rng = jax.random.PRNGKey(0)
    obs, state = env.reset(rng)
    for agent in env.agents:
        assert bool(env.observation_space(agent).contains(obs[agent])), agent
    result = env.step(jax.random.PRNGKey(1), state, _actions(env, jax.random.PRNGKey(2)))
    assert isinstance(result, tuple) and len(result) == 5
    obs, state, rewards, dones, infos = result
    for agent in env.agents:
        assert bool(env.observation_space(agent).contains(obs[agent])), agent
    assert isinstance(rewards, dict) and set(rewards) == set(env.agents)
    assert isinstance(dones, dict) and "__all__" in dones
    assert isinstance(infos, dict)
    assert set(env.get_avail_actions(state)) == set(env.agents)


def test_auto_reset_to_specific_state(env):
    """JaxMARL's test_jaxmarl_api: a normal step keeps going; on the terminal step (here the
    time-out) the state returned is `reset_state`; without one, a fresh episode."""
    rng = jax.random.PRNGKey(0)
    _, state1 = env.reset(jax.random.PRNGKey(1))
    _, state2 = env.reset(jax.random.PRNGKey(2))
    acts = _actions(env, rng)
    _, nxt, _, dones, _ = env.step(rng, state1, acts, reset_state=state2)
    assert not bool(dones["__all__"])
    assert int(nxt.step_count) == 1
    last = state1._replace(step_count=jnp.int32(env.max_steps - 1))
    obs, nxt, rewards, dones, infos = env.step(rng, last, acts, reset_state=state2)
    assert bool(dones["__all__"]) and all(bool(dones[a]) for a in env.agents)
    jax.tree.map(np.testing.assert_array_equal, nxt, state2)
    for a, b in zip(jax.tree.leaves(obs), jax.tree.leaves(env.get_obs(state2)), strict=True):
        np.testing.assert_array_equal(a, b)
    assert bool(infos["truncated"].all()) and not bool(infos["terminated"].any())
    # No reset_state: the next episode starts (step 0) and its first observation is returned.
    obs, nxt, _, dones, _ = env.step(rng, last, acts)
    assert bool(dones["__all__"]) and int(nxt.step_count) == 0
    for a, b in zip(jax.tree.leaves(obs), jax.tree.leaves(env.get_obs(nxt)), strict=True):
        np.testing.assert_array_equal(a, b)
    # step_env does not reset: the time-out state itself.
    _, ended, _, dones, _ = env.step_env(rng, last, acts)
    assert bool(dones["__all__"]) and int(ended.step_count) == env.max_steps


def test_pure_under_jit_and_vmap():
    env = jaxja_envs.jaxmarl_env("StagHunt")
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    obs, state = jax.vmap(env.reset)(keys)
    acts = jax.vmap(lambda k: _actions(env, k))(keys)
    batched = jax.jit(jax.vmap(env.step))(keys, state, acts)
    for i in range(2):  # each env of the batch as one unbatched step
        one = env.step(keys[i], jax.tree.map(lambda x, i=i: x[i], state),
                       jax.tree.map(lambda x, i=i: x[i], acts))
        for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(batched), strict=True):
            np.testing.assert_array_equal(a, b[i])


def test_log_wrapper_and_ippo_batching():
    """JaxMARL's LogWrapper over the adapter in a jitted, vmapped rollout, agents batched as
    JaxMARL's IPPO does (stack over env.agents, one row per actor, info reshaped per actor)."""
    from jaxmarl.wrappers.baselines import LogWrapper

    env = LogWrapper(jaxja_envs.jaxmarl_env("StagHunt", max_steps=20))
    num_envs, steps = 4, 45
    num_actors = env.num_agents * num_envs
    dim = env.observation_space(env.agents[0]).shape[0]

    def batchify(x):
        return jnp.stack([x[a] for a in env.agents]).reshape((num_actors, -1))

    def unbatchify(x):
        x = x.reshape((env.num_agents, num_envs))
        return {a: x[i] for i, a in enumerate(env.agents)}

    @jax.jit
    def run(key):
        obs, state = jax.vmap(env.reset)(jax.random.split(key, num_envs))

        def body(carry, k):
            obs, state = carry
            k_act, k_step = jax.random.split(k)
            assert batchify(obs).shape == (num_actors, dim)  # what IPPO's network takes
            actions = jax.random.randint(k_act, (num_actors,), 0, 7)
            obs, state, reward, done, info = jax.vmap(env.step)(
                jax.random.split(k_step, num_envs), state, unbatchify(actions))
            info = jax.tree.map(lambda v: v.reshape((num_actors,)), info)
            return (obs, state), (batchify(reward), info["returned_episode"])

        _, (rewards, returned) = jax.lax.scan(body, (obs, state), jax.random.split(key, steps))
        return rewards, returned

    rewards, returned = run(jax.random.PRNGKey(0))
    assert rewards.shape == (steps, num_actors, 1) and dim == 8 * 8 * 3 + 3
    assert int(returned.sum()) == 2 * num_actors  # every env timed out at steps 20 and 40


def test_interface_without_jaxmarl():
    code = (
        "import sys; sys.modules['jaxmarl'] = None\n"
        "import jax, jaxja_envs\n"
        "from jaxja_envs import spaces\n"
        "from jaxja_envs.adapters import jaxmarl as m\n"
        "assert not m.HAVE_JAXMARL\n"
        "env = jaxja_envs.jaxmarl_env('StagHunt', size=6)\n"
        "assert isinstance(env.observation_space('agent_0'), spaces.Box)\n"
        "obs, st = env.reset(jax.random.PRNGKey(0))\n"
        "acts = {a: env.action_space(a).sample(jax.random.PRNGKey(1)) for a in env.agents}\n"
        "obs, st, r, d, i = env.step(jax.random.PRNGKey(2), st, acts)\n"
        "assert bool(env.observation_space('agent_1').contains(obs['agent_1']))\n"
        "assert '__all__' in d\n"
        "print('ok')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip().endswith("ok")


def test_bad_obs_mode():
    with pytest.raises(ValueError, match="obs='pixels'"):
        jaxja_envs.jaxmarl_env("StagHunt", obs="pixels")
    assert adapter.OBS_MODES == ("flat", "dict")


def test_flat_observation_layout():
    """Flat: agent i's image codes (row-major), direction, position (x, y), extra."""
    env = jaxja_envs.jaxmarl_env("TaskList", size=6)
    obs, state = env.reset(jax.random.PRNGKey(4))
    full = env.env.get_obs(state)
    for i, a in enumerate(env.agents):
        want = np.concatenate([np.asarray(full.image[i]).ravel(), [full.direction[i]],
                               np.asarray(full.position[i]), np.asarray(full.extra[i])])
        np.testing.assert_array_equal(obs[a], want.astype(np.float32))
