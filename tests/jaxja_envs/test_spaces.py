"""Spaces: every env's observation_space() and action_space() describe exactly what reset and
step return and take (shapes, dtypes, true bounds); sampled values are accepted.

Values along random rollouts: one compiled rollout (AutoReset, 4 envs x 24 steps, containment
computed inside the program) per distinct configuration, the one test_registry.py checks the
contract on (`helpers.random_rollout`). The default pass compiles one per
class and per variant with code of its own; every other registered configuration runs under
the `slow` marker. The paper's names are also checked along whole episodes through the
PettingZoo adapter (test_adapter_pettingzoo.py).
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxja_envs
from jaxja_envs import constants as C
from jaxja_envs import spaces
from tests.jaxja_envs.helpers import FAST, ROLLOUT_BATCH, random_rollout, room

NAMES = jaxja_envs.registered()
CONFIGS = list(dict.fromkeys(jaxja_envs.make(n) for n in NAMES))  # distinct, in name order
DEFAULT = [jaxja_envs.make(n) for n in (
    "Empty", "Meetup", "ColorGather-RandomCoins", "ColorGather-RandomColors", "StagHunt-Moving",
    "TaskList-Experts")]


# ----- the space objects ---------------------------------------------------------------------
def test_box_checks_shape_dtype_and_bounds():
    box = spaces.Box(0, np.array([3, 5]), (4, 2), jnp.int32)
    assert bool(box.contains(jnp.zeros((4, 2), jnp.int32)))
    assert bool(box.contains(np.array([[3, 5]] * 4, np.int32)))
    assert not bool(box.contains(jnp.array([[4, 0]] * 4, jnp.int32)))  # x above its bound
    assert not bool(box.contains(jnp.array([[0, -1]] * 4, jnp.int32)))
    assert not bool(box.contains(jnp.zeros((4, 2), jnp.float32)))  # dtype
    assert not bool(box.contains(jnp.zeros((3, 2), jnp.int32)))  # shape
    one = box.agent_space()
    assert one.shape == (2,) and one.high.tolist() == [3, 5]
    with pytest.raises(ValueError, match="low > high"):
        spaces.Box(1, 0, (2,))


def test_discrete_and_dict():
    d = spaces.Discrete(7, (3,))
    assert bool(d.contains(jnp.array([0, 6, 3], jnp.int32)))
    assert not bool(d.contains(jnp.array([0, 7, 3], jnp.int32)))
    assert d.agent_space().shape == ()
    space = spaces.Dict({"a": d, "b": spaces.Box(-1.0, 1.0, (2,))})
    x = space.sample(jax.random.key(0))
    assert bool(space.contains(x))
    assert not bool(space.contains({"a": x["a"]}))  # a field missing
    assert not bool(space.contains({**x, "b": jnp.array([2.0, 0.0])}))


def test_samples_are_accepted_and_contains_jits():
    space = jaxja_envs.make("TaskList").observation_space()
    keys = jax.random.split(jax.random.key(3), 64)
    samples = jax.jit(jax.vmap(space.sample), compiler_options=FAST)(keys)
    assert bool(jax.jit(jax.vmap(space.contains), compiler_options=FAST)(samples).all())
    bad = {**jax.tree.map(lambda x: x[0], samples), "direction": jnp.full((2,), 4, jnp.int32)}
    assert not bool(jax.jit(space.contains)(bad))


@pytest.mark.parametrize("name", NAMES)
def test_spaces_match_reset_and_step(name):
    """Shapes and dtypes of the space are those of reset's and step's outputs (traced, not
    compiled), the actions int32[A] in 0..6, and samples of both spaces are accepted."""
    env = jaxja_envs.make(name)
    obs_space, act_space = env.observation_space(), env.action_space()
    key = jax.random.key(0)
    obs, state = jax.eval_shape(env.reset, key)
    obs2 = jax.eval_shape(env.step, key, state, jnp.zeros((env.num_agents,), jnp.int32))[0]
    for o in (obs, obs2):
        for field, space in obs_space.spaces.items():
            got = getattr(o, field)
            assert (got.shape, got.dtype) == (space.shape, space.dtype), (name, field)
    assert isinstance(act_space, spaces.Discrete)
    assert (act_space.n, act_space.shape, act_space.dtype) == (7, (env.num_agents,), np.int32)

    @functools.partial(jax.jit, compiler_options=FAST)
    def samples_accepted(key):
        k1, k2 = jax.random.split(key)
        return (obs_space.contains(obs_space.sample(k1)),
                act_space.contains(act_space.sample(k2)))

    assert all(bool(ok) for ok in samples_accepted(jax.random.key(1)))


def test_bounds_are_the_true_ones():
    env = jaxja_envs.make("TaskList")
    image, extra = env.observation_space()["image"], env.observation_space()["extra"]
    assert image.low.min() == 0 and image.high[0, 0, 0].tolist() == [10, 5, 3]
    assert extra.high[0].tolist() == [1] * 7 + [C.BOX, 5, 0]
    many = jaxja_envs.make("Empty", size=6, num_agents=8).observation_space()
    assert many["image"].high[0, 0, 0].tolist() == [10, 7, 3]  # agent 7 is drawn in colour 7
    pos = jaxja_envs.make("StagHunt").observation_space()["position"]
    assert pos.high[0].tolist() == [7, 7]


def test_carried_box_lies_in_the_tasklist_bounds():
    """The largest carried code an agent can hold (a box) sits on the extra's upper bound."""
    env = jaxja_envs.make("TaskList", size=5, num_agents=1)
    grid, pos, dirs = room("0>BG  ", "      ", "      ")
    obs, state = env.reset_to(jax.random.key(0), grid, pos, dirs)
    obs, state, *_ = env.step_in_order(jax.random.key(1), state, jnp.array([C.PICKUP]),
                                       jnp.array([0]))
    assert obs.extra[0, -3:].tolist() == [C.BOX, C.GREEN, 0]
    assert bool(env.observation_space().contains(obs))


# ----- values along random rollouts -------------------------------------------------------------
def _names(env):
    return "/".join(n for n in NAMES if jaxja_envs.make(n) == env)[:60]


@pytest.mark.parametrize(
    "env", [pytest.param(e, marks=() if e in DEFAULT else pytest.mark.slow, id=_names(e))
            for e in CONFIGS])
def test_random_rollouts_lie_in_the_spaces(env):
    *_, ok = random_rollout(env)(jax.random.split(jax.random.key(7), ROLLOUT_BATCH))
    ok = np.asarray(ok)
    assert ok.tolist() == [True, True, True], "observations, final observations, actions"


@pytest.mark.parametrize("name", jaxja_envs.registered())
def test_action_space_contains_every_integer_dtype(name):
    # regression: contains refused NumPy's default int64 actions, which step takes
    env = jaxja_envs.make(name)
    space = env.action_space()
    for dtype in (np.int64, np.int32, np.int16, np.uint8, np.uint64):
        assert bool(space.contains(np.full((env.num_agents,), 2, dtype))), (name, dtype)
    assert bool(space.contains(jnp.full((env.num_agents,), 6, jnp.int32)))
    assert not bool(space.contains(np.full((env.num_agents,), 7, np.int64)))  # out of range
    assert not bool(space.contains(np.full((env.num_agents,), -1, np.int64)))
    assert not bool(space.contains(np.full((env.num_agents,), 2.0)))  # floats are not actions
    assert not bool(space.contains(np.full((env.num_agents + 1,), 2, np.int64)))  # shape


@pytest.mark.parametrize("name", ["Meetup", "ColorGather", "StagHunt", "TaskList", "Empty"])
def test_step_takes_the_int64_actions_the_space_contains(name):
    env = jaxja_envs.make(name, size=6)
    _, state = env.reset(jax.random.key(0))
    actions = np.full((env.num_agents,), 2, np.int64)
    assert bool(env.action_space().contains(actions))
    step = jax.jit(env.step)
    _, after, _, _, _ = step(jax.random.key(1), state, actions)
    _, same, _, _, _ = step(jax.random.key(1), state, actions.astype(np.int32))
    np.testing.assert_array_equal(after.agent_pos, same.agent_pos)
