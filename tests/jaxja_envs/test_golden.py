"""Replays of the original gym_multigrid's recorded trajectories (../shared/golden/multigrid).

From every recorded state, with the recorded actions and acting order, our next state must match
the recorded one: positions, directions, carried objects, grid and rewards. Random placements
(respawns) cannot be reproduced with another RNG: for steps that made some, the placed objects
and agents are checked to be somewhere free instead of at the recorded cell. Two documented
quirks of the original are not copied: the observation lagging the respawns (we compare with
the true grid) and toggling a stag deleting it.

All E * T recorded states of a file are injected at once as one batch (numpy) and stepped by one
`jax.jit(jax.vmap(env.step_in_order))` call; the checks then run on numpy arrays.
"""

import os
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
from tests.jaxja_envs.helpers import FAST

# The recordings live in ../shared beside the project (or where JAXJA_GOLDEN_DIR points).
_ROOT = pathlib.Path(__file__).resolve().parents[2]
GOLDEN = pathlib.Path(os.environ.get(
    "JAXJA_GOLDEN_DIR", _ROOT.parent / "shared" / "golden" / "multigrid"))
FILES = sorted(GOLDEN.glob("*.npz"))


def test_golden_recordings_are_present():
    if not FILES:
        pytest.skip(f"no golden recordings in {GOLDEN}: the replays below did not run "
                    "(set JAXJA_GOLDEN_DIR)")
    assert len(FILES) == 8
STAG = np.array([C.BOX, C.GREEN, 0], np.uint8)
EMPTY = tuple(C.EMPTY_CELL)


def load(path):
    data = np.load(path)
    return {k: data[k] for k in data.files}


def agents_removed(grid_xy, pos):
    """Recorded grids [..., W, H, 3] (x first, agents drawn) -> [..., H, W, 3] without agents;
    pos [..., A, 2] (x, y) with the same leading axes."""
    grid = np.swapaxes(grid_xy, -3, -2).copy()
    lead = np.indices(pos.shape[:-1])[:-1]
    grid[(*lead, pos[..., 1], pos[..., 0])] = C.EMPTY_CELL
    return grid


def inject_batch(env, d):
    """Our EnvState batch [E * T] equal to the recorded states t of episodes e (row e * T + t)."""
    E, T, A = d["actions"].shape
    N = E * T
    pos = d["agent_pos"][:, :T].astype(np.int32)
    grid = agents_removed(d["grid"][:, :T], pos)
    _, template = env.reset_to(jax.random.key(0), grid[0, 0], pos[0, 0],
                               d["agent_dir"][0, 0].astype(np.int32))

    def tile(x):
        x = np.asarray(x)
        return np.broadcast_to(x, (N,) + x.shape).copy()

    state = jax.tree.map(tile, template)
    flat = lambda x, like: np.asarray(x).reshape((N,) + like.shape[1:]).astype(like.dtype)  # noqa: E731
    state = state._replace(
        grid=flat(grid, state.grid), agent_pos=flat(pos, state.agent_pos),
        agent_dir=flat(d["agent_dir"][:, :T], state.agent_dir),
        carrying=flat(d["carrying"][:, :T], state.carrying),
        step_count=flat(np.broadcast_to(np.arange(T), (E, T)), state.step_count),
        agent_done=flat(d["agent_done"][:, :T], state.agent_done))
    env_state = state.env
    if isinstance(env_state, MeetupState):
        goal = np.repeat(d["goal_pos"][:, None], T, 1)  # [E, T, K, 2]
        env_state = MeetupState(
            flat(goal, env_state.landmark_pos), np.ones_like(env_state.landmark_valid),
            flat(d["meetup_dist"][:, :T], env_state.past_dist),
            flat(d["meetup_target"][:, :T], env_state.target))
    elif isinstance(env_state, GatherState):
        counts = np.zeros((E, T, C.NUM_COLORS), np.int32)
        e = np.arange(E)[:, None, None]
        counts[e, np.arange(T)[None, :, None], d["gather_colors"][:, None, :]] = \
            d["collected_colors"][:, :T]
        env_state = GatherState(flat(counts, env_state.collected))
    elif isinstance(env_state, TaskListState):
        env_state = TaskListState(flat(d["task_idx"][:, :T], env_state.task_idx))
    return state._replace(env=env_state)


def first_failure(bad, E_T, path):
    """Where the first True of bad [N, ...] is, as 'file episode e step t'."""
    n = int(np.argmax(bad.reshape(bad.shape[0], -1).any(-1)))
    return f"{path.stem} episode {n // E_T[1]} step {n % E_T[1]}"


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_replay_matches_original(path):
    d = load(path)
    env = jaxja_envs.make(str(d["env_id"]))
    assert (env.num_agents, env.width, env.height, env.max_steps) == (
        int(d["n_agents"]), int(d["width"]), int(d["height"]), int(d["max_steps"]))
    E, T, A = d["actions"].shape
    N = E * T
    pre = inject_batch(env, d)
    actions = d["actions"].reshape(N, A).astype(np.int32)
    order = d["order"].reshape(N, A).astype(np.int32)
    keys = jax.vmap(jax.random.key)(jnp.asarray(np.tile(np.arange(T), E)))
    step = jax.jit(jax.vmap(env.step_in_order), compiler_options=FAST)
    _, ours, reward, done, _ = jax.tree.map(np.asarray, step(keys, pre, actions, order))

    valid = (np.arange(T)[None, :] < d["episode_len"][:, None]).reshape(N)
    rec_pos = d["agent_pos"][:, 1:].astype(np.int32).reshape(N, A, 2)
    rec_dir = d["agent_dir"][:, 1:].reshape(N, A)
    rec_grid = agents_removed(d["grid"][:, 1:], d["agent_pos"][:, 1:].astype(np.int32))
    rec_grid = rec_grid.reshape((N,) + rec_grid.shape[2:])
    our_grid = ours.grid.copy()
    our_grid[..., 2] = np.where(our_grid[..., 0] == C.BOX, 0, our_grid[..., 2])

    rows = d["placements"].reshape(N, -1, 5)
    used = np.arange(rows.shape[1])[None, :] < d["n_placements"].reshape(N, 1)
    is_agent_row = used & (rows[..., 0] == C.AGENT)
    respawned = (is_agent_row[:, :, None]
                 & (rows[..., 1][:, :, None] == np.arange(A))).any(1)  # [N, A]
    placed_any = (used & (rows[..., 0] != C.AGENT)).any(1)  # [N]

    def check(bad, what):
        bad = bad & valid.reshape((N,) + (1,) * (bad.ndim - 1))
        assert not bad.any(), f"{first_failure(bad, (E, T), path)}: {what} differ"

    check(~respawned[..., None] & (ours.agent_pos != rec_pos), "positions")
    check(~respawned & (ours.agent_dir != rec_dir), "directions")
    check(ours.carrying != d["carrying"][:, 1:].reshape(N, A, 3), "carried objects")
    check(~respawned.any(1, keepdims=True) & (reward != d["rewards"].reshape(N, A)),
          "rewards")
    check(done != d["done"].reshape(N), "done flags")

    # Toggling a stag deleted it in the original (quirk 4): we keep it.
    if isinstance(env, jaxja_envs.StagHunt):
        front = pre.agent_pos + C.DIR_TO_VEC[pre.agent_dir]  # [N, A, 2]
        n = np.arange(N)[:, None]
        at_stag = np.all(pre.grid[n, front[..., 1], front[..., 0]] == STAG, -1)
        hit = (actions == C.TOGGLE) & at_stag
        rec_grid[n.repeat(A, 1)[hit], front[..., 1][hit], front[..., 0][hit]] = STAG

    diff = np.any(our_grid != rec_grid, -1)  # [N, H, W]
    exact = valid & ~placed_any
    check(exact[:, None, None] & diff, "grids")
    checked_exact = int(exact.sum())

    # Placements: the recorded cells hold the placed objects, ours hold the same objects
    # elsewhere on cells that were free; nothing else differs.
    for i in np.flatnonzero(valid & placed_any):
        where = f"{path.stem} episode {i // T} step {i % T}"
        placed = [tuple(r[:2]) for r in rows[i][used[i]] if r[0] != C.AGENT]
        ys, xs = np.nonzero(diff[i])
        ours_i, rec_i = our_grid[i], rec_grid[i]
        ours_extra = sorted(tuple(ours_i[y, x, :2]) for y, x in zip(ys, xs, strict=True)
                            if tuple(rec_i[y, x]) == EMPTY)
        rec_extra = sorted(tuple(rec_i[y, x, :2]) for y, x in zip(ys, xs, strict=True)
                           if tuple(ours_i[y, x]) == EMPTY)
        assert len(ours_extra) + len(rec_extra) == diff[i].sum(), where
        assert ours_extra == rec_extra, where
        placed_codes = sorted(tuple(int(v) for v in p) for p in placed)
        assert all(tuple(map(int, c)) in placed_codes for c in rec_extra), where
        assert len(rec_extra) <= len(placed_codes), where
        occupied = {tuple(p) for p in ours.agent_pos[i].tolist()}
        assert not any((int(x), int(y)) in occupied for y, x in zip(ys, xs, strict=True)
                       if tuple(rec_i[y, x]) == EMPTY), where
    assert checked_exact > 0.8 * E * T
