"""AutoReset and EpisodeStats on scripted Meetup episodes (time-out after 3 steps, or a meeting).

AutoReset's reset state is `env.reset(fold_in(key, 1))[1]` where done (wrappers.py); under vmap
the batch is reset only when some env is done, and envs that are not done are left untouched.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

import jaxja_envs
from jaxja_envs import constants as C
from jaxja_envs.wrappers import StatsState
from tests.jaxja_envs.helpers import jit, room

FWD, LEFT, RIGHT, DONE = C.FORWARD, C.LEFT, C.RIGHT, C.DONE
ENV = jaxja_envs.make("Meetup", size=7, num_agents=2, num_landmarks=2, max_steps=3)
AUTO = jaxja_envs.AutoReset(ENV)
STATS = jaxja_envs.EpisodeStats(jaxja_envs.AutoReset(ENV))



# a0 at (1,3) two cells left of the landmark (3,3); a1 at (3,5) two below it, facing up.
MEET = room(
    "..........",
    "..........",
    "0>..LR....",
    "..........",
    "....1^....")
# Nobody meets: the landmarks are apart and the agents far.
IDLE = room(
    "LR1>......",
    "..........",
    "..........",
    "........LR",
    "......0>..")


@functools.cache
def fn(name):
    return {
        "reset_to": jit(ENV.reset_to),
        "reset": jit(ENV.reset),
        "get_obs": jit(ENV.get_obs),
        "env_step": jit(ENV.step),
        "auto_step": jit(AUTO.step),
        "vauto_step": jit(jax.vmap(AUTO.step)),
        "stats_reset_to": jit(STATS.reset_to),
        "stats_reset": jit(STATS.reset),
        "stats_step": jit(STATS.step),
    }[name]


def equal(a, b):
    return all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b),
                                                    strict=True))


def acts(*a):
    return jnp.array(a, jnp.int32)


def start(layout):
    return fn("reset_to")(jax.random.key(0), *layout)


def stack(*trees):
    return jax.tree.map(lambda *x: jnp.stack(x), *trees)


def index(tree, i):
    return jax.tree.map(lambda x: x[i], tree)


def test_wrapper_forwards_the_env_attributes():
    assert AUTO.num_agents == 2 and AUTO.max_steps == 3 and AUTO.height == 7
    assert STATS.event_names == ("meetings",) and STATS.unwrapped is ENV
    assert AUTO.unwrapped is ENV


def test_auto_reset_on_time_out_returns_the_next_first_observation():
    _, state = start(IDLE)
    for t in range(1, 4):
        key = jax.random.key(t)
        plain = fn("env_step")(key, state, acts(LEFT, DONE))
        obs, state, reward, done, info = fn("auto_step")(key, state, acts(LEFT, DONE))
        np.testing.assert_array_equal(reward, plain[2])
        assert bool(done) == (t == 3) and bool(info["truncated"]) == (t == 3)
        assert not info["terminated"]
        assert equal(info["final_obs"], plain[0])  # the observation the step produced
        if t < 3:
            assert equal(state, plain[1]) and equal(obs, plain[0])
    # Terminal step: a fresh episode, drawn with fold_in(key, 1), and its first observation.
    _, fresh = fn("reset")(jax.random.fold_in(jax.random.key(3), 1))
    assert equal(state, fresh)
    assert int(state.step_count) == 0
    assert equal(obs, fn("get_obs")(state))
    assert not equal(obs.position, info["final_obs"].position)
    np.testing.assert_array_equal(info["final_obs"].position, [[4, 5], [2, 1]])
    # a0 at (4,5) after three left turns: facing down
    np.testing.assert_array_equal(info["final_obs"].image[0, 5, 4], [C.AGENT, 0, 1])
    assert not equal(state.grid, start(IDLE)[1].grid)  # a random layout, not the scripted one


def test_auto_reset_on_a_meeting():
    _, state = start(MEET)
    key = jax.random.key(7)
    obs, state, reward, done, info = fn("auto_step")(key, state, acts(FWD, DONE))
    np.testing.assert_array_equal(reward, [1.0, 0.0])
    assert not done
    key = jax.random.key(8)
    obs, state, reward, done, info = fn("auto_step")(key, state, acts(DONE, FWD))
    np.testing.assert_array_equal(reward, [1.0, 2.0])  # a1 one closer, and both +1
    assert done and info["terminated"] and not info["truncated"]
    assert info["events"]["meetings"] == 1
    final = info["final_obs"]
    np.testing.assert_array_equal(final.position, [[2, 3], [3, 4]])  # the meeting itself
    np.testing.assert_array_equal(final.image[0, 4, 3], [C.AGENT, 1, 3])
    _, fresh = fn("reset")(jax.random.fold_in(key, 1))
    assert equal(state, fresh) and equal(obs, fn("get_obs")(fresh))


def batch_step(layouts, actions, keys):
    """(states, the vmapped AutoReset step, the plain steps of each env stacked)."""
    states = stack(*(start(lay)[1] for lay in layouts))
    plain = [fn("env_step")(keys[e], index(states, e), actions[e]) for e in range(len(layouts))]
    return states, fn("vauto_step")(keys, states, actions), stack(*plain)


def test_vmapped_auto_reset_resets_only_the_done_envs():
    # env 0 meets this step (a0 is already next to the landmark), env 1 does not.
    near = room(
        "..........",
        "..........",
        "..0>LR....",
        "..........",
        "....1^....")
    keys = jax.random.split(jax.random.key(11), 2)
    actions = jnp.array([[DONE, FWD], [LEFT, DONE]], jnp.int32)
    _, (obs, state, reward, done, info), plain = batch_step([near, IDLE], actions, keys)
    np.testing.assert_array_equal(done, [True, False])
    np.testing.assert_array_equal(info["terminated"], [True, False])
    np.testing.assert_array_equal(reward, plain[2])
    np.testing.assert_array_equal(reward[0], [1.0, 2.0])
    assert equal(info["final_obs"], plain[0])
    _, fresh = fn("reset")(jax.random.fold_in(keys[0], 1))
    assert equal(index(state, 0), fresh)
    assert equal(index(obs, 0), fn("get_obs")(fresh))
    assert equal(index(state, 1), index(plain[1], 1))  # untouched
    assert equal(index(obs, 1), index(plain[0], 1))


def test_vmapped_auto_reset_without_done_env_is_the_plain_step():
    keys = jax.random.split(jax.random.key(12), 2)
    actions = jnp.array([[FWD, DONE], [LEFT, DONE]], jnp.int32)
    _, (obs, state, reward, done, info), plain = batch_step([MEET, IDLE], actions, keys)
    assert not done.any()
    assert equal((obs, state, reward, done), plain[:4])


def test_vmapped_auto_reset_with_every_env_timing_out():
    _, state0 = start(IDLE)
    states = stack(state0, state0, state0)
    for t in range(3):
        keys = jax.random.split(jax.random.key(20 + t), 3)
        obs, states, reward, done, info = fn("vauto_step")(
            keys, states, jnp.full((3, 2), DONE, jnp.int32))
    assert done.all() and info["truncated"].all()
    for e in range(3):
        _, fresh = fn("reset")(jax.random.fold_in(keys[e], 1))
        assert equal(index(states, e), fresh)
    assert not equal(index(states, 0).agent_pos, index(states, 1).agent_pos)


def test_episode_stats_of_a_scripted_meeting_then_a_time_out():
    obs, state = fn("stats_reset_to")(jax.random.key(0), *MEET)
    assert isinstance(state, StatsState)
    script = [acts(FWD, DONE), acts(DONE, FWD)]  # +[1, 0], then +[1, 2] and the meeting
    rewards = []
    for t, a in enumerate(script):
        obs, state, reward, done, info = fn("stats_step")(jax.random.key(30 + t), state, a)
        rewards.append(np.asarray(reward))
        ep = info["episode"]
        if t == 0:
            assert not done and int(ep["finished"]) == 0
            np.testing.assert_array_equal(state.returns, [1.0, 0.0])
            assert int(state.length) == 1
            np.testing.assert_array_equal(ep["returns"], [0.0, 0.0])
    assert done
    np.testing.assert_array_equal(ep["returns"], [2.0, 2.0])
    np.testing.assert_array_equal(ep["returns"], np.sum(rewards, 0))
    assert int(ep["length"]) == 2 and int(ep["events"]["meetings"]) == 1
    assert int(ep["finished"]) == 1 and bool(ep["done"])
    # The running sums start over with the next episode.
    np.testing.assert_array_equal(state.returns, [0.0, 0.0])
    assert int(state.length) == 0 and int(state.events["meetings"]) == 0
    assert int(state.env_state.step_count) == 0
    assert equal(obs, ENV.get_obs(state.env_state))
    # The next episode (a random layout): idle until the time-out at 3 steps.
    new_rewards = []
    for t in range(3):
        obs, state, reward, done, info = fn("stats_step")(jax.random.key(40 + t), state,
                                                          acts(DONE, DONE))
        new_rewards.append(np.asarray(reward))
        ep = info["episode"]
        if t < 2:  # still the meeting episode's statistics
            assert not done and int(ep["length"]) == 2 and int(ep["finished"]) == 1
    assert done and info["truncated"]
    np.testing.assert_array_equal(new_rewards, np.zeros((3, 2)))
    np.testing.assert_array_equal(ep["returns"], [0.0, 0.0])
    assert int(ep["length"]) == 3 and int(ep["events"]["meetings"]) == 0
    assert int(ep["finished"]) == 2


def test_episode_stats_under_vmap_in_a_scan():
    """vmap(EpisodeStats(AutoReset)) as a training loop uses it: the carry keeps its types."""
    keys = jax.random.split(jax.random.key(50), 4)
    state = stack(*(fn("stats_reset")(k)[1] for k in keys))

    def body(state, k):
        _, state, reward, done, info = jax.vmap(STATS.step)(
            jax.random.split(k, 4), state, jnp.full((4, 2), DONE, jnp.int32))
        return state, (done, info["episode"]["finished"], reward)

    state, (done, finished, reward) = jit(lambda s: jax.lax.scan(
        body, s, jax.random.split(jax.random.key(60), 7)))(state)
    np.testing.assert_array_equal(done, np.repeat(np.isin(np.arange(7), (2, 5))[:, None], 4, 1))
    np.testing.assert_array_equal(finished[-1], [2, 2, 2, 2])
    np.testing.assert_array_equal(state.last_length, [3, 3, 3, 3])
    np.testing.assert_array_equal(state.length, [1, 1, 1, 1])
    np.testing.assert_array_equal(state.last_returns, np.zeros((4, 2)))
    np.testing.assert_array_equal(state.last_returns, reward[3:6].sum(0))
