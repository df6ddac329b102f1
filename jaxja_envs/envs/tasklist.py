"""TaskList: six tasks in order, per agent: pick up a key, open a door (the key is used up),
pick up a ball, open a box, drop the ball, reach the goal.

Each in-order task gives `reward_shaping` (the goal gives 1); out-of-order key or ball pickups,
picking up a box, and door or box toggles out of order give -`mistake_penalty`. Any successful
door toggle counts as task 1 (the original's rule). Walking into the goal before task 5 respawns
the agent without reward. The episode ends when every agent has finished. Objects are shared:
the layout has one door, key, ball and box per agent, any agent may use any of them.
"""

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxja_envs import cells, rules
from jaxja_envs import constants as C
from jaxja_envs.engine import MultiGridEnv, check_range

GOAL = np.array([C.GOAL, C.GREEN, 0], np.uint8)
PER_AGENT = np.array([[C.DOOR, C.GREY, C.DOOR_LOCKED], [C.KEY, C.GREY, 0],
                      [C.BALL, C.PURPLE, 0], [C.BOX, C.GREEN, 0]], np.uint8)
NUM_TASKS = 6
TASK_NAMES = ("pickup key", "open door", "pickup ball", "open box", "drop ball", "reach goal")


class TaskListState(NamedTuple):
    task_idx: jax.Array  # int32[A] in 0..6 (6: finished)


@dataclasses.dataclass(frozen=True)
class TaskList(MultiGridEnv):
    size: int = 8
    num_agents: int = 2
    max_steps: int = 250
    reward_shaping: float = 1.0
    mistake_penalty: float = 0.0

    event_names = ("keys_picked", "doors_opened", "balls_picked", "boxes_opened",
                   "balls_dropped", "goals_reached", "tasks_completed", "mistakes")
    extra_dim = NUM_TASKS + 1 + 3  # task one-hot, carried object code

    def validate(self) -> None:
        check_range("reward_shaping", self.reward_shaping, 0.0)
        check_range("mistake_penalty", self.mistake_penalty, 0.0)
        super().validate()

    def layout_cells(self) -> dict[str, tuple[int, int]]:
        # each agent brings a door, a key, a ball and a box; one goal for all
        return {"num_agents": (self.num_agents, 5), "goal": (1, 1)}

    def _layout(self, seed):
        return self.place(seed, np.concatenate([GOAL[None], np.tile(PER_AGENT,
                                                                    (self.num_agents, 1))]))

    def _init_env(self, seed, state):
        return TaskListState(task_idx=jnp.zeros((self.num_agents,), jnp.int32))

    def _on_act(self, state, a, ev, reward, counts):
        task = cells.read(state.env.task_idx, a)
        mine = cells.onehot(a, self.num_agents)
        picked, dropped, front = ev.picked[0], ev.dropped[0], ev.front[0]
        toggled = ev.toggled
        key_ok = (picked == C.KEY) & (task == 0)
        door_ok = toggled & (front == C.DOOR) & (task == 1)
        ball_ok = (picked == C.BALL) & (task == 2)
        box_ok = toggled & (front == C.BOX) & (task == 3)
        drop_ok = (dropped == C.BALL) & (task == 4)
        goal_ok = ev.forward_ok & (front == C.GOAL) & (task == 5)
        mistake = (((picked != C.UNSEEN) & ~key_ok & ~ball_ok)
                   | (toggled & (front == C.DOOR) & ~door_ok)
                   | (toggled & (front == C.BOX) & ~box_ok))
        shaped = key_ok | door_ok | ball_ok | box_ok | drop_ok
        done = shaped | goal_ok
        reward = reward + mine * (self.reward_shaping * shaped + 1.0 * goal_ok
                                  - self.mistake_penalty * mistake)
        carrying = jnp.where(door_ok & mine[:, None], jnp.uint8(0), state.carrying)
        env = TaskListState(state.env.task_idx + mine * done)
        counts = rules.add_counts(
            counts, keys_picked=key_ok, doors_opened=door_ok, balls_picked=ball_ok,
            boxes_opened=box_ok, balls_dropped=drop_ok, goals_reached=goal_ok,
            tasks_completed=done, mistakes=mistake)
        return state._replace(carrying=carrying, env=env), reward, counts

    def _end_step(self, seed, state, reward, counts):
        return state, reward, jnp.all(state.env.task_idx == NUM_TASKS), counts

    def extra_bounds(self):
        """Task one-hot in [0, 1]; the carried object's code: type 0 (nothing) to 7 (key 5,
        ball 6, box 7 are the objects agents pick up), colour 0..5, state 0 (a box's contents
        are hidden, as in the image)."""
        low = np.zeros(self.extra_dim, np.float32)
        high = np.array([1.0] * (NUM_TASKS + 1) + [C.BOX, C.NUM_COLORS - 1, 0], np.float32)
        return low, high

    def _extra(self, state):
        onehot = jax.nn.one_hot(state.env.task_idx, NUM_TASKS + 1, dtype=jnp.float32)
        carried = state.carrying.astype(jnp.float32)
        carried = jnp.where((state.carrying[:, :1] == C.BOX) & (jnp.arange(3) == 2), 0.0,
                            carried)
        return jnp.concatenate([onehot, carried], -1)
