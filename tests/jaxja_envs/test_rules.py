"""The per-action rules of rules.py on their own (pure functions of cells), with and without
jit (chex.variants). The engine's per-action tests cover them through `step`."""

import chex
import jax.numpy as jnp
import numpy as np
import pytest

from jaxja_envs import constants as C
from jaxja_envs import rules
from jaxja_envs.types import EnvState

KEY_RED = np.array([C.KEY, C.RED, 0], np.uint8)
NOTHING = np.zeros(3, np.uint8)


def state_facing(cell, others=()):
    """Agent 0 at (1, 1) facing right at `cell`; other agents at `others` (x, y)."""
    grid = np.tile(C.EMPTY_CELL, (3, 4, 1))
    grid[1, 2] = cell
    pos = np.array([(1, 1), *others], np.int32)
    return EnvState(grid=jnp.asarray(grid), agent_pos=jnp.asarray(pos),
                    agent_dir=jnp.zeros(len(pos), jnp.int32),
                    carrying=jnp.zeros((len(pos), 3), jnp.uint8), step_count=jnp.int32(0),
                    agent_done=jnp.zeros(len(pos), bool), env=())


def decide(cell, action, carry=NOTHING, others=(), consumable=False, exits=True):
    front = rules.look_ahead(state_facing(cell, others), jnp.int32(0))
    d = rules.decide(jnp.int32(action), front, jnp.asarray(carry), jnp.bool_(consumable), exits)
    return front, d


def flags(d):
    return {k: bool(v) for k, v in d._asdict().items() if bool(v)}


class RulesTest(chex.TestCase):
    @chex.variants(with_jit=True, without_jit=True)
    def test_look_ahead(self):
        look = self.variant(rules.look_ahead)
        front = look(state_facing(KEY_RED), jnp.int32(0))
        chex.assert_trees_all_equal(front.target, jnp.array([2, 1], jnp.int32))
        assert int(front.index) == 1 * 4 + 2 and not bool(front.blocked)
        np.testing.assert_array_equal(front.cell, KEY_RED)
        blocked = look(state_facing(C.EMPTY_CELL, others=[(2, 1)]), jnp.int32(0))
        assert bool(blocked.blocked)

    @chex.variants(with_jit=True, without_jit=True)
    def test_off_the_grid_is_a_wall_and_writes_drop(self):
        st = state_facing(C.EMPTY_CELL)._replace(agent_pos=jnp.array([[3, 1]], jnp.int32))
        front = self.variant(rules.look_ahead)(st, jnp.int32(0))
        np.testing.assert_array_equal(front.cell, C.WALL_CELL)
        assert int(front.index) == 3 * 4  # H * W: out of range, so the write is dropped


@pytest.mark.parametrize("cell, action, carry, expected", [
    (C.EMPTY_CELL, C.FORWARD, NOTHING, {"forward_ok", "move"}),
    (C.WALL_CELL, C.FORWARD, NOTHING, {"forward_ok"}),
    (KEY_RED, C.PICKUP, NOTHING, {"pick"}),
    (KEY_RED, C.PICKUP, KEY_RED, set()),  # hands full
    (C.EMPTY_CELL, C.DROP, KEY_RED, {"drop"}),
    (KEY_RED, C.DROP, KEY_RED, set()),  # only onto an empty cell
    ((C.DOOR, C.RED, C.DOOR_LOCKED), C.TOGGLE, KEY_RED, {"unlock"}),
    ((C.DOOR, C.BLUE, C.DOOR_LOCKED), C.TOGGLE, KEY_RED, set()),  # the key's colour must match
    ((C.DOOR, C.RED, C.DOOR_CLOSED), C.TOGGLE, NOTHING, {"flip"}),
    ((C.DOOR, C.RED, C.DOOR_OPEN), C.FORWARD, NOTHING, {"forward_ok", "move"}),
    ((C.BOX, C.GREEN, 0), C.TOGGLE, NOTHING, {"open_box"}),
    ((C.GOAL, C.GREEN, 0), C.FORWARD, NOTHING, {"forward_ok", "goal"}),
    ((C.LAVA, C.RED, 0), C.FORWARD, NOTHING, {"forward_ok", "lava"}),
    (C.EMPTY_CELL, C.LEFT, NOTHING, set()),
    (C.EMPTY_CELL, C.DONE, NOTHING, set()),
])
def test_decide_per_action(cell, action, carry, expected):
    _, d = decide(np.asarray(cell, np.uint8), action, np.asarray(carry, np.uint8))
    assert set(flags(d)) == expected


def test_goal_and_lava_block_without_exits_and_agents_block_everything():
    _, d = decide(np.array([C.GOAL, C.GREEN, 0], np.uint8), C.FORWARD, exits=False)
    assert set(flags(d)) == {"forward_ok"}
    for action in (C.FORWARD, C.PICKUP, C.TOGGLE):
        _, d = decide(KEY_RED, action, others=[(2, 1)])
        assert flags(d) == {}


def test_consumables_are_stepped_onto_and_consumed_not_picked():
    stag = np.array([C.BOX, C.GREEN, 0], np.uint8)
    _, d = decide(stag, C.FORWARD, consumable=True)
    assert set(flags(d)) == {"forward_ok", "move", "consume"}
    _, d = decide(stag, C.PICKUP, consumable=True)
    assert flags(d) == {}


@pytest.mark.parametrize("cell, action, carry, after, carried", [
    (KEY_RED, C.PICKUP, NOTHING, C.EMPTY_CELL, KEY_RED),
    (C.EMPTY_CELL, C.DROP, KEY_RED, KEY_RED, NOTHING),
    ((C.DOOR, C.RED, C.DOOR_LOCKED), C.TOGGLE, KEY_RED, (C.DOOR, C.RED, C.DOOR_OPEN), KEY_RED),
    ((C.DOOR, C.RED, C.DOOR_OPEN), C.TOGGLE, NOTHING, (C.DOOR, C.RED, C.DOOR_CLOSED), NOTHING),
    ((C.BOX, C.GREEN, C.box_contents_code(C.KEY, C.BLUE)), C.TOGGLE, NOTHING,
     (C.KEY, C.BLUE, 0), NOTHING),
    ((C.BOX, C.GREEN, 0), C.TOGGLE, NOTHING, C.EMPTY_CELL, NOTHING),
])
def test_cells_after_the_action(cell, action, carry, after, carried):
    cell, carry = np.asarray(cell, np.uint8), np.asarray(carry, np.uint8)
    front, d = decide(cell, action, carry)
    np.testing.assert_array_equal(rules.front_after(front.cell, jnp.asarray(carry), d), after)
    np.testing.assert_array_equal(rules.carried_after(front.cell, jnp.asarray(carry), d),
                                  carried)


def test_turns_and_direction_vectors():
    d = jnp.arange(4)
    np.testing.assert_array_equal(rules.turn(d, C.LEFT), [3, 0, 1, 2])
    np.testing.assert_array_equal(rules.turn(d, C.RIGHT), [1, 2, 3, 0])
    np.testing.assert_array_equal(rules.turn(d, C.FORWARD), d)
    np.testing.assert_array_equal(rules.direction_vector(d), C.DIR_TO_VEC)


def test_add_counts_adds_only_the_named_events():
    counts = {"a": jnp.int32(1), "b": jnp.int32(2)}
    out = rules.add_counts(counts, a=jnp.bool_(True))
    assert (int(out["a"]), int(out["b"])) == (2, 2)
    with pytest.raises(KeyError):
        rules.add_counts(counts, c=1)
