"""Single-agent parity with Farama MiniGrid.

MiniGrid envs are reset with seeds and translated into our state with `reset_to`; the same
random action sequences then drive both. Position, direction, carried object, grid (box
contents included: ours keep them in the state channel, MiniGrid in `Box.contains`), reward and
termination must agree at every step, until MiniGrid terminates or truncates. On a terminating
step MiniGrid moves the agent onto the goal or lava while ours respawns it: there only the reward
and the termination flags are compared. Ours runs as one jitted program per env: `reset_to` and
a `scan` over the actions, vmapped over the seeds.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
minigrid = pytest.importorskip("minigrid")

from minigrid.core.grid import Grid  # noqa: E402
from minigrid.core.mission import MissionSpace  # noqa: E402
from minigrid.core.world_object import Ball, Box, Door, Floor, Key  # noqa: E402
from minigrid.minigrid_env import MiniGridEnv  # noqa: E402

from jaxja_envs import constants as C  # noqa: E402
from jaxja_envs.envs import Empty  # noqa: E402
from tests.jaxja_envs.helpers import FAST  # noqa: E402

SEEDS = 20
STEPS = 100
# Biased towards forward, pickup and toggle so that keys, doors and boxes get used.
ACTION_P = np.array([0.12, 0.12, 0.34, 0.16, 0.08, 0.16, 0.02])


class BoxRoom(MiniGridEnv):
    """A small room crowded with boxes (holding keys, a ball, nothing), doors in every state,
    a key, a ball and floor; max_steps is short so that truncation happens."""

    def __init__(self, size=6, max_steps=90):
        super().__init__(mission_space=MissionSpace(mission_func=lambda: "open the boxes"),
                         grid_size=size, max_steps=max_steps, see_through_walls=True)

    def _gen_grid(self, width, height):
        self.grid = Grid(width, height)
        self.grid.wall_rect(0, 0, width, height)
        for obj in [Box("red", contains=Key("blue")), Box("green", contains=Key("yellow")),
                    Box("purple", contains=Ball("grey")), Box("grey"),
                    Door("blue", is_locked=True), Door("yellow", is_locked=True),
                    Door("green"), Door("red", is_open=True), Key("green"), Ball("blue"),
                    Floor()]:
            self.place_obj(obj)
        self.place_agent()
        self.mission = "open the boxes"


def make_minigrid(name):
    env = BoxRoom() if name == "BoxRoom" else gym.make(name).unwrapped
    env.gen_obs = lambda: None  # the partial view is not compared: skip building it
    return env


def code(obj, none):
    """Our (type, colour, state) code of a MiniGrid object; a box's state is its contents."""
    if obj is None:
        return none
    t, c, s = obj.encode()
    if obj.type == "box" and obj.contains is not None:
        ct, cc, _ = obj.contains.encode()
        s = ct * 8 + cc
    return (t, c, s)


def encode_grid(grid):
    """uint8[H, W, 3] (row = y) of a MiniGrid grid, in our codes."""
    cells = [code(v, (C.EMPTY, 0, 0)) for v in grid.grid]  # grid.grid is row-major
    return np.asarray(cells, np.uint8).reshape(grid.height, grid.width, 3)


def run_minigrid(name, seed, actions):
    """Start state and per-step records of one MiniGrid episode."""
    env = make_minigrid(name)
    env.reset(seed=seed)
    assert env.width == env.height
    start = (encode_grid(env.grid), np.asarray(env.agent_pos, np.int32), int(env.agent_dir))
    rec = {k: [] for k in ("pos", "dir", "carrying", "grid", "reward", "terminated",
                           "truncated")}
    for a in actions:
        _, reward, terminated, truncated, _ = env.step(int(a))
        rec["pos"].append(np.asarray(env.agent_pos, np.int32))
        rec["dir"].append(int(env.agent_dir))
        rec["carrying"].append(code(env.carrying, (0, 0, 0)))
        rec["grid"].append(encode_grid(env.grid))
        rec["reward"].append(float(reward))
        rec["terminated"].append(bool(terminated))
        rec["truncated"].append(bool(truncated))
        if terminated or truncated:
            break
    return start, {k: np.asarray(v) for k, v in rec.items()}, env.max_steps


@functools.cache
def our_rollout(env):
    """jit(vmap) over seeds of: reset_to, then a scan of env.step over the actions."""

    def run(grid, pos, direction, actions):
        key = jax.random.key(0)
        _, state = env.reset_to(key, grid, pos[None], direction[None])

        def body(state, a):
            _, state, reward, _, info = env.step(key, state, a[None])
            return state, dict(pos=state.agent_pos[0], dir=state.agent_dir[0],
                               carrying=state.carrying[0], grid=state.grid,
                               reward=reward[0], terminated=info["terminated"],
                               truncated=info["truncated"])

        return jax.lax.scan(body, state, actions)[1]

    return jax.jit(jax.vmap(run), compiler_options=FAST)


def count_events(start_grid, rec):
    """Pickups, drops, door changes and box openings in one MiniGrid record."""
    grids = np.concatenate([start_grid[None], rec["grid"]])
    carry = np.concatenate([[0], rec["carrying"][:, 0]])
    types = grids[..., 0]
    state = grids[..., 2]
    door = (types[:-1] == C.DOOR) & (types[1:] == C.DOOR)
    revealed = (types[:-1] == C.BOX) & np.isin(types[1:], (C.KEY, C.BALL))
    return dict(pickups=int(((carry[:-1] == 0) & (carry[1:] != 0)).sum()),
                drops=int(((carry[:-1] != 0) & (carry[1:] == 0)).sum()),
                door_flips=int((door & (state[:-1] < 2) & (state[1:] != state[:-1])).sum()),
                unlocks=int((door & (state[:-1] == 2) & (state[1:] == 0)).sum()),
                box_pickups=int(((carry[:-1] == 0) & (carry[1:] == C.BOX)).sum()),
                boxes_opened=int(((types[:-1] == C.BOX) & (types[1:] != C.BOX)).sum()),
                contents_revealed=int(revealed.sum()))


# name -> events the test must see over its seeds (so that it exercises them).
CASES = {
    "MiniGrid-DoorKey-5x5-v0": dict(pickups=5, unlocks=2, door_flips=2),
    "MiniGrid-DoorKey-8x8-v0": dict(pickups=5, drops=2),
    "MiniGrid-Empty-8x8-v0": {},
    "MiniGrid-LavaGapS7-v0": {},
    "BoxRoom": dict(pickups=10, drops=5, door_flips=3, box_pickups=3,
                    boxes_opened=10, contents_revealed=3),
}


@pytest.mark.parametrize("name", list(CASES))
def test_parity_with_minigrid(name):
    starts, recs = [], []
    for seed in range(SEEDS):
        actions = np.random.default_rng(seed).choice(7, size=STEPS, p=ACTION_P)
        start, rec, max_steps = run_minigrid(name, seed, actions)
        starts.append((start, actions))
        recs.append(rec)
    size = starts[0][0][0].shape[0]
    env = Empty(size=size, goal=False, num_agents=1, max_steps=max_steps, exits=True)
    grids = np.stack([s[0][0] for s in starts])
    pos = np.stack([s[0][1] for s in starts])
    dirs = np.asarray([s[0][2] for s in starts], np.int32)
    actions = np.stack([s[1] for s in starts]).astype(np.int32)
    ours = jax.tree.map(np.asarray, our_rollout(env)(grids, pos, dirs, jnp.asarray(actions)))

    events = {}
    ends = {"terminated": 0, "truncated": 0, "goal": 0}
    for i, rec in enumerate(recs):
        n = len(rec["reward"])
        where = f"{name} seed {i}"
        np.testing.assert_allclose(ours["reward"][i, :n], rec["reward"], rtol=1e-6,
                                   err_msg=where)
        np.testing.assert_array_equal(ours["terminated"][i, :n], rec["terminated"], where)
        np.testing.assert_array_equal(ours["truncated"][i, :n],
                                      rec["truncated"] & ~rec["terminated"], where)
        m = n - 1 if rec["terminated"][-1] else n  # states comparable up to here
        for k in ("pos", "dir", "carrying", "grid"):
            np.testing.assert_array_equal(ours[k][i, :m], rec[k][:m], f"{where}: {k}")
        for k, v in count_events(starts[i][0][0], rec).items():
            events[k] = events.get(k, 0) + v
        ends["terminated"] += bool(rec["terminated"][-1])
        ends["truncated"] += bool(rec["truncated"][-1])
        ends["goal"] += bool(rec["reward"][-1] > 0)
    for k, least in CASES[name].items():
        assert events[k] >= least, (name, events)
    if name == "BoxRoom":
        assert ends["truncated"] > 0, ends
    if name == "MiniGrid-LavaGapS7-v0":
        assert ends["terminated"] > 0, ends
    if name == "MiniGrid-Empty-8x8-v0":
        assert ends["goal"] > 0, ends
