"""TaskList: the six tasks scripted in and out of order (original-implementation.md 2.4).

0 pick up a key, 1 toggle a door (the key is used up), 2 pick up a ball, 3 toggle a box (it
vanishes), 4 drop the ball, 5 enter the goal (reward 1, then respawn). `extra` is the task
one-hot (7) followed by the carried object's code (3).
"""


import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxja_envs
from jaxja_envs import constants as C
from jaxja_envs.envs.tasklist import TaskListState
from tests.jaxja_envs.helpers import compiled, room

FWD, LEFT, RIGHT, PICKUP, DROP, TOGGLE, DONE = (C.FORWARD, C.LEFT, C.RIGHT, C.PICKUP, C.DROP,
                                                C.TOGGLE, C.DONE)
KEY, BALL, BOX = (C.KEY, C.GREY, 0), (C.BALL, C.PURPLE, 0), (C.BOX, C.GREEN, 0)
NOTHING = (0, 0, 0)




ENV = jaxja_envs.make("TaskList")
SPARSE = jaxja_envs.make("TaskList-Sparse")
STRICT = jaxja_envs.make("TaskList", mistake_penalty=0.5)


def layout(arrow=">"):
    """Agent 0 at (2,2) between a box (up), a ball (left), a key (right) and a locked door
    (down); the goal is at (4,2), agent 1 right below it at (4,3) facing it."""
    return room(
        "..BG........",
        f"AP0{arrow}KEGG....",
        "..LE..1^....",
        "............",
        "............",
        "............")


class Script:
    def __init__(self, env, lay, tasks=None):
        self.env = env
        self.obs, self.state = compiled(env)[0](jax.random.key(0), *lay)
        if tasks is not None:
            self.set_tasks(tasks)
        self.t = 0

    def set_tasks(self, tasks):
        self.state = self.state._replace(env=TaskListState(jnp.array(tasks, jnp.int32)))
        self.obs = self.env.get_obs(self.state)

    def step(self, *actions):
        self.t += 1
        self.obs, self.state, reward, done, info = compiled(self.env)[1](
            jax.random.key(self.t), self.state, jnp.array(actions, jnp.int32),
            jnp.arange(len(actions), dtype=jnp.int32))
        return np.asarray(reward), bool(done), jax.tree.map(np.asarray, info)

    @property
    def tasks(self):
        return np.asarray(self.state.env.task_idx).tolist()

    def cell(self, x, y):
        return tuple(int(v) for v in self.state.grid[y, x])


def extra(task, carried):
    return np.concatenate([np.eye(7)[task], np.asarray(carried, float)]).astype(np.float32)


# (action of agent 0, reward of agent 0 with shaping 1, its task after, what it carries after,
#  the event counted)
IN_ORDER = [
    (PICKUP, 1.0, 1, KEY, "keys_picked"),
    (RIGHT, 0.0, 1, KEY, None),
    (TOGGLE, 1.0, 2, NOTHING, "doors_opened"),  # the locked grey door opens, the key is used
    (RIGHT, 0.0, 2, NOTHING, None),
    (PICKUP, 1.0, 3, BALL, "balls_picked"),
    (RIGHT, 0.0, 3, BALL, None),
    (TOGGLE, 1.0, 4, BALL, "boxes_opened"),  # the (empty) box vanishes
    (DROP, 1.0, 5, NOTHING, "balls_dropped"),  # onto the box's former cell
    (RIGHT, 0.0, 5, NOTHING, None),
    (FWD, 0.0, 5, NOTHING, None),  # onto the key's former cell
    (FWD, 1.0, 6, NOTHING, "goals_reached"),
]


@pytest.mark.parametrize("env,shaping", [(ENV, 1.0), (SPARSE, 0.0)])
def test_every_task_in_order(env, shaping):
    s = Script(env, layout())
    assert s.obs.extra.shape == (2, 10) and s.obs.extra.dtype == jnp.float32
    np.testing.assert_array_equal(s.obs.extra, [extra(0, NOTHING)] * 2)
    total = np.zeros(2)
    for t, (action, r0, task, carried, event) in enumerate(IN_ORDER):
        r, done, info = s.step(action, DONE)
        expected = r0 if event == "goals_reached" else r0 * shaping
        np.testing.assert_array_equal(r, [expected, 0.0], f"step {t}")
        total += r
        assert s.tasks == [task, 0], f"step {t}"
        assert tuple(np.asarray(s.state.carrying[0])) == carried, f"step {t}"
        np.testing.assert_array_equal(s.obs.extra[0], extra(task, carried), f"step {t}")
        np.testing.assert_array_equal(s.obs.extra[1], extra(0, NOTHING), f"step {t}")
        for name, count in info["events"].items():
            want = (name == event) + (name == "tasks_completed" and event is not None)
            assert count == want, f"step {t} {name}"
        assert not done, f"step {t}: one agent finishing does not end the episode"
        if t == 2:
            assert s.cell(2, 3) == (C.DOOR, C.GREY, C.DOOR_OPEN)
        if t == 6:
            assert s.cell(2, 1) == tuple(C.EMPTY_CELL)
        if t == 7:
            assert s.cell(2, 1) == BALL
    np.testing.assert_array_equal(total, [5 * shaping + 1, 0.0])
    # Agent 0 entered the goal and was respawned on an empty cell.
    x, y = np.asarray(s.state.agent_pos[0])
    assert s.cell(x, y) == tuple(C.EMPTY_CELL)
    assert s.cell(4, 2) == (C.GOAL, C.GREEN, 0)
    assert bool(s.state.agent_done[0])
    # Agent 1 (set to task 5) enters the goal: now every agent has finished.
    s.set_tasks([6, 5])
    r, done, info = s.step(DONE, FWD)
    np.testing.assert_array_equal(r, [0.0, 1.0])
    assert done and info["terminated"] and not info["truncated"]
    assert s.tasks == [6, 6]


def test_two_agents_finishing_in_the_same_step_end_the_episode():
    s = Script(ENV, room(
        "............",
        "..0>GG......",
        "....1^......",
        "............",
        "............",
        "............"), tasks=[5, 5])
    r, done, info = s.step(FWD, FWD)
    np.testing.assert_array_equal(r, [1.0, 1.0])
    assert done and info["terminated"] and info["events"]["goals_reached"] == 2


@pytest.mark.parametrize("arrow,action,task,reward,after", [
    ("<", PICKUP, 0, -0.5, BALL),  # the ball at task 0
    ("^", PICKUP, 0, -0.5, BOX),  # any box pickup
    ("^", PICKUP, 3, -0.5, BOX),
    ("^", TOGGLE, 0, -0.5, NOTHING),  # a box toggled before task 3
    (">", PICKUP, 2, -0.5, KEY),  # a key after task 0
    ("<", PICKUP, 4, -0.5, BALL),
    ("v", TOGGLE, 0, 0.0, NOTHING),  # a locked door without a key does not toggle: no mistake
    (">", PICKUP, 0, 0.0, KEY),  # the in-order key: +1 shaping - no penalty
])
def test_out_of_order_mistakes_are_penalised_without_progress(arrow, action, task, reward, after):
    s = Script(STRICT, layout(arrow), tasks=[task, 0])
    r, done, info = s.step(action, DONE)
    ok = reward == 0.0 and action == PICKUP
    np.testing.assert_array_equal(r, [reward + ok, 0.0])
    assert s.tasks == [task + ok, 0]
    assert tuple(np.asarray(s.state.carrying[0])) == after
    assert info["events"]["mistakes"] == (reward != 0)
    np.testing.assert_array_equal(s.obs.extra[0], extra(task + ok, after))
    if action == TOGGLE and arrow == "^":
        assert s.cell(2, 1) == tuple(C.EMPTY_CELL)  # the box opened all the same


def test_toggling_an_unlocked_door_out_of_order_is_a_mistake_and_in_order_counts():
    grid, pos, dirs = layout("v")
    grid = grid.copy()
    grid[3, 2] = (C.DOOR, C.GREY, C.DOOR_CLOSED)  # a closed, unlocked door below agent 0
    s = Script(STRICT, (grid, pos, dirs), tasks=[0, 0])
    r, _, info = s.step(TOGGLE, DONE)
    np.testing.assert_array_equal(r, [-0.5, 0.0])
    assert s.tasks == [0, 0] and info["events"]["mistakes"] == 1
    assert s.cell(2, 3) == (C.DOOR, C.GREY, C.DOOR_OPEN)
    # At task 1 any successful door toggle counts, even closing an open door without a key.
    s.set_tasks([1, 0])
    r, _, info = s.step(TOGGLE, DONE)
    np.testing.assert_array_equal(r, [1.0, 0.0])
    assert s.tasks == [2, 0] and info["events"]["doors_opened"] == 1
    assert s.cell(2, 3) == (C.DOOR, C.GREY, C.DOOR_CLOSED)


@pytest.mark.parametrize("env", [ENV, STRICT])
def test_goal_before_task_5_respawns_without_reward_and_scatters_the_carried_key(env):
    s = Script(env, layout(">"))
    r, _, _ = s.step(PICKUP, DONE)
    np.testing.assert_array_equal(r, [1.0, 0.0])
    s.step(FWD, DONE)
    np.testing.assert_array_equal(s.state.agent_pos[0], [3, 2])
    r, done, info = s.step(FWD, DONE)  # into the goal at task 1
    np.testing.assert_array_equal(r, [0.0, 0.0])
    assert not done and s.tasks == [1, 0]
    assert info["events"]["goals_reached"] == 0 and info["events"]["mistakes"] == 0
    assert tuple(np.asarray(s.state.carrying[0])) == NOTHING
    grid = np.asarray(s.state.grid)
    keys = np.argwhere((grid == np.array(KEY)).all(-1))
    assert len(keys) == 1  # the key is back in the room
    x, y = np.asarray(s.state.agent_pos[0])
    assert tuple(grid[y, x]) == tuple(C.EMPTY_CELL) and (x, y) != (4, 2)
    assert (keys[0][1], keys[0][0]) != (x, y)
    np.testing.assert_array_equal(s.obs.extra[0], extra(1, NOTHING))


@pytest.mark.parametrize("name,agents", [("TaskList", 2), ("TaskList-Sparse", 2),
                                         ("TaskList-Experts", 3),
                                         ("MultiGrid-TaskList-8x8-Minigrid-v0", 1)])
def test_reset_layout_has_one_of_each_object_per_agent(name, agents):
    env = jaxja_envs.make(name)
    assert env.num_agents == agents
    obs, state = compiled(env)[2](jax.random.split(jax.random.key(1), 4))
    assert obs.extra.shape == (4, agents, 10)
    np.testing.assert_array_equal(obs.extra, np.broadcast_to(extra(0, NOTHING), (4, agents, 10)))
    for e in range(4):
        grid = np.asarray(state.grid[e])
        for code, n in [((C.GOAL, C.GREEN, 0), 1), ((C.DOOR, C.GREY, C.DOOR_LOCKED), agents),
                        (KEY, agents), (BALL, agents), (BOX, agents)]:
            assert (grid == np.array(code)).all(-1).sum() == n, (name, code)
        pos = np.asarray(state.agent_pos[e])
        assert (grid[pos[:, 1], pos[:, 0], 0] == C.EMPTY).all()
