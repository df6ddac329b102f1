"""Replays of the original gym_multigrid's recorded trajectories (../shared/golden/multigrid).

From every recorded state, with the recorded actions and acting order, our next state must match
the recorded one: positions, directions, carried objects, grid and rewards. Random placements
(respawns) cannot be reproduced with another RNG: for steps that made some, the placed objects
and agents are checked to be somewhere free instead of at the recorded cell. Two documented
quirks of the original are not copied: the observation lagging the respawns (we compare with
the true grid) and toggling a stag deleting it.
"""

import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxja_envs
from jaxja_envs import constants as C
from jaxja_envs.envs.color_gather import GatherState
from jaxja_envs.envs.meetup import MeetupState
from jaxja_envs.envs.tasklist import TaskListState

GOLDEN = pathlib.Path(__file__).resolve().parents[3] / "shared" / "golden" / "multigrid"
FILES = sorted(GOLDEN.glob("*.npz"))


def load(path):
    data = np.load(path)
    return {k: data[k] for k in data.files}


def inject(env, d, e, t):
    """Our EnvState equal to the recorded state t of episode e."""
    grid = d["grid"][e, t].transpose(1, 0, 2).copy()  # recorded (W, H, 3) -> (H, W, 3)
    pos = d["agent_pos"][e, t].astype(np.int32)
    grid[pos[:, 1], pos[:, 0]] = C.EMPTY_CELL
    _, state = env.reset_to(jax.random.key(0), grid, pos, d["agent_dir"][e, t].astype(np.int32))
    state = state._replace(carrying=jnp.asarray(d["carrying"][e, t], jnp.uint8),
                           step_count=jnp.int32(t),
                           agent_done=jnp.asarray(d["agent_done"][e, t]))
    if isinstance(state.env, MeetupState):
        k = d["goal_pos"].shape[1]
        state = state._replace(env=MeetupState(
            jnp.asarray(d["goal_pos"][e], jnp.int32), jnp.ones((k,), bool),
            jnp.asarray(d["meetup_dist"][e, t], jnp.int32), jnp.int32(d["meetup_target"][e, t])))
    elif isinstance(state.env, GatherState):
        counts = np.zeros(C.NUM_COLORS, np.int32)
        counts[d["gather_colors"][e]] = d["collected_colors"][e, t]
        state = state._replace(env=GatherState(jnp.asarray(counts)))
    elif isinstance(state.env, TaskListState):
        state = state._replace(env=TaskListState(jnp.asarray(d["task_idx"][e, t], jnp.int32)))
    return state


def agents_removed(grid_xy, pos):
    grid = grid_xy.transpose(1, 0, 2).copy()
    grid[pos[:, 1], pos[:, 0]] = C.EMPTY_CELL
    return grid


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_replay_matches_original(path):
    d = load(path)
    env = jaxja_envs.make(str(d["env_id"]))
    assert (env.num_agents, env.width, env.height, env.max_steps) == (
        int(d["n_agents"]), int(d["width"]), int(d["height"]), int(d["max_steps"]))
    step = jax.jit(env.step_in_order)
    E, T = d["actions"].shape[:2]
    stag = np.array([C.BOX, C.GREEN, 0], np.uint8)
    checked_exact = 0
    for e in range(E):
        for t in range(int(d["episode_len"][e])):
            state = inject(env, d, e, t)
            actions = jnp.asarray(d["actions"][e, t], jnp.int32)
            _, ours, reward, done, info = step(jax.random.key(t), state, actions,
                                               jnp.asarray(d["order"][e, t], jnp.int32))
            where = f"{path.stem} episode {e} step {t}"
            rec_pos = d["agent_pos"][e, t + 1].astype(np.int32)
            rec_grid = agents_removed(d["grid"][e, t + 1], rec_pos)
            our_grid = np.asarray(ours.grid).copy()
            our_grid[..., 2] = np.where(our_grid[..., 0] == C.BOX, 0, our_grid[..., 2])
            rows = d["placements"][e, t, : d["n_placements"][e, t]]
            respawned = [int(r[1]) for r in rows if r[0] == C.AGENT]
            placed = [tuple(r[:2]) for r in rows if r[0] != C.AGENT]
            keep = [a for a in range(env.num_agents) if a not in respawned]
            np.testing.assert_array_equal(np.asarray(ours.agent_pos)[keep], rec_pos[keep], where)
            np.testing.assert_array_equal(np.asarray(ours.agent_dir)[keep],
                                          d["agent_dir"][e, t + 1][keep], where)
            np.testing.assert_array_equal(np.asarray(ours.carrying), d["carrying"][e, t + 1],
                                          where)
            if not respawned:
                np.testing.assert_array_equal(np.asarray(reward), d["rewards"][e, t], where)
            assert bool(done) == bool(d["done"][e, t]), where
            # Toggling a stag deleted it in the original (quirk 4): we keep it.
            pre = inject(env, d, e, t)
            for a in range(env.num_agents):
                if isinstance(env, jaxja_envs.StagHunt) and int(actions[a]) == C.TOGGLE:
                    fx, fy = np.asarray(pre.agent_pos[a]) + C.DIR_TO_VEC[int(pre.agent_dir[a])]
                    if (np.asarray(pre.grid[fy, fx]) == stag).all():
                        rec_grid[fy, fx] = stag
            diff = np.any(our_grid != rec_grid, -1)
            if not placed:
                assert not diff.any(), f"{where}: grids differ at {np.argwhere(diff)}"
                checked_exact += 1
                continue
            # Placements: the recorded cells hold the placed objects, ours hold the same objects
            # elsewhere on cells that were free; nothing else differs.
            ys, xs = np.nonzero(diff)
            ours_extra = sorted(tuple(our_grid[y, x, :2]) for y, x in zip(ys, xs, strict=True)
                                if tuple(rec_grid[y, x]) == tuple(C.EMPTY_CELL))
            rec_extra = sorted(tuple(rec_grid[y, x, :2]) for y, x in zip(ys, xs, strict=True)
                               if tuple(our_grid[y, x]) == tuple(C.EMPTY_CELL))
            assert len(ours_extra) + len(rec_extra) == diff.sum(), where
            assert ours_extra == rec_extra, where
            placed_codes = sorted(tuple(int(v) for v in p) for p in placed)
            assert all(tuple(map(int, c)) in placed_codes for c in rec_extra), where
            assert len(rec_extra) <= len(placed_codes), where
            occupied = {tuple(p) for p in np.asarray(ours.agent_pos).tolist()}
            assert not any((int(x), int(y)) in occupied for y, x in zip(ys, xs, strict=True)
                           if tuple(rec_grid[y, x]) == tuple(C.EMPTY_CELL)), where
    assert checked_exact > 0.8 * E * T

