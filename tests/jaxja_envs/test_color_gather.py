"""ColorGather: scripted pickups with exact rewards (original-implementation.md 2.2).

A collector gets +1 when its coin's colour is (tied for) the most collected by the team after
the count, else 0; collections of one step are scored in agent-index order, not acting order.
"""


import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxja_envs
from jaxja_envs import constants as C
from jaxja_envs.envs.color_gather import GatherState
from tests.jaxja_envs.helpers import compiled, room

FWD, LEFT, RIGHT, PICKUP, DONE = C.FORWARD, C.LEFT, C.RIGHT, C.PICKUP, C.DONE
LETTER = {C.GREEN: "G", C.BLUE: "B", C.PURPLE: "P", C.YELLOW: "Y", C.GREY: "E"}




ENV = jaxja_envs.make("ColorGather", size=7, num_agents=2, num_coins=4, num_colors=2)


def start(layout, counts=None, seed=0):
    reset_to, _, _ = compiled(ENV)
    _, state = reset_to(jax.random.key(seed), *layout)
    if counts is not None:
        collected = np.zeros(C.NUM_COLORS, np.int32)
        for color, n in counts.items():
            collected[color] = n
        state = state._replace(env=GatherState(jnp.asarray(collected)))
    return state


def step(state, *actions, order=(0, 1), seed=1):
    _, step_fn, _ = compiled(ENV)
    obs, state, reward, done, info = step_fn(jax.random.key(seed), state,
                                             jnp.array(actions, jnp.int32),
                                             jnp.array(order, jnp.int32))
    return obs, state, np.asarray(reward), bool(done), jax.tree.map(np.asarray, info)


def balls(grid, color):
    """Cells (x, y) holding a ball of `color`."""
    grid = np.asarray(grid)
    ys, xs = np.nonzero((grid[..., 0] == C.BALL) & (grid[..., 1] == color))
    return sorted(zip(xs.tolist(), ys.tolist(), strict=True))


def test_pickup_needs_facing_the_coin_and_the_pickup_action():
    state = start(room(
        "0>AG......",
        "..........",
        "..........",
        "..........",
        "........1^"))
    _, state, r, _, info = step(state, FWD, DONE)  # coins cannot be walked over
    np.testing.assert_array_equal(r, [0, 0])
    np.testing.assert_array_equal(state.agent_pos[0], [1, 1])
    _, state, r, _, info = step(state, RIGHT, DONE)
    _, state, r, _, info = step(state, PICKUP, DONE)  # facing down: nothing there
    np.testing.assert_array_equal(r, [0, 0])
    assert info["events"]["coins_collected"] == 0
    assert balls(state.grid, C.GREEN) == [(2, 1)]
    _, state, r, _, info = step(state, LEFT, DONE)
    obs, state, r, done, info = step(state, PICKUP, DONE)
    np.testing.assert_array_equal(r, [1, 0])  # the first coin of any colour pays
    assert info["events"]["coins_collected"] == 1 and info["events"]["coins_rewarded"] == 1
    assert int(state.env.collected[C.GREEN]) == 1 and int(state.env.collected.sum()) == 1
    np.testing.assert_array_equal(state.carrying, np.zeros((2, 3)))  # pocket emptied
    assert len(balls(state.grid, C.GREEN)) == 1  # it reappeared at once ...
    assert balls(obs.image[0], C.GREEN) == balls(state.grid, C.GREEN)  # ... and is observed
    assert not done and not info["terminated"] and not info["truncated"]


def one_pickup(counts, color):
    """a0 picks up a coin of `color` with the team's counts `counts`: (reward, collected)."""
    c = LETTER[color]
    state = start(room(
        f"0>A{c}......",
        "..........",
        "..........",
        "..........",
        "........1^"), counts)
    _, state, r, _, info = step(state, PICKUP, DONE)
    assert info["events"]["coins_collected"] == 1
    assert info["events"]["coins_rewarded"] == r[0]
    assert r[1] == 0
    return float(r[0]), np.asarray(state.env.collected)


@pytest.mark.parametrize("counts,color,expected", [
    ({}, C.GREEN, 1.0),  # first coin of any colour
    ({}, C.GREY, 1.0),
    ({C.GREEN: 2}, C.BLUE, 0.0),  # a non-leading colour pays nothing
    ({C.GREEN: 2, C.BLUE: 1}, C.BLUE, 1.0),  # ties pay (2 == 2)
    ({C.GREEN: 2, C.BLUE: 2}, C.GREEN, 1.0),  # the leader pays
    ({C.GREEN: 3, C.BLUE: 1}, C.PURPLE, 0.0),  # a new colour behind the leader: 0
    ({C.GREEN: 3, C.BLUE: 1}, C.BLUE, 0.0),
])
def test_reward_pays_the_leading_colour_ties_included(counts, color, expected):
    reward, collected = one_pickup(counts, color)
    assert reward == expected
    after = np.zeros(C.NUM_COLORS, np.int32)
    for c, n in counts.items():
        after[c] = n
    after[color] += 1
    np.testing.assert_array_equal(collected, after)


def test_collected_coin_reappears_elsewhere_at_a_free_cell():
    layout = room(
        "0>AG......",
        "....AB....",
        "....WE....",
        "..........",
        "........1^")
    state = start(layout)
    grid0 = np.asarray(state.grid)
    free_before = {(x, y) for y, x in zip(*np.nonzero(grid0[..., 0] == C.EMPTY), strict=True)}
    free_before.add((2, 1))  # the coin's own cell is empty once it is picked up
    agents = {tuple(p) for p in np.asarray(state.agent_pos).tolist()}
    spots = set()
    for seed in range(8):
        obs, new, r, _, _ = step(state, PICKUP, DONE, seed=seed)
        np.testing.assert_array_equal(r, [1, 0])
        [cell] = balls(new.grid, C.GREEN)  # green count conserved
        assert balls(new.grid, C.BLUE) == [(3, 2)]
        assert cell in free_before and cell not in agents
        spots.add(cell)
        changed = np.argwhere(np.any(np.asarray(new.grid) != grid0, -1))
        assert {(int(x), int(y)) for y, x in changed} <= {(2, 1), cell}
        assert balls(obs.image[1], C.GREEN) == [cell]
    assert len(spots) > 1  # drawn at random, not put back


PAIR_OF_PICKUPS = (
    "0>A{a}......",
    "..........",
    "1>A{b}......",
    "..........",
    "..........")


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
@pytest.mark.parametrize("a_color,b_color,expected", [
    # green already 1. Agent 0 first: blue 1 ties green 1 (pays), then green 2 (pays).
    # (Agent 1 first would give green 2, then blue 1 < 2: [0, 1].)
    (C.BLUE, C.GREEN, [1, 1]),
    # Agent 0 first: green 2 (pays), then blue 1 < 2 (0). (Agent 1 first would give [1, 1].)
    (C.GREEN, C.BLUE, [1, 0]),
])
def test_two_pickups_in_one_step_are_scored_in_agent_index_order(a_color, b_color, expected,
                                                                    order):
    rows = [r.format(a=LETTER[a_color], b=LETTER[b_color]) for r in PAIR_OF_PICKUPS]
    state = start(room(*rows), {C.GREEN: 1})
    obs, state, r, _, info = step(state, PICKUP, PICKUP, order=order)
    np.testing.assert_array_equal(r, expected)
    assert info["events"]["coins_collected"] == 2
    assert info["events"]["coins_rewarded"] == sum(expected)
    np.testing.assert_array_equal(state.carrying, np.zeros((2, 3)))
    assert int(state.env.collected[C.GREEN]) == 2 and int(state.env.collected[C.BLUE]) == 1
    green, blue = balls(state.grid, C.GREEN), balls(state.grid, C.BLUE)
    assert len(green) == 1 and len(blue) == 1 and green != blue
    agents = {tuple(p) for p in np.asarray(state.agent_pos).tolist()}
    assert not ({*green, *blue} & agents)


def test_collected_counts_persist_over_steps_and_scoring_follows_them():
    state = start(room(
        "0>AG......",
        "..........",
        "1>AB......",
        "..........",
        ".........."))
    _, state, r, _, _ = step(state, PICKUP, DONE)
    np.testing.assert_array_equal(r, [1, 0])  # green 1
    _, state, r, _, _ = step(state, DONE, PICKUP)
    np.testing.assert_array_equal(r, [0, 1])  # blue 1 ties green 1
    np.testing.assert_array_equal(np.asarray(state.env.collected)[[C.GREEN, C.BLUE]], [1, 1])


def coin_colors(grid):
    """Per env: dict colour -> number of balls, and number of interior grey walls."""
    grid = np.asarray(grid)
    out = []
    for g in grid:
        is_ball = g[..., 0] == C.BALL
        colors, counts = np.unique(g[..., 1][is_ball], return_counts=True)
        walls = ((g[1:-1, 1:-1] == np.array([C.WALL, C.GREY, 0])).all(-1)).sum()
        out.append((dict(zip(colors.tolist(), counts.tolist(), strict=True)), int(walls)))
    return out


def resets(name, n):
    env = jaxja_envs.make(name)
    _, _, reset = compiled(env)
    obs, state = reset(jax.random.split(jax.random.key(11), n))
    assert obs.image.shape == (n, env.num_agents, env.height, env.width, 3)
    for e in range(n):
        pos = np.asarray(state.agent_pos[e])
        assert (np.asarray(state.grid[e])[pos[:, 1], pos[:, 0], 0] == C.EMPTY).all()
    return env, coin_colors(state.grid)


@pytest.mark.parametrize("name,clutter", [("ColorGather", 0), ("ColorGather-Cluttered", 10)])
def test_colours_are_drawn_per_episode_distinct_and_never_red(name, clutter):
    env, episodes = resets(name, 16)
    seen = set()
    for counts, walls in episodes:
        assert len(counts) == env.num_colors == 3
        assert set(counts) <= {C.GREEN, C.BLUE, C.PURPLE, C.YELLOW, C.GREY}
        assert all(n == 3 for n in counts.values())  # coin i gets colours[i % n_colors]
        assert walls == clutter
        seen.add(frozenset(counts))
    assert len(seen) > 1


def test_random_coins_variant_draws_each_colour_count_in_1_to_4():
    _, episodes = resets("ColorGather-RandomCoins", 48)
    values = set()
    for counts, _ in episodes:
        assert len(counts) == 3 and C.RED not in counts
        assert all(1 <= n <= 4 for n in counts.values())
        values |= set(counts.values())
    assert values == {1, 2, 3, 4}


def test_random_colors_variant_draws_2_to_4_colours():
    _, episodes = resets("ColorGather-RandomColors", 48)
    sizes = set()
    for counts, _ in episodes:
        assert 2 <= len(counts) <= 4 and C.RED not in counts
        assert sum(counts.values()) == 9
        assert max(counts.values()) - min(counts.values()) <= 1  # balanced
        sizes.add(len(counts))
    assert sizes == {2, 3, 4}


def test_random_counts_alias_gives_each_coin_a_random_drawn_colour():
    _, episodes = resets("MultiGrid-Color-Gather-RandomCountsColorGatherEnv12x12-12x12-v0", 16)
    unbalanced = 0
    for counts, _ in episodes:
        assert 1 <= len(counts) <= 3 and C.RED not in counts
        assert sum(counts.values()) == 9
        unbalanced += sorted(counts.values()) != [3, 3, 3]
    assert unbalanced > 0
