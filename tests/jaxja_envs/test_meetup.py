"""Meetup: scripted scenarios with exact rewards and termination (original-implementation.md 2.1).

Layouts are hand-built with `from_ascii` inside a wall ring and driven with `step_in_order`, so
every reward below is worked out by hand from Manhattan distances.
"""


import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxja_envs
from jaxja_envs import constants as C
from tests.jaxja_envs.helpers import compiled, room

FWD, LEFT, RIGHT, DONE = C.FORWARD, C.LEFT, C.RIGHT, C.DONE
IN_ORDER = (0, 1)




# Size 7: interior x, y in 1..5. Size 6: interior 1..4.
ENV2 = jaxja_envs.make("Meetup", size=7, num_agents=2, num_landmarks=2)
ENV3 = jaxja_envs.make("Meetup", size=6, num_agents=3, num_landmarks=2)
SHORT = jaxja_envs.make("Meetup", size=7, num_agents=2, num_landmarks=2, max_steps=3)


class Script:
    """Drives one env from a layout; `step` returns (reward, done, info) as numpy/python."""

    def __init__(self, env, layout, seed=0):
        self.env = env
        self.reset_to, self.step_fn, _ = compiled(env)
        self.obs, self.state = self.reset_to(jax.random.key(seed), *layout)
        self.t = 0

    def step(self, *actions, order=None):
        order = tuple(range(self.env.num_agents)) if order is None else order
        self.t += 1
        self.obs, self.state, reward, done, info = self.step_fn(
            jax.random.key(100 + self.t), self.state, jnp.array(actions, jnp.int32),
            jnp.array(order, jnp.int32))
        return np.asarray(reward), bool(done), jax.tree.map(np.asarray, info)


def test_reward_is_decrease_of_distance_to_target():
    s = Script(ENV2, room(
        "........1v",
        "..........",
        "0>..LR....",
        "..........",
        ".........."))
    env = s.state.env
    np.testing.assert_array_equal(env.landmark_pos[0], [3, 3])
    np.testing.assert_array_equal(env.landmark_valid, [True, False])  # one landmark of K=2
    np.testing.assert_array_equal(env.past_dist, [2, 4])
    r, done, info = s.step(FWD, FWD)  # a0 (1,3)->(2,3): 2->1; a1 (5,1)->(5,2): 4->3
    np.testing.assert_array_equal(r, [1.0, 1.0])
    assert r.dtype == np.float32
    r, done, _ = s.step(FWD, RIGHT)  # a0 blocked by the landmark; a1 turns (now facing left)
    np.testing.assert_array_equal(r, [0.0, 0.0])
    np.testing.assert_array_equal(s.state.agent_pos[0], [2, 3])
    r, _, _ = s.step(LEFT, FWD)  # a0 turns up; a1 (5,2)->(4,2): 3->2
    np.testing.assert_array_equal(r, [0.0, 1.0])
    r, done, info = s.step(FWD, DONE)  # a0 (2,3)->(2,2): 1->2
    np.testing.assert_array_equal(r, [-1.0, 0.0])
    assert not done and not info["terminated"] and not info["truncated"]
    assert info["events"]["meetings"] == 0
    np.testing.assert_array_equal(s.state.env.past_dist, [2, 2])


# L0 = (1,1) is first in row-major order, L1 = (5,4). Summed distances tie at 8: target 0.
SWITCH = (
    "LR1>......",
    "..........",
    "..........",
    "........LR",
    "......0>..")


def test_tie_goes_to_lowest_index_in_row_major_order():
    s = Script(ENV2, room(*SWITCH))
    env = s.state.env
    np.testing.assert_array_equal(env.landmark_pos, [[1, 1], [5, 4]])
    assert int(env.target) == 0
    np.testing.assert_array_equal(env.past_dist, [7, 1])
    # The same geometry upside down: now (5,2) is read first, and the tie selects it.
    s = Script(ENV2, room(*reversed([
        "LR1^......",
        "..........",
        "..........",
        "........LR",
        "......0^.."])))
    env = s.state.env
    np.testing.assert_array_equal(env.landmark_pos, [[5, 2], [1, 5]])
    assert int(env.target) == 0
    np.testing.assert_array_equal(env.past_dist, [2, 6])


def test_target_switch_gives_large_rewards_also_to_agents_that_did_not_move():
    s = Script(ENV2, room(*SWITCH))
    # a0 (4,5)->(5,5): to L0 8, to L1 1. Sums: L0 8+1=9, L1 1+6=7 -> target switches to L1.
    r, done, _ = s.step(FWD, DONE)
    assert int(s.state.env.target) == 1
    np.testing.assert_array_equal(r, [7 - 1, 1 - 6])  # a1 did not move and gets -5
    assert not done
    np.testing.assert_array_equal(s.state.env.past_dist, [1, 6])
    r, _, _ = s.step(LEFT, DONE)  # nobody moves, target stays: 0
    np.testing.assert_array_equal(r, [0.0, 0.0])
    assert int(s.state.env.target) == 1


def test_selection_is_by_summed_distance_not_by_the_nearest_agent():
    # a0 is next to L1 (5,5), but L0 (2,2) has the least sum: 5+2 < 1+8.
    s = Script(ENV2, room(
        "1>........",
        "..LR......",
        "..........",
        "........0^",
        "........LR"))
    assert int(s.state.env.target) == 0
    np.testing.assert_array_equal(s.state.env.past_dist, [5, 2])
    r, _, _ = s.step(FWD, DONE)  # a0 (5,4)->(5,3): away from L1 but closer to L0 (5 -> 4)
    np.testing.assert_array_equal(r, [1.0, 0.0])
    assert int(s.state.env.target) == 0


def test_meeting_pays_everyone_and_terminates():
    s = Script(ENV2, room(
        "..........",
        "..........",
        "..0>LR....",
        "..........",
        "....1^...."))
    np.testing.assert_array_equal(s.state.env.past_dist, [1, 2])
    r, done, info = s.step(DONE, FWD)  # a1 (3,5)->(3,4): adjacent, as is a0
    np.testing.assert_array_equal(r, [0 + 1, 1 + 1])
    assert done and info["terminated"] and not info["truncated"]
    assert info["events"]["meetings"] == 1


def test_agents_next_to_different_landmarks_do_not_meet():
    s = Script(ENV2, room(
        "..........",
        "0>LR......",
        "..........",
        "......LR1<",
        ".........."))
    r, done, info = s.step(DONE, DONE)
    np.testing.assert_array_equal(r, [0.0, 0.0])
    assert not done and info["events"]["meetings"] == 0


def test_three_agents_meet_around_a_free_landmark():
    s = Script(ENV3, room(
        "..2v....",
        "........",
        "0>LR1<..",
        "........"))
    r, done, info = s.step(DONE, DONE, FWD)  # a2 (2,1)->(2,2), above the landmark
    np.testing.assert_array_equal(r, [1.0, 1.0, 2.0])
    assert done and info["terminated"] and info["events"]["meetings"] == 1


def test_landmark_with_fewer_free_neighbours_than_agents_cannot_host_a_meeting():
    # A corner landmark has two free neighbours: a0 and a1 hold them, a2 can never be adjacent.
    s = Script(ENV3, room(
        "LR0>....",
        "1v2v....",
        "........",
        "........"))
    np.testing.assert_array_equal(s.state.env.past_dist, [1, 1, 2])
    r, done, _ = s.step(DONE, DONE, FWD)  # a2 (2,2)->(2,3)
    np.testing.assert_array_equal(r, [0.0, 0.0, -1.0])
    assert not done
    r, done, _ = s.step(DONE, DONE, LEFT)
    assert not done
    r, done, _ = s.step(FWD, DONE, DONE)  # a0 faces right: (2,1)->(3,1), leaving its spot
    np.testing.assert_array_equal(r, [-1.0, 0.0, 0.0])
    assert not done
    for actions in [(DONE, DONE, LEFT), (DONE, DONE, FWD), (DONE, DONE, LEFT),
                    (DONE, DONE, FWD), (DONE, DONE, FWD)]:
        r, done, info = s.step(*actions)
        assert not done and info["events"]["meetings"] == 0
    assert np.abs(s.state.agent_pos - np.array([1, 1])).sum(-1).sum() > 3


def test_time_out_is_a_truncation():
    s = Script(SHORT, room(*SWITCH))
    for t in range(1, 4):
        r, done, info = s.step(LEFT, DONE)
        np.testing.assert_array_equal(r, [0.0, 0.0])
        assert done == (t == 3)
        assert bool(info["truncated"]) == (t == 3)
        assert not info["terminated"]
    assert int(s.state.step_count) == 3


def test_meeting_on_the_last_step_is_a_termination_not_a_truncation():
    s = Script(SHORT, room(
        "..........",
        "..........",
        "..0>LR....",
        "..........",
        "....1^...."))
    s.step(DONE, DONE)
    s.step(DONE, DONE)
    r, done, info = s.step(DONE, FWD)
    np.testing.assert_array_equal(r, [1.0, 2.0])
    assert done and info["terminated"] and not info["truncated"]


def test_acting_order_does_not_matter_without_contention():
    base = room(*SWITCH)
    rewards = []
    for order in [(0, 1), (1, 0)]:
        s = Script(ENV2, base)
        rewards.append(s.step(FWD, DONE, order=order)[0])
    np.testing.assert_array_equal(rewards[0], rewards[1])


@pytest.mark.parametrize("name,landmarks,clutter", [
    ("Meetup", 3, 0), ("Meetup-SingleTarget", 1, 0), ("Meetup-MultiTarget", 5, 0),
    ("Meetup-Cluttered", 3, 10)])
def test_variant_counts_after_reset(name, landmarks, clutter):
    env = jaxja_envs.make(name)
    assert env.num_landmarks == landmarks and env.num_clutter == clutter
    _, _, reset = compiled(env)
    obs, state = reset(jax.random.split(jax.random.key(3), 6))
    grid = np.asarray(state.grid)
    inner = grid[:, 1:-1, 1:-1]
    is_landmark = (inner == np.array([C.DOOR, C.RED, C.DOOR_LOCKED])).all(-1)
    is_wall = (inner == np.array([C.WALL, C.GREY, 0])).all(-1)
    np.testing.assert_array_equal(is_landmark.sum((1, 2)), landmarks)
    np.testing.assert_array_equal(is_wall.sum((1, 2)), clutter)
    np.testing.assert_array_equal(obs.image.shape, (6, 3, 12, 12, 3))
    for e in range(6):
        pos = np.asarray(state.agent_pos[e])
        assert len({tuple(p) for p in pos.tolist()}) == 3
        assert (grid[e, pos[:, 1], pos[:, 0], 0] == C.EMPTY).all()
        lpos = np.asarray(state.env.landmark_pos[e])
        assert state.env.landmark_valid[e].all()
        assert sorted(map(tuple, lpos.tolist())) == sorted(
            (x + 1, y + 1) for y, x in zip(*np.nonzero(is_landmark[e]), strict=True))
        dist = np.abs(pos[:, None] - lpos[None]).sum(-1)
        target = int(np.argmin(dist.sum(0)))
        assert int(state.env.target[e]) == target
        np.testing.assert_array_equal(state.env.past_dist[e], dist[:, target])


def test_reset_shuffles_landmarks_but_reset_to_reads_row_major():
    env = jaxja_envs.make("Meetup-MultiTarget")
    reset_to, _, reset = compiled(env)
    _, state = reset(jax.random.split(jax.random.key(5), 6))
    orders = []
    for e in range(6):
        lpos = np.asarray(state.env.landmark_pos[e])
        row_major = sorted(lpos.tolist(), key=lambda p: (p[1], p[0]))
        orders.append(lpos.tolist() == row_major)
        pos = np.asarray(state.agent_pos[e])
        _, again = reset_to(jax.random.key(0), state.grid[e], pos, state.agent_dir[e])
        np.testing.assert_array_equal(again.env.landmark_pos, row_major)
    assert not all(orders)
