"""The registry: every name builds, compiles and keeps the env contract; bad input is refused.

Names that resolve to the same configuration (an original id that equals a paper name, ...)
share one compiled program: the random rollout of `helpers.random_rollout` (reset and
vmapped AutoReset steps), which test_spaces.py checks the bounds on, compiled once and called
with several keys. A compile costs 2-3 s on the shared 2-core machine, so the default pass
compiles one configuration per class and per variant with code of its own (`COMPILED`, 9 of
40) and traces the others with `jax.eval_shape` (shapes and dtypes of the same program); all
40 are compiled and run under the `slow` marker (`-m "not slow"` skips them).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxja_envs
from jaxja_envs import constants as C
from tests.jaxja_envs.helpers import ROLLOUT_BATCH, ROLLOUT_STEPS, random_rollout

NAMES = jaxja_envs.registered()
BATCH, STEPS = ROLLOUT_BATCH, ROLLOUT_STEPS


def _groups():
    groups: dict = {}
    for name in NAMES:
        groups.setdefault(jaxja_envs.make(name), []).append(name)
    return groups


GROUPS = _groups()
PAPER = [e for e, names in GROUPS.items() if not all(n.startswith("MultiGrid-") for n in names)]
ORIGINAL_ONLY = [e for e in GROUPS if e not in PAPER]
# Compiled in the default pass: each class and each variant with code of its own (layout draws,
# moving stags, three agents); the other paper variants differ from these in counts only and
# their layouts are compiled and checked in test_<env>.py.
COMPILED = [jaxja_envs.make(n) for n in (
    "Empty", "Meetup", "ColorGather", "ColorGather-RandomCoins", "ColorGather-RandomColors",
    "StagHunt", "StagHunt-Moving", "TaskList", "TaskList-Experts")]
TRACED = [e for e in GROUPS if e not in COMPILED]


def rollout(env):
    """jit(keys[B] -> (first obs, trajectory)): the shared random rollout."""
    run = random_rollout(env)
    return lambda keys: run(keys)[:2]


def check_obs_shapes(env, obs, lead):
    A, H, W, k = env.num_agents, env.height, env.width, env.extra_dim
    for field, shape, dtype in [("image", (A, H, W, 3), jnp.uint8),
                                ("direction", (A,), jnp.int32),
                                ("position", (A, 2), jnp.int32),
                                ("extra", (A, k), jnp.float32)]:
        x = getattr(obs, field)
        assert x.shape == lead + shape, field
        assert x.dtype == dtype, field


def check_traj_shapes(env, obs0, traj):
    check_obs_shapes(env, obs0, (BATCH,))
    check_obs_shapes(env, traj["obs"], (STEPS, BATCH))
    check_obs_shapes(env, traj["final_obs"], (STEPS, BATCH))
    assert traj["reward"].shape == (STEPS, BATCH, env.num_agents)
    assert traj["reward"].dtype == jnp.float32
    for flag in ("done", "terminated", "truncated"):
        assert traj[flag].shape == (STEPS, BATCH) and traj[flag].dtype == jnp.bool_, flag
    assert set(traj["events"]) == set(env.event_names)
    for v in traj["events"].values():
        assert v.shape == (STEPS, BATCH) and v.dtype == jnp.int32
    # Unbatched, traced only.
    obs, state = jax.eval_shape(env.reset, jax.random.key(0))
    check_obs_shapes(env, obs, ())
    out = jax.eval_shape(env.step, jax.random.key(0), state,
                         jnp.zeros((env.num_agents,), jnp.int32))
    check_obs_shapes(env, out[0], ())
    assert out[2].shape == (env.num_agents,) and out[2].dtype == jnp.float32
    assert out[3].shape == () and out[3].dtype == jnp.bool_
    assert out[4]["terminated"].dtype == out[4]["truncated"].dtype == jnp.bool_
    assert out[4]["terminated"].shape == out[4]["truncated"].shape == ()


def check_obs_values(env, obs):
    A, H, W = env.num_agents, env.height, env.width
    image = np.asarray(obs.image).reshape((-1, A, H, W, 3))
    pos = np.asarray(obs.position).reshape((-1, A, 2))
    dirs = np.asarray(obs.direction).reshape((-1, A))
    assert (image[..., 0] < C.NUM_TYPES).all() and (image[..., 1] < C.NUM_COLORS).all()
    assert (image == image[:, :1]).all()  # fully observed: the same image for every agent
    assert ((dirs >= 0) & (dirs < 4)).all()
    assert ((pos >= 1) & (pos[..., 0:1] < W - 1) & (pos[..., 1:2] < H - 1)).all()
    for e in range(image.shape[0]):
        drawn = image[e, 0][pos[e, :, 1], pos[e, :, 0]]
        np.testing.assert_array_equal(drawn, np.stack([np.full(A, C.AGENT), np.arange(A),
                                                       dirs[e]], -1))


def config_id(env):
    return GROUPS[env][0]


@pytest.mark.parametrize("env", [
    *COMPILED, *(pytest.param(e, marks=pytest.mark.slow) for e in TRACED)], ids=config_id)
def test_configuration_compiles_runs_and_keeps_the_contract(env):
    assert env.height == env.width == env.size and env.num_actions == C.NUM_ACTIONS
    keys = jax.random.split(jax.random.key(len(GROUPS[env])), BATCH)
    obs0, traj = rollout(env)(keys)
    check_traj_shapes(env, obs0, traj)
    check_obs_values(env, obs0)
    check_obs_values(env, traj["obs"])
    check_obs_values(env, traj["final_obs"])
    assert np.isfinite(traj["reward"]).all()
    np.testing.assert_array_equal(traj["done"], traj["terminated"] | traj["truncated"])
    assert not (traj["terminated"] & traj["truncated"]).any()
    # Determinism: the same keys give the same trajectory, other keys another one.
    again = rollout(env)(keys)
    jax.tree.map(np.testing.assert_array_equal, (obs0, traj), again)
    other = rollout(env)(jax.random.split(jax.random.key(999), BATCH))
    assert any(not np.array_equal(a, b) for a, b in zip(
        jax.tree.leaves((obs0.position, traj["obs"].position, traj["obs"].image)),
        jax.tree.leaves((other[0].position, other[1]["obs"].position,
                         other[1]["obs"].image)), strict=True))
    # The envs of one batch differ from one another.
    pos = np.asarray(traj["obs"].position)
    assert not (np.array_equal(pos[:, 0], pos[:, 1]) and np.array_equal(pos[:, 1], pos[:, 2]))


@pytest.mark.parametrize("env", TRACED, ids=config_id)
def test_configuration_traces_with_the_contract(env):
    obs0, traj, _ = jax.eval_shape(random_rollout(env),
                                   jax.random.split(jax.random.key(0), BATCH))
    check_traj_shapes(env, obs0, traj)


def test_every_name_builds_and_is_compiled_above():
    assert len(NAMES) == len(set(NAMES))
    covered = [n for names in GROUPS.values() for n in names]
    assert sorted(covered) == sorted(NAMES)
    assert len(PAPER) + len(ORIGINAL_ONLY) == len(GROUPS) == len(COMPILED) + len(TRACED)
    assert set(COMPILED) <= set(PAPER)
    for name in NAMES:
        env = jaxja_envs.make(name)
        assert env in GROUPS and isinstance(env, jaxja_envs.MultiGridEnv)
        assert dataclasses.replace(env) == env
    for name in NAMES:
        if not name.startswith("MultiGrid-"):
            assert jaxja_envs.make(name) in PAPER


@pytest.mark.parametrize("name,cls,settings", [
    ("MultiGrid-Meetup-Empty-6x6-v0", jaxja_envs.Meetup,
     dict(size=6, num_agents=3, num_landmarks=3, num_clutter=0, max_steps=250)),
    ("MultiGrid-Meetup-Random-10x10-v0", jaxja_envs.Meetup,
     dict(size=10, num_agents=3, num_landmarks=3, num_clutter=10)),
    ("MultiGrid-Meetup-SingleTarget-6x6-Minigrid-v0", jaxja_envs.Meetup,
     dict(size=6, num_agents=1, num_landmarks=1)),
    ("MultiGrid-StagHunt-NoStag-8x8-v0", jaxja_envs.StagHunt,
     dict(size=8, num_agents=2, num_stags=0, num_plants=4, num_clutter=0, penalty=1.0)),
    ("MultiGrid-StagHunt-v0", jaxja_envs.StagHunt, dict(size=15, num_stags=2, num_plants=2)),
    ("MultiGrid-Gather-Empty-6x6-v0", jaxja_envs.ColorGather,
     dict(size=6, num_agents=3, num_coins=3, num_colors=1)),
    ("MultiGrid-Color-Gather-Empty-12x12-v0", jaxja_envs.ColorGather,
     dict(size=12, num_agents=3, num_coins=9, num_colors=3, num_clutter=0)),
    ("MultiGrid-Color-Gather-RandomCountsColorGatherEnv12x12-12x12-v0", jaxja_envs.ColorGather,
     dict(size=12, num_coins=9, num_colors=3, random_colors=True)),
    ("MultiGrid-TaskList-8x8-v0", jaxja_envs.TaskList,
     dict(size=8, num_agents=2, reward_shaping=1.0, mistake_penalty=0.0)),
    ("MultiGrid-TaskList-Sparse-8x8-v0", jaxja_envs.TaskList,
     dict(num_agents=2, reward_shaping=0.0)),
    ("MultiGrid-TaskList-8x8-Minigrid-v0", jaxja_envs.TaskList, dict(num_agents=1)),
])
def test_original_aliases_have_the_original_settings(name, cls, settings):
    env = jaxja_envs.make(name)
    assert type(env) is cls
    for key, value in settings.items():
        assert getattr(env, key) == value, key


@pytest.mark.parametrize("paper,original", [
    ("Meetup", "MultiGrid-Meetup-Empty-12x12-v0"),
    ("Meetup-Cluttered", "MultiGrid-Meetup-Random-12x12-v0"),
    ("Meetup-SingleTarget", "MultiGrid-Meetup-Single-12x12-v0"),
    ("Meetup-MultiTarget", "MultiGrid-Meetup-Multi-12x12-v0"),
    ("ColorGather", "MultiGrid-Color-Gather-Empty-12x12-v0"),
    ("StagHunt", "MultiGrid-StagHunt-Empty-8x8-v0"),
    ("StagHunt-NoStag", "MultiGrid-StagHunt-NoStag-8x8-v0"),
    ("StagHunt-AllStags", "MultiGrid-StagHunt-AllStag-8x8-v0"),
    ("TaskList", "MultiGrid-TaskList-8x8-v0"),
    ("TaskList-Sparse", "MultiGrid-TaskList-Sparse-8x8-v0"),
])
def test_paper_names_equal_the_original_ids_they_stand_for(paper, original):
    assert jaxja_envs.make(paper) == jaxja_envs.make(original)


def test_paper_variant_settings():
    assert jaxja_envs.make("TaskList-Experts").num_agents == 3
    assert jaxja_envs.make("StagHunt-Moving").stag_moves
    assert jaxja_envs.make("ColorGather-RandomCoins").coins_per_color_range == (1, 4)
    assert jaxja_envs.make("ColorGather-RandomColors").num_colors_range == (2, 4)
    assert jaxja_envs.make("StagHunt-Cluttered").num_clutter == 4
    assert jaxja_envs.make("ColorGather-Cluttered").num_clutter == 10


def test_overrides_apply_and_keep_the_rest():
    env = jaxja_envs.make("MultiGrid-Meetup-Random-8x8-v0", max_steps=7, num_clutter=2)
    assert (env.size, env.num_agents, env.num_landmarks, env.num_clutter, env.max_steps) == (
        8, 3, 3, 2, 7)
    assert jaxja_envs.make("StagHunt", penalty=1).penalty == 1  # an int for a float is fine


# ----- bad input ----------------------------------------------------------------------------
def test_unknown_name_lists_close_matches():
    with pytest.raises(ValueError, match="Meetpu") as err:
        jaxja_envs.make("Meetpu")
    assert "Did you mean" in str(err.value) and "Meetup" in str(err.value)
    with pytest.raises(ValueError, match="StagHunt"):
        jaxja_envs.make("staghunt")
    with pytest.raises(ValueError, match="registered"):
        jaxja_envs.make("Zzzzzzzzzzzz")


def test_unknown_override_names_the_allowed_settings():
    with pytest.raises(TypeError, match="landmarks") as err:
        jaxja_envs.make("Meetup", num_landmark=3)
    for field in ("num_landmarks", "num_clutter", "size", "num_agents", "max_steps"):
        assert field in str(err.value)
    with pytest.raises(TypeError, match="stag_moves"):
        jaxja_envs.make("StagHunt", moving=True)


@pytest.mark.parametrize("name,overrides,field", [
    ("Meetup", dict(size=2), "size"),
    ("Meetup", dict(size=65), "size"),
    ("Meetup", dict(num_agents=0), "num_agents"),
    ("StagHunt", dict(num_agents=17), "num_agents"),
    ("Meetup", dict(max_steps=0), "max_steps"),
    ("Meetup", dict(num_landmarks=0), "num_landmarks"),
    ("Meetup", dict(num_clutter=-1), "num_clutter"),
    ("StagHunt", dict(penalty=-1), "penalty"),
    ("StagHunt", dict(penalty=-0.5), "penalty"),
    ("StagHunt", dict(num_stags=-1), "num_stags"),
    ("ColorGather", dict(num_colors=6), "num_colors"),
    ("ColorGather", dict(num_colors=0), "num_colors"),
    ("ColorGather", dict(num_coins=0), "num_coins"),
    ("ColorGather", dict(num_colors_range=(2, 6)), "num_colors_range"),
    ("ColorGather", dict(num_colors_range=(3, 2)), "num_colors_range"),
    ("ColorGather", dict(coins_per_color_range=(0, 2)), "coins_per_color_range"),
    ("TaskList", dict(reward_shaping=-1.0), "reward_shaping"),
    ("TaskList", dict(mistake_penalty=-0.5), "mistake_penalty"),
])
def test_out_of_range_settings_name_the_field_and_range(name, overrides, field):
    with pytest.raises(ValueError, match=field) as err:
        jaxja_envs.make(name, **overrides)
    assert "allowed" in str(err.value) or "expected" in str(err.value)


@pytest.mark.parametrize("name,overrides", [
    ("Meetup", dict(size=5, num_landmarks=10)),
    ("StagHunt", dict(size=4)),
    ("TaskList", dict(size=5)),
    ("TaskList-Experts", dict(size=5)),  # 13 objects + 3 agents > 9 cells
    ("ColorGather", dict(size=5, num_coins=9)),
    ("ColorGather-RandomCoins", dict(size=5)),  # up to 3 x 4 coins + 3 agents > 9
])
def test_too_many_objects_for_the_grid(name, overrides):
    with pytest.raises(ValueError, match="does not fit"):
        jaxja_envs.make(name, **overrides)


def test_a_full_grid_is_allowed():
    env = jaxja_envs.make("Meetup", size=4, num_agents=2, num_landmarks=2)  # 4 interior cells
    _, state = jax.jit(env.reset)(jax.random.key(0))
    cells = {tuple(p) for p in np.asarray(state.agent_pos).tolist()}
    cells |= {tuple(p) for p in np.asarray(state.env.landmark_pos).tolist()}
    assert cells == {(1, 1), (1, 2), (2, 1), (2, 2)}


@pytest.mark.parametrize("name,overrides,field", [
    ("Meetup", dict(size="8"), "size"),
    ("Meetup", dict(size=8.0), "size"),
    ("Meetup", dict(num_agents=True), "num_agents"),
    ("StagHunt", dict(stag_moves=1), "stag_moves"),
    ("StagHunt", dict(penalty="1"), "penalty"),
    ("TaskList", dict(reward_shaping=None), "reward_shaping"),
])
def test_wrong_types_raise_type_error(name, overrides, field):
    with pytest.raises(TypeError, match=field):
        jaxja_envs.make(name, **overrides)


@pytest.mark.parametrize("value", [5, (1, 2, 3), (1.5, 3), ("1", "4")])
def test_regression_coin_ranges_of_the_wrong_type_get_a_clear_error(value):
    """Was: `coins_per_color_range=5` raised "object of type 'int' has no len()" and a float
    pair got through to the layout code."""
    with pytest.raises((TypeError, ValueError), match="coins_per_color_range"):
        jaxja_envs.make("ColorGather", coins_per_color_range=value)
    with pytest.raises((TypeError, ValueError), match="num_colors_range"):
        jaxja_envs.make("ColorGather", num_colors_range=value)


def test_reset_to_checks_shapes():
    env = jaxja_envs.make("Meetup", size=6, num_agents=2, num_landmarks=1)
    grid = np.tile(C.EMPTY_CELL, (6, 6, 1))
    pos, dirs = np.array([[1, 1], [2, 2]], np.int32), np.zeros(2, np.int32)
    key = jax.random.key(0)
    for args in [(grid[:5], pos, dirs), (grid[..., :2], pos, dirs), (grid, pos[:1], dirs),
                 (grid, np.ones((2, 3), np.int32), dirs), (grid, pos, dirs[:1]),
                 (grid, pos, dirs[:, None])]:
        with pytest.raises(ValueError, match="reset_to expects"):
            env.reset_to(key, *args)


@pytest.mark.parametrize("code", [(C.GOAL, C.GREEN, 0), (C.LAVA, C.RED, 0)])
def test_reset_to_a_grid_with_exits_into_an_env_without_them(code):
    env = jaxja_envs.make("Meetup", size=6, num_agents=2, num_landmarks=1)
    assert not env.exits
    grid = np.tile(C.EMPTY_CELL, (6, 6, 1))
    grid[3, 3] = code
    with pytest.raises(ValueError, match="exits"):
        env.reset_to(jax.random.key(0), grid, np.array([[1, 1], [2, 2]], np.int32),
                     np.zeros(2, np.int32))
    # With exits=True the same layout is accepted.
    env = jaxja_envs.make("Meetup", size=6, num_agents=2, num_landmarks=1, exits=True)
    env.reset_to(jax.random.key(0), grid, np.array([[1, 1], [2, 2]], np.int32),
                 np.zeros(2, np.int32))
