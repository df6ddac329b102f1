"""Properties of random play: 64 envs x 100 random-action steps per env, one jitted scan
under vmap, checked on numpy arrays of the whole trajectory (initial state included).

No two agents share a cell or swap cells, agents stand only on empty floor, floor or open doors,
inside the wall ring, facing 0..3; the ring is intact and what must be conserved is (landmarks,
coins by colour, stags and plants, walls, goals, doors, TaskList's balls). And the random acting
order really is random: a contested cell goes to each contender for some keys.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxja_envs
from jaxja_envs import constants as C
from jaxja_envs.envs import Empty
from tests.jaxja_envs.helpers import FAST

N_ENVS, STEPS = 64, 100
WALL = (C.WALL, C.GREY, 0)
STAG = (C.BOX, C.GREEN, 0)
PLANT = (C.BALL, C.YELLOW, 0)
LANDMARK = (C.DOOR, C.RED, C.DOOR_LOCKED)

ENVS = {
    "Meetup": {}, "Meetup-Cluttered": {}, "ColorGather": {}, "StagHunt": {},
    "StagHunt-Moving": {}, "TaskList": {}, "Empty": dict(num_agents=3),
}


@functools.cache
def trajectory(name):
    """numpy dict of the stacked states [N_ENVS, STEPS + 1, ...] and actions [N, STEPS, A]."""
    env = jaxja_envs.make(name, **ENVS[name])

    def run(key):
        reset_key, key = jax.random.split(key)
        _, state = env.reset(reset_key)

        def body(state, k):
            action_key, step_key = jax.random.split(k)
            actions = jax.random.randint(action_key, (env.num_agents,), 0, C.NUM_ACTIONS)
            _, state, *_ = env.step(step_key, state, actions)
            return state, (state, actions)

        first = state
        _, (states, actions) = jax.lax.scan(body, state, jax.random.split(key, STEPS))
        states = jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]), first, states)
        return states, actions

    keys = jax.random.split(jax.random.key(list(ENVS).index(name)), N_ENVS)
    states, actions = jax.jit(jax.vmap(run), compiler_options=FAST)(keys)
    return env, jax.tree.map(np.asarray, states), np.asarray(actions)


def count(grid, code):
    """[N, T] number of cells equal to `code` (type and colour; state too if given)."""
    code = np.asarray(code)
    return np.all(grid[..., : len(code)] == code, -1).sum((-1, -2))


def front_cells(env, states):
    """[N, T, A, 3]: the cell in front of each agent."""
    front = states.agent_pos + C.DIR_TO_VEC[states.agent_dir]
    n, t = np.indices(front.shape[:3])[:2]
    return states.grid[n, t, front[..., 1], front[..., 0]]


@pytest.mark.parametrize("name", list(ENVS))
def test_agents_and_walls(name):
    env, s, _ = trajectory(name)
    A, size = env.num_agents, env.size
    pos, grid = s.agent_pos, s.grid
    assert pos.shape == (N_ENVS, STEPS + 1, A, 2)
    # inside the ring, facing 0..3
    assert pos.min() >= 1 and pos.max() <= size - 2
    assert s.agent_dir.min() >= 0 and s.agent_dir.max() <= 3
    # no two agents on one cell, no swaps between consecutive states
    same = np.all(pos[:, :, :, None] == pos[:, :, None, :], -1)  # [N, T, A, A]
    assert not (same & ~np.eye(A, dtype=bool)).any()
    swap = (np.all(pos[:, 1:, :, None] == pos[:, :-1, None, :], -1)
            & np.all(pos[:, 1:, None, :] == pos[:, :-1, :, None], -1))
    assert not (swap & ~np.eye(A, dtype=bool)).any()
    # under every agent: empty, floor or an open door
    n, t = np.indices(pos.shape[:3])[:2]
    under = grid[n, t, pos[..., 1], pos[..., 0]]
    ok = np.isin(under[..., 0], (C.EMPTY, C.FLOOR)) | (
        (under[..., 0] == C.DOOR) & (under[..., 2] == C.DOOR_OPEN))
    assert ok.all(), np.unique(under.reshape(-1, 3), axis=0)
    # the ring is intact and walls are never created or destroyed
    ring = np.ones((size, size), bool)
    ring[1:-1, 1:-1] = False
    assert (grid[:, :, ring] == WALL).all()
    walls = count(grid, (C.WALL,))
    assert (walls == walls[:, :1]).all()
    assert walls.min() >= 4 * (size - 1)
    # agents did move around (the test is not vacuous)
    assert (pos[:, -1] != pos[:, 0]).any(-1).mean() > 0.5


@pytest.mark.parametrize("name", ["Meetup", "Meetup-Cluttered"])
def test_meetup_landmarks_stay(name):
    env, s, actions = trajectory(name)
    assert (count(s.grid, LANDMARK) == env.num_landmarks).all()
    lx, ly = s.env.landmark_pos[..., 0], s.env.landmark_pos[..., 1]
    n, t = np.indices(lx.shape)[:2]
    assert (s.grid[n, t, ly, lx] == LANDMARK).all()
    assert (s.env.landmark_pos == s.env.landmark_pos[:, :1]).all()
    assert (s.carrying == 0).all()
    clutter = count(s.grid, (C.WALL,)) - 4 * (env.size - 1)
    assert (clutter == env.num_clutter).all()
    # agents toggled landmarks (locked doors, no key): nothing happened, as asserted above
    toggled = (actions == C.TOGGLE) & np.all(front_cells(env, s)[:, :-1] == LANDMARK, -1)
    assert toggled.sum() > 10


def test_color_gather_coins_are_conserved_by_colour():
    env, s, actions = trajectory("ColorGather")
    colours = np.arange(C.NUM_COLORS)
    per_colour = np.stack([count(s.grid, (C.BALL, c)) for c in colours], -1)  # [N, T, 6]
    assert (per_colour == per_colour[:, :1]).all()
    assert (per_colour.sum(-1) == env.num_coins).all()
    assert (per_colour[..., C.RED] == 0).all()
    assert ((per_colour > 0).sum(-1) == env.num_colors).all()
    assert (s.carrying == 0).all()  # collected coins are put back at once
    assert (s.env.collected.sum(-1)[:, -1] > 0).mean() > 0.3  # coins were collected
    assert (s.env.collected[:, 1:] >= s.env.collected[:, :-1]).all()


@pytest.mark.parametrize("name", ["StagHunt", "StagHunt-Moving"])
def test_stag_hunt_stags_and_plants_are_conserved(name):
    env, s, actions = trajectory(name)
    assert (count(s.grid, STAG) == env.num_stags).all()
    assert (count(s.grid, PLANT) == env.num_plants).all()
    assert (s.carrying == 0).all()
    types = np.unique(s.grid[..., 0])
    assert set(types.tolist()) <= {C.EMPTY, C.WALL, C.BALL, C.BOX}
    # stags were toggled (deleted in the original) and picked at; they are still all there
    front = front_cells(env, s)[:, :-1]
    at_stag = np.all(front == STAG, -1)
    assert ((actions == C.TOGGLE) & at_stag).sum() > 5
    assert ((actions == C.PICKUP) & at_stag).sum() > 5
    stag_cells = np.all(s.grid == STAG, -1)
    changed = (stag_cells[:, 1:] != stag_cells[:, :-1]).any((-1, -2))  # [N, T]
    if env.stag_moves:
        assert changed.mean() > 0.5  # stags move nearly every step
    else:
        # static stags change place only when eaten: an agent stepped on one
        eaten = (actions == C.FORWARD) & at_stag
        assert (changed <= eaten.any(-1)).all()


def test_tasklist_objects():
    env, s, _ = trajectory("TaskList")
    A = env.num_agents
    g, carried = s.grid, s.carrying
    held = lambda t: (carried[..., 0] == t).sum(-1)  # noqa: E731
    assert (count(g, (C.GOAL, C.GREEN, 0)) == 1).all()
    assert (count(g, (C.DOOR, C.GREY)) == A).all()  # doors change state, never vanish
    balls = count(g, (C.BALL, C.PURPLE)) + held(C.BALL)
    assert (balls == A).all()
    for t in (C.KEY, C.BOX):  # keys are used up on doors, boxes vanish when toggled
        total = count(g, (t,)) + held(t)
        assert (total[:, 1:] <= total[:, :-1]).all() and (total[:, 0] == A).all()
    assert (count(g, (C.BOX,))[:, -1] < A).any() and (held(C.KEY).max() >= 1)
    assert set(np.unique(g[..., 0]).tolist()) <= {C.EMPTY, C.WALL, C.DOOR, C.KEY, C.BALL,
                                                  C.BOX, C.GOAL}


def test_empty_room_grid_never_changes():
    env, s, _ = trajectory("Empty")
    assert (s.grid == s.grid[:, :1]).all()
    assert (count(s.grid, (C.GOAL, C.GREEN, 0)) == 1).all()
    assert (s.carrying == 0).all()
    assert s.agent_done[:, -1].any()  # some agents reached the goal and were respawned


# ----- the random acting order ------------------------------------------------------------------
def test_contested_cell_is_won_by_every_contender_for_some_keys():
    text = """
WEWEWEWEWE
WE..2v..WE
WE0>..1<WE
WE......WE
WEWEWEWEWE
"""
    env = Empty(size=5, num_agents=3, goal=False)
    grid, pos, dirs = jaxja_envs.from_ascii(text)
    _, state = env.reset_to(jax.random.key(0), grid, pos, dirs)
    keys = jax.random.split(jax.random.key(1), 96)
    step = jax.jit(jax.vmap(env.step, in_axes=(0, None, None)), compiler_options=FAST)
    _, new, *_ = step(keys, state, jnp.full((3,), C.FORWARD, jnp.int32))
    at_target = np.all(np.asarray(new.agent_pos) == (2, 2), -1)  # [96, 3]
    assert (at_target.sum(-1) == 1).all()  # exactly one wins, the others stay put
    stayed = np.all(np.asarray(new.agent_pos) == pos, -1)
    assert (at_target ^ stayed).all()
    wins = at_target.sum(0)
    assert (wins > 10).all(), wins
    # a different key gives a different outcome: the order is drawn from the key
    assert len({int(w) for w in np.argmax(at_target, -1)}) == 3


def test_follow_through_happens_for_some_keys_only():
    text = """
WEWEWEWEWE
WE......WE
WE1>0>..WE
WE......WE
WEWEWEWEWE
"""
    env = Empty(size=5, num_agents=2, goal=False)
    grid, pos, dirs = jaxja_envs.from_ascii(text)
    _, state = env.reset_to(jax.random.key(0), grid, pos, dirs)
    keys = jax.random.split(jax.random.key(2), 64)
    step = jax.jit(jax.vmap(env.step, in_axes=(0, None, None)), compiler_options=FAST)
    _, new, *_ = step(keys, state, jnp.full((2,), C.FORWARD, jnp.int32))
    new_pos = np.asarray(new.agent_pos)
    assert (new_pos[:, 0] == (3, 2)).all()
    followed = np.all(new_pos[:, 1] == (2, 2), -1)
    blocked = np.all(new_pos[:, 1] == (1, 2), -1)
    assert (followed ^ blocked).all()
    assert followed.sum() > 10 and blocked.sum() > 10, followed.sum()
