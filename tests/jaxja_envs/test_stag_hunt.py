"""StagHunt: scripted scenarios with exact rewards (original-implementation.md 2.3).

A plant gives +1 to the agent that steps on it; a stag gives +5 to every agent when another
agent is at Manhattan distance 1 of it at that moment of the acting order, else -penalty to the
stepper. Consumed objects reappear at the end of the step and the returned observation shows
them; toggling a stag does nothing (the original deleted it).
"""


import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxja_envs
from jaxja_envs import constants as C
from tests.jaxja_envs.helpers import compiled, room

FWD, LEFT, PICKUP, TOGGLE, DONE = C.FORWARD, C.LEFT, C.PICKUP, C.TOGGLE, C.DONE
STAG, PLANT = (C.BOX, C.GREEN), (C.BALL, C.YELLOW)




ENV = jaxja_envs.make("StagHunt", size=7)
HALF = jaxja_envs.make("StagHunt", size=7, penalty=0.5)
MOVING = jaxja_envs.make("StagHunt", size=7, stag_moves=True)


def start(env, layout):
    return compiled(env)[0](jax.random.key(0), *layout)[1]


def step(env, state, *actions, order=(0, 1), seed=1):
    obs, state, reward, done, info = compiled(env)[1](
        jax.random.key(seed), state, jnp.array(actions, jnp.int32), jnp.array(order, jnp.int32))
    return obs, state, np.asarray(reward), bool(done), jax.tree.map(np.asarray, info)


def cells_of(grid, obj):
    grid = np.asarray(grid)
    ys, xs = np.nonzero((grid[..., 0] == obj[0]) & (grid[..., 1] == obj[1]))
    return sorted(zip(xs.tolist(), ys.tolist(), strict=True))


def agents_of(state):
    return {tuple(p) for p in np.asarray(state.agent_pos).tolist()}


def assert_respawned(before, obs, state):
    """Stag and plant counts conserved, none under an agent, and the observation shows them."""
    for obj in (STAG, PLANT):
        assert len(cells_of(state.grid, obj)) == len(cells_of(before.grid, obj))
        assert not set(cells_of(state.grid, obj)) & agents_of(state)
        for a in range(obs.image.shape[0]):
            assert cells_of(obs.image[a], obj) == cells_of(state.grid, obj)
    assert not np.asarray(state.env.pending).any()


def test_plant_rewards_the_agent_that_steps_on_it():
    before = start(ENV, room(
        "0>AY......",
        "..........",
        "..........",
        "..........",
        "........1^"))
    obs, state, r, done, info = step(ENV, before, FWD, DONE)
    np.testing.assert_array_equal(r, [1.0, 0.0])
    np.testing.assert_array_equal(state.agent_pos[0], [2, 1])
    ev = info["events"]
    assert (ev["plants"], ev["stags_hunted"], ev["stags_alone"]) == (1, 0, 0)
    assert_respawned(before, obs, state)
    assert not done and not info["terminated"] and not info["truncated"]


HUNT = (
    "..........",
    "....1^....",
    "..0>BG....",
    "..........",
    "..........")


def test_stag_with_a_partner_adjacent_pays_five_to_everyone():
    before = start(ENV, room(*HUNT))
    obs, state, r, _, info = step(ENV, before, FWD, DONE)
    np.testing.assert_array_equal(r, [5.0, 5.0])
    assert info["events"]["stags_hunted"] == 1 and info["events"]["stags_alone"] == 0
    np.testing.assert_array_equal(state.agent_pos[0], [3, 3])
    assert_respawned(before, obs, state)


@pytest.mark.parametrize("env,penalty", [(ENV, 1.0), (HALF, 0.5)])
@pytest.mark.parametrize("partner", ["far", "diagonal"])
def test_stag_alone_costs_the_stepper_the_penalty(env, penalty, partner):
    second = "......1^.." if partner == "diagonal" else ".........."  # (4,2): distance 2
    last = ".........." if partner == "diagonal" else "........1^"
    before = start(env, room("..........", second, "..0>BG....", "..........", last))
    obs, state, r, _, info = step(env, before, FWD, DONE)
    np.testing.assert_array_equal(r, [-penalty, 0.0])
    assert info["events"]["stags_alone"] == 1 and info["events"]["stags_hunted"] == 0
    assert_respawned(before, obs, state)


@pytest.mark.parametrize("order,expected", [((0, 1), [5.0, 5.0]), ((1, 0), [-1.0, 0.0])])
def test_partner_moving_away_counts_only_after_the_stepper(order, expected):
    before = start(ENV, room(*HUNT))  # a1 at (3,2) faces up, away from the stag
    _, state, r, _, _ = step(ENV, before, FWD, FWD, order=order)
    np.testing.assert_array_equal(r, expected)
    np.testing.assert_array_equal(state.agent_pos[1], [3, 1])


@pytest.mark.parametrize("order,expected", [((1, 0), [5.0, 5.0]), ((0, 1), [-1.0, 0.0])])
def test_partner_arriving_counts_only_before_the_stepper(order, expected):
    before = start(ENV, room(
        "....1v....",
        "..........",
        "..0>BG....",
        "..........",
        ".........."))
    _, state, r, _, _ = step(ENV, before, FWD, FWD, order=order)
    np.testing.assert_array_equal(r, expected)
    np.testing.assert_array_equal(state.agent_pos[1], [3, 2])


@pytest.mark.parametrize("order,expected,events", [
    ((0, 1), [1.0 + 5.0, 5.0], (1, 1, 0)),  # a0 eats the plant, lands next to the stag
    ((1, 0), [1.0, -1.0], (1, 0, 1)),  # a1 takes the stag while a0 is still 2 away
])
def test_two_consumptions_in_one_step_both_respawn(order, expected, events):
    before = start(ENV, room(
        "..........",
        "..........",
        "0>AYBG1<..",
        "..........",
        ".........."))
    obs, state, r, _, info = step(ENV, before, FWD, FWD, order=order)
    np.testing.assert_array_equal(r, expected)
    ev = info["events"]
    assert (ev["plants"], ev["stags_hunted"], ev["stags_alone"]) == events
    assert agents_of(state) == {(2, 3), (3, 3)}
    assert_respawned(before, obs, state)
    assert cells_of(state.grid, STAG) != cells_of(state.grid, PLANT)


def test_respawned_objects_go_to_cells_that_were_free():
    before = start(ENV, room(*HUNT))
    grid0 = np.asarray(before.grid)
    spots = set()
    for seed in range(8):
        obs, state, r, _, _ = step(ENV, before, FWD, DONE, seed=seed)
        np.testing.assert_array_equal(r, [5.0, 5.0])
        [cell] = cells_of(state.grid, STAG)
        x, y = cell
        assert tuple(grid0[y, x]) == tuple(C.EMPTY_CELL) and cell not in agents_of(state)
        changed = np.argwhere(np.any(np.asarray(state.grid) != grid0, -1))
        assert {(int(x), int(y)) for y, x in changed} == {(3, 3), cell}
        spots.add(cell)
    assert len(spots) > 1


def test_toggling_or_picking_up_a_stag_does_nothing():
    before = start(ENV, room(*HUNT))
    for action in (TOGGLE, PICKUP):
        _, state, r, _, info = step(ENV, before, action, DONE)
        np.testing.assert_array_equal(r, [0.0, 0.0])
        np.testing.assert_array_equal(state.grid, before.grid)  # the stag is still there
        np.testing.assert_array_equal(state.carrying, np.zeros((2, 3)))
        assert sum(int(v) for v in info["events"].values()) == 0


def test_plants_cannot_be_picked_up_either():
    before = start(ENV, room(
        "0>AY......",
        "..........",
        "..........",
        "..........",
        "........1^"))
    _, state, r, _, _ = step(ENV, before, PICKUP, DONE)
    np.testing.assert_array_equal(state.grid, before.grid)
    np.testing.assert_array_equal(state.carrying, np.zeros((2, 3)))


def test_stags_stay_put_by_default():
    before = start(ENV, room(*HUNT))
    state = before
    for t in range(5):
        _, state, _, _, _ = step(ENV, state, DONE, DONE, seed=t)
    np.testing.assert_array_equal(state.grid, before.grid)


def test_moving_stags_wander_and_never_enter_agents_or_objects():
    # The stag at (1,1) is boxed in by walls, agent 1 and the plant; the one at (3,4) is free.
    before = start(MOVING, room(
        "BG1<......",
        "AY........",
        "..........",
        "....BG....",
        "0>........"))
    grid0 = np.asarray(before.grid)
    state, free_stag, moves = before, (3, 4), 0
    for t in range(30):
        obs, state, r, _, info = step(MOVING, state, DONE, DONE, seed=t)
        np.testing.assert_array_equal(r, [0.0, 0.0])
        stags = cells_of(state.grid, STAG)
        assert len(stags) == 2 and (1, 1) in stags
        assert not set(stags) & agents_of(state)
        assert cells_of(state.grid, PLANT) == [(1, 2)]
        [new] = [s for s in stags if s != (1, 1)]
        step_len = abs(new[0] - free_stag[0]) + abs(new[1] - free_stag[1])
        assert step_len <= 1
        moves += step_len
        free_stag = new
        assert cells_of(obs.image[0], STAG) == stags
        # Nothing else in the grid changes.
        other = ~((np.asarray(state.grid)[..., 0] == C.BOX) | (grid0[..., 0] == C.BOX))
        np.testing.assert_array_equal(np.asarray(state.grid)[other], grid0[other])
    assert moves >= 3


def test_moving_stag_takes_only_the_free_neighbour():
    # Stag at (1,3): wall to the left, plant above, agent 0 below; only (2,3) is free.
    before = start(MOVING, room(
        "..........",
        "AY........",
        "BG........",
        "0>........",
        "........1^"))
    seen = set()
    for seed in range(16):
        _, state, _, _, _ = step(MOVING, before, DONE, DONE, seed=seed)
        [stag] = cells_of(state.grid, STAG)
        assert stag in {(1, 3), (2, 3)}
        seen.add(stag)
    assert seen == {(1, 3), (2, 3)}


@pytest.mark.parametrize("name,stags,plants,clutter", [
    ("StagHunt", 2, 3, 0), ("StagHunt-NoStag", 0, 4, 0), ("StagHunt-AllStags", 3, 0, 0),
    ("StagHunt-Cluttered", 2, 3, 4), ("StagHunt-Moving", 2, 3, 0)])
def test_variant_counts_after_reset(name, stags, plants, clutter):
    env = jaxja_envs.make(name)
    obs, state = compiled(env)[2](jax.random.split(jax.random.key(2), 8))
    for e in range(8):
        grid = np.asarray(state.grid[e])
        assert len(cells_of(grid, STAG)) == stags
        assert len(cells_of(grid, PLANT)) == plants
        inner = grid[1:-1, 1:-1]
        assert ((inner == np.array([C.WALL, C.GREY, 0])).all(-1)).sum() == clutter
        pos = np.asarray(state.agent_pos[e])
        assert (grid[pos[:, 1], pos[:, 0], 0] == C.EMPTY).all()
        assert len({tuple(p) for p in pos.tolist()}) == 2


def test_registered_moving_variant_keeps_counts_over_steps():
    env = jaxja_envs.make("StagHunt-Moving")
    obs, state = compiled(env)[2](jax.random.split(jax.random.key(4), 1))
    state = jax.tree.map(lambda x: x[0], state)
    for t in range(6):
        _, state, _, _, _ = step(env, state, LEFT, DONE, seed=t)
        assert len(cells_of(state.grid, STAG)) == 2 and len(cells_of(state.grid, PLANT)) == 3
