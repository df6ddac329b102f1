"""The engine's rules, action by action, on hand-built layouts (navix's test_actions style).

Every test builds a small map with `from_ascii`, starts it with `reset_to` and takes one or a
few steps with `step_in_order` (one jitted step per env, reused by every test). Maps are 5x5:
two characters a cell (see jaxja_envs.layout), `..` empty, `WE` grey wall, agent `0>` etc.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.experimental import checkify

import jaxja_envs
from jaxja_envs import constants as C
from jaxja_envs import rng
from jaxja_envs.engine import MultiGridEnv
from jaxja_envs.envs import Empty
from tests.jaxja_envs.helpers import FAST

ENV1 = Empty(size=5, num_agents=1, goal=False)  # competitive: the episode ends at a goal
ENV2 = Empty(size=5, num_agents=2, goal=False)  # not competitive
ENV3 = Empty(size=6, num_agents=3, goal=False)
EMPTY = (C.EMPTY, 0, 0)
NOTHING = (0, 0, 0)  # carrying nothing
KEY_BLUE = (C.KEY, C.BLUE, 0)
BOX_WITH_BLUE_KEY = (C.BOX, C.RED, C.KEY * 8 + C.BLUE)

# Agent 0 at (1, 2) facing right; the cell in front of it, (2, 2), is `XX`.
FRONT_MAP = """
WEWEWEWEWE
WE......WE
WE0>XX..WE
WE......WE
WEWEWEWEWE
"""
FRONT = (2, 2)  # (x, y)

CELLS = {
    "empty": ("..", EMPTY), "wall": ("WE", (C.WALL, C.GREY, 0)),
    "floor": ("FB", (C.FLOOR, C.BLUE, 0)),
    "open door": ("__", (C.DOOR, C.RED, C.DOOR_OPEN)),
    "closed door": ("DR", (C.DOOR, C.RED, C.DOOR_CLOSED)),
    "locked door": ("LB", (C.DOOR, C.BLUE, C.DOOR_LOCKED)),
    "key": ("KR", (C.KEY, C.RED, 0)), "ball": ("AG", (C.BALL, C.GREEN, 0)),
    "box": ("BY", (C.BOX, C.YELLOW, 0)), "goal": ("GG", (C.GOAL, C.GREEN, 0)),
    "lava": ("VR", (C.LAVA, C.RED, 0)),
}


@functools.cache
def stepper(env):
    return jax.jit(env.step_in_order, compiler_options=FAST)


def start(env, text, carrying=None, step_count=0, cells=None):
    """reset_to on a map; `cells` overrides grid cells {(x, y): code} (e.g. under agents)."""
    grid, pos, dirs = jaxja_envs.from_ascii(text)
    for (x, y), code in (cells or {}).items():
        grid[y, x] = code
    _, state = env.reset_to(jax.random.key(0), grid, pos, dirs)
    if carrying is not None:
        state = state._replace(carrying=jnp.asarray(carrying, jnp.uint8).reshape(-1, 3))
    return state._replace(step_count=jnp.int32(step_count))


def step(env, state, actions, order=None, key=0):
    order = np.arange(env.num_agents) if order is None else order
    out = stepper(env)(jax.random.key(key), state, jnp.asarray(actions, jnp.int32),
                       jnp.asarray(order, jnp.int32))
    return jax.tree.map(np.asarray, out)


def front_state(name_or_code, env=ENV1, **kw):
    code = CELLS[name_or_code][0] if name_or_code in CELLS else ".."
    state = start(env, FRONT_MAP.replace("XX", code), **kw)
    if name_or_code not in CELLS:  # an explicit (type, colour, state) code
        state = state._replace(grid=state.grid.at[FRONT[1], FRONT[0]].set(
            jnp.asarray(name_or_code, jnp.uint8)))
    return state


def cell(state, xy):
    return tuple(int(v) for v in np.asarray(state.grid)[xy[1], xy[0]])


def assert_unchanged(before, after, but=()):
    """Every field equal, step_count one more (and the fields in `but` not compared)."""
    before = jax.tree.map(np.asarray, before)
    for name in ("grid", "agent_pos", "agent_dir", "carrying", "agent_done"):
        if name not in but:
            np.testing.assert_array_equal(getattr(after, name), getattr(before, name), name)
    assert int(after.step_count) == int(before.step_count) + 1


@pytest.mark.parametrize("name", list(CELLS))
def test_map_cells_parse_to_their_codes(name):
    state = front_state(name)
    assert cell(state, FRONT) == CELLS[name][1]
    assert state.agent_pos.tolist() == [[1, 2]] and state.agent_dir.tolist() == [0]
    assert cell(state, (1, 2)) == EMPTY  # agents are not written into the grid


# ----- turns ---------------------------------------------------------------------------------
@pytest.mark.parametrize("d", range(4))
@pytest.mark.parametrize("action,turn", [(C.LEFT, -1), (C.RIGHT, 1)])
def test_turns_all_directions(d, action, turn):
    state = front_state("empty")
    state = state._replace(agent_dir=jnp.asarray([d], jnp.int32))
    _, new, reward, done, _ = step(ENV1, state, [action])
    assert int(new.agent_dir[0]) == (d + turn) % 4
    assert_unchanged(state, new, but=("agent_dir",))
    assert reward.tolist() == [0.0] and not done


def test_four_lefts_and_four_rights_come_back():
    state = front_state("empty")
    dirs = []
    for action in [C.LEFT] * 4 + [C.RIGHT] * 4:
        _, state, *_ = step(ENV1, state, [action])
        dirs.append(int(state.agent_dir[0]))
    assert dirs == [3, 2, 1, 0, 1, 2, 3, 0]


# ----- forward -------------------------------------------------------------------------------
@pytest.mark.parametrize("name,moves", [
    ("empty", True), ("floor", True), ("open door", True), ("wall", False),
    ("closed door", False), ("locked door", False), ("key", False), ("ball", False),
    ("box", False), (BOX_WITH_BLUE_KEY, False)])
def test_forward(name, moves):
    state = front_state(name)
    _, new, reward, done, _ = step(ENV1, state, [C.FORWARD])
    assert new.agent_pos.tolist() == [[2, 2] if moves else [1, 2]]
    assert_unchanged(state, new, but=("agent_pos",))  # the grid too: doors stay open, etc.
    assert reward.tolist() == [0.0] and not done


def test_forward_through_an_open_door_and_on():
    state = front_state("open door")
    for x in (2, 3):
        _, state, *_ = step(ENV1, state, [C.FORWARD])
        assert state.agent_pos.tolist() == [[x, 2]]
    _, state, *_ = step(ENV1, state, [C.FORWARD])  # wall at x = 4
    assert state.agent_pos.tolist() == [[3, 2]]
    assert cell(state, FRONT) == CELLS["open door"][1]


def test_forward_blocked_by_another_agent():
    state = start(ENV2, FRONT_MAP.replace("XX..", "1>WE"))
    # agent 1 at (2, 2) cannot move (a wall at (3, 2)); agent 0 is blocked by agent 1
    assert cell(state, (3, 2)) == CELLS["wall"][1]
    for order in ([0, 1], [1, 0]):
        _, new, *_ = step(ENV2, state, [C.FORWARD, C.FORWARD], order)
        assert new.agent_pos.tolist() == [[1, 2], [2, 2]]
        assert_unchanged(state, new)


def test_forward_blocked_by_an_agent_standing_in_an_open_door():
    state = start(ENV2, FRONT_MAP.replace("XX", "1^"),
                  cells={FRONT: CELLS["open door"][1]})
    _, new, *_ = step(ENV2, state, [C.FORWARD, C.DONE])
    assert new.agent_pos.tolist() == [[1, 2], [2, 2]]
    assert_unchanged(state, new)


# ----- pickup --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["key", "ball", "box", BOX_WITH_BLUE_KEY])
def test_pickup(name):
    state = front_state(name)
    code = cell(state, FRONT)
    _, new, reward, done, _ = step(ENV1, state, [C.PICKUP])
    assert new.carrying.tolist() == [list(code)]  # a box keeps its contents
    assert cell(new, FRONT) == EMPTY
    assert_unchanged(state, new, but=("carrying", "grid"))
    assert reward.tolist() == [0.0] and not done


@pytest.mark.parametrize("name", ["empty", "wall", "floor", "open door", "closed door",
                                  "locked door", "goal", "lava"])
def test_pickup_of_what_cannot_be_picked_up_fails(name):
    state = front_state(name)
    _, new, *_ = step(ENV1, state, [C.PICKUP])
    assert_unchanged(state, new)
    assert new.carrying.tolist() == [[0, 0, 0]]


@pytest.mark.parametrize("name", ["key", "ball", "box"])
def test_pickup_with_full_pocket_fails(name):
    state = front_state(name, carrying=KEY_BLUE)
    _, new, *_ = step(ENV1, state, [C.PICKUP])
    assert_unchanged(state, new)
    assert new.carrying.tolist() == [list(KEY_BLUE)]


def test_pickup_of_an_agent_fails():
    state = start(ENV2, FRONT_MAP.replace("XX", "1<"))
    _, new, *_ = step(ENV2, state, [C.PICKUP, C.DONE])
    assert_unchanged(state, new)
    assert new.carrying.tolist() == [[0, 0, 0], [0, 0, 0]]


# ----- drop ----------------------------------------------------------------------------------
@pytest.mark.parametrize("carried", [KEY_BLUE, (C.BALL, C.GREEN, 0), BOX_WITH_BLUE_KEY])
def test_drop_onto_empty(carried):
    state = front_state("empty", carrying=carried)
    obs, new, *_ = step(ENV1, state, [C.DROP])
    assert cell(new, FRONT) == carried
    assert new.carrying.tolist() == [[0, 0, 0]]
    assert_unchanged(state, new, but=("carrying", "grid"))
    shown = tuple(int(v) for v in obs.image[0, FRONT[1], FRONT[0]])
    assert shown == (carried[0], carried[1], 0)  # a box's contents are not shown


@pytest.mark.parametrize("name", ["key", "ball", "box", "wall", "floor", "open door",
                                  "closed door", "goal", "lava"])
def test_drop_onto_an_object_fails(name):
    state = front_state(name, carrying=KEY_BLUE)
    _, new, *_ = step(ENV1, state, [C.DROP])
    assert_unchanged(state, new)
    assert new.carrying.tolist() == [list(KEY_BLUE)]


def test_drop_onto_an_agent_fails():
    state = start(ENV2, FRONT_MAP.replace("XX", "1v"), carrying=[KEY_BLUE, NOTHING])
    _, new, *_ = step(ENV2, state, [C.DROP, C.DONE])
    assert_unchanged(state, new)
    assert cell(new, FRONT) == EMPTY and new.carrying[0].tolist() == list(KEY_BLUE)


def test_drop_with_nothing_carried_does_nothing():
    state = front_state("empty")
    _, new, *_ = step(ENV1, state, [C.DROP])
    assert_unchanged(state, new)
    assert cell(new, FRONT) == EMPTY


def test_pickup_then_drop_round_trip():
    state = front_state(BOX_WITH_BLUE_KEY)
    _, state, *_ = step(ENV1, state, [C.PICKUP])
    _, state, *_ = step(ENV1, state, [C.RIGHT])
    _, state, *_ = step(ENV1, state, [C.DROP])  # onto (1, 3)
    assert cell(state, (1, 3)) == BOX_WITH_BLUE_KEY and cell(state, FRONT) == EMPTY
    _, state, *_ = step(ENV1, state, [C.TOGGLE])  # the dropped box still holds its key
    assert cell(state, (1, 3)) == KEY_BLUE


# ----- toggle --------------------------------------------------------------------------------
def test_toggle_locked_door_with_the_right_key_opens_it_and_keeps_the_key():
    state = front_state("locked door", carrying=KEY_BLUE)
    _, new, reward, *_ = step(ENV1, state, [C.TOGGLE])
    assert cell(new, FRONT) == (C.DOOR, C.BLUE, C.DOOR_OPEN)
    assert new.carrying.tolist() == [list(KEY_BLUE)]
    assert_unchanged(state, new, but=("grid",))
    _, new, *_ = step(ENV1, new, [C.FORWARD])  # and it can be walked through
    assert new.agent_pos.tolist() == [[2, 2]]


@pytest.mark.parametrize("carried", [None, (C.KEY, C.RED, 0), (C.BALL, C.BLUE, 0),
                                     (C.BOX, C.BLUE, 0)])
def test_toggle_locked_door_without_the_right_key_fails(carried):
    state = front_state("locked door", carrying=carried)
    _, new, *_ = step(ENV1, state, [C.TOGGLE])
    assert_unchanged(state, new)
    assert cell(new, FRONT) == (C.DOOR, C.BLUE, C.DOOR_LOCKED)


def test_toggle_flips_closed_and_open():
    state = front_state("closed door", carrying=KEY_BLUE)
    seen = []
    for _ in range(3):
        _, state, *_ = step(ENV1, state, [C.TOGGLE])
        seen.append(cell(state, FRONT))
    assert seen == [(C.DOOR, C.RED, C.DOOR_OPEN), (C.DOOR, C.RED, C.DOOR_CLOSED),
                    (C.DOOR, C.RED, C.DOOR_OPEN)]
    assert state.carrying.tolist() == [list(KEY_BLUE)]


def test_toggle_with_an_agent_in_the_open_door_does_nothing():
    state = start(ENV2, FRONT_MAP.replace("XX", "1^"), cells={FRONT: CELLS["open door"][1]})
    for order in ([0, 1], [1, 0]):
        _, new, *_ = step(ENV2, state, [C.TOGGLE, C.DONE], order)
        assert_unchanged(state, new)
        assert cell(new, FRONT) == (C.DOOR, C.RED, C.DOOR_OPEN)


def test_toggle_after_the_agent_left_the_door_closes_it():
    # agent 1 acts first and leaves the door (forward, up); agent 0 then closes it
    state = start(ENV2, FRONT_MAP.replace("XX", "1^"), cells={FRONT: CELLS["open door"][1]})
    _, new, *_ = step(ENV2, state, [C.TOGGLE, C.FORWARD], [1, 0])
    assert new.agent_pos.tolist() == [[1, 2], [2, 1]]
    assert cell(new, FRONT) == (C.DOOR, C.RED, C.DOOR_CLOSED)
    _, new, *_ = step(ENV2, state, [C.TOGGLE, C.FORWARD], [0, 1])  # still inside: no effect
    assert new.agent_pos.tolist() == [[1, 2], [2, 1]]
    assert cell(new, FRONT) == (C.DOOR, C.RED, C.DOOR_OPEN)


@pytest.mark.parametrize("box,contents", [
    (BOX_WITH_BLUE_KEY, KEY_BLUE),
    ((C.BOX, C.GREEN, C.BALL * 8 + C.PURPLE), (C.BALL, C.PURPLE, 0)),
    ((C.BOX, C.GREY, C.KEY * 8 + C.RED), (C.KEY, C.RED, 0)),  # red = colour 0
    ((C.BOX, C.BLUE, C.KEY * 8 + C.GREY), (C.KEY, C.GREY, 0)),
    ((C.BOX, C.RED, C.BALL * 8 + C.YELLOW), (C.BALL, C.YELLOW, 0)),
    ((C.BOX, C.YELLOW, 0), EMPTY)])
def test_toggle_box_becomes_its_contents(box, contents):
    state = front_state(box)
    _, new, reward, done, _ = step(ENV1, state, [C.TOGGLE])
    assert cell(new, FRONT) == contents
    assert_unchanged(state, new, but=("grid",))
    assert reward.tolist() == [0.0] and not done


@pytest.mark.parametrize("name", ["empty", "wall", "floor", "key", "ball", "goal", "lava"])
def test_toggle_of_other_objects_does_nothing(name):
    state = front_state(name, carrying=KEY_BLUE)
    _, new, *_ = step(ENV1, state, [C.TOGGLE])
    assert_unchanged(state, new)


# ----- done and bad actions ------------------------------------------------------------------
@pytest.mark.parametrize("action", [C.DONE, -1, 7, 100])
def test_done_and_out_of_range_actions_are_no_ops(action):
    for name in ("key", "closed door", "empty"):
        state = front_state(name, carrying=None if name == "key" else KEY_BLUE)
        _, new, reward, done, info = step(ENV1, state, [action])
        assert_unchanged(state, new)
        assert reward.tolist() == [0.0] and not done


@functools.cache
def checked_step():
    env = Empty(size=5, num_agents=1, goal=False, debug=True)
    return env, jax.jit(checkify.checkify(env.step_in_order), compiler_options=FAST)


@pytest.mark.parametrize("action", [-1, 7, 100])
def test_debug_mode_raises_on_out_of_range_actions(action):
    env, fn = checked_step()
    state = front_state("empty", env=env)
    err, _ = fn(jax.random.key(0), state, jnp.asarray([action], jnp.int32),
                jnp.zeros((1,), jnp.int32))
    with pytest.raises(checkify.JaxRuntimeError, match="actions must lie in 0..6"):
        err.throw()


def test_debug_mode_accepts_every_valid_action():
    env, fn = checked_step()
    state = front_state("empty", env=env)
    for action in range(C.NUM_ACTIONS):
        err, (_, new, *_) = fn(jax.random.key(0), state, jnp.asarray([action], jnp.int32),
                               jnp.zeros((1,), jnp.int32))
        assert err.get() is None
    err, (_, new, *_) = fn(jax.random.key(0), state, jnp.asarray([C.FORWARD], jnp.int32),
                           jnp.zeros((1,), jnp.int32))
    assert np.asarray(new.agent_pos).tolist() == [[2, 2]]


# ----- goal and lava ---------------------------------------------------------------------------
# Agent 0 at (1, 1) faces the goal/lava at (2, 1); the only free cells are its own and (1, 3).
EXIT_MAP = """
WEWEWEWEWE
WE0>XXWEWE
WEWEWEWEWE
WE..WEWEWE
WEWEWEWEWE
"""


@pytest.mark.parametrize("t", [0, 3, 99])
def test_goal_reward_and_respawn(t):
    state = start(ENV1, EXIT_MAP.replace("XX", "GG"), step_count=t)
    _, new, reward, done, info = step(ENV1, state, [C.FORWARD])
    assert reward.tolist() == [pytest.approx(1 - 0.9 * (t + 1) / ENV1.max_steps, rel=1e-6)]
    assert new.agent_pos.tolist()[0] in ([1, 1], [1, 3])
    assert 0 <= int(new.agent_dir[0]) < 4
    assert new.agent_done.tolist() == [True]
    assert bool(done) and bool(info["terminated"]) and not bool(info["truncated"])
    np.testing.assert_array_equal(new.grid, np.asarray(state.grid))  # the goal stays
    assert int(info["events"]["goals_reached"]) == 1


def test_goal_respawn_scatters_the_carried_object():
    state = start(ENV1, EXIT_MAP.replace("XX", "GG"), carrying=BOX_WITH_BLUE_KEY)
    for key in range(8):
        _, new, reward, *_ = step(ENV1, state, [C.FORWARD], key=key)
        agent = tuple(new.agent_pos[0].tolist())
        obj = (1, 3) if agent == (1, 1) else (1, 1)
        assert {agent, obj} == {(1, 1), (1, 3)}
        assert cell(new, obj) == BOX_WITH_BLUE_KEY
        assert new.carrying.tolist() == [[0, 0, 0]]
        assert reward[0] > 0


def test_lava_gives_nothing_and_respawns():
    state = start(ENV1, EXIT_MAP.replace("XX", "VR"), carrying=KEY_BLUE)
    _, new, reward, done, info = step(ENV1, state, [C.FORWARD])
    assert reward.tolist() == [0.0]
    assert new.agent_pos.tolist()[0] in ([1, 1], [1, 3])
    assert new.carrying.tolist() == [[0, 0, 0]]
    assert sorted(cell(new, xy) for xy in [(1, 1), (1, 3)]) == sorted([EMPTY, KEY_BLUE])
    assert new.agent_done.tolist() == [True] and bool(done) and bool(info["terminated"])
    assert int(info["events"]["goals_reached"]) == 0


def test_goal_with_several_agents_respawns_on_a_free_cell_and_goes_on():
    # free cells: (1, 1) (agent 0's own), (1, 3); agent 1 at (3, 3) must never be respawned on
    text = EXIT_MAP.replace("XX", "GG").replace("WE..WEWEWE", "WE..WE1^WE")
    state = start(ENV2, text, step_count=9, carrying=[KEY_BLUE, NOTHING])
    for key in range(8):
        for order in ([0, 1], [1, 0]):
            _, new, reward, done, info = step(ENV2, state, [C.FORWARD, C.FORWARD], order, key)
            agent = tuple(new.agent_pos[0].tolist())
            obj = (1, 3) if agent == (1, 1) else (1, 1)
            assert {agent, obj} == {(1, 1), (1, 3)}  # the key never goes under agent 1
            assert cell(new, obj) == KEY_BLUE and cell(new, (3, 3)) == EMPTY
            assert new.carrying.tolist() == [[0, 0, 0], [0, 0, 0]]
            assert new.agent_pos.tolist()[1] == [3, 3]  # a wall above agent 1
            assert reward.tolist() == [pytest.approx(1 - 0.9 * 10 / 100, rel=1e-6), 0.0]
            assert new.agent_done.tolist() == [True, False]
            assert not bool(done) and not bool(info["terminated"])


def test_base_env_goal_respawns_without_reward():
    env = MultiGridEnv(size=5, num_agents=1)
    state = start(env, EXIT_MAP.replace("XX", "GG"))
    _, new, reward, done, _ = step(env, state, [C.FORWARD])
    assert reward.tolist() == [0.0] and not bool(done)
    assert new.agent_done.tolist() == [True]
    assert new.agent_pos.tolist()[0] in ([1, 1], [1, 3])


def test_without_exits_goal_and_lava_block_like_walls():
    env = Empty(size=5, num_agents=1, goal=False, exits=False)
    grid, pos, dirs = jaxja_envs.from_ascii(EXIT_MAP.replace("XX", "GG"))
    with pytest.raises(ValueError, match="exits=False"):
        env.reset_to(jax.random.key(0), grid, pos, dirs)
    for code in ("GG", "VR"):
        grid, pos, dirs = jaxja_envs.from_ascii(EXIT_MAP.replace("XX", code))
        _, state = jax.jit(env.reset_to, compiler_options=FAST)(jax.random.key(0), grid, pos, dirs)
        _, new, reward, done, _ = step(env, state, [C.FORWARD])
        assert new.agent_pos.tolist() == [[1, 1]] and reward.tolist() == [0.0]
        assert new.agent_done.tolist() == [False] and not bool(done)


def test_truncation_at_max_steps():
    env = Empty(size=5, num_agents=1, goal=False, max_steps=3)
    state = front_state("empty", env=env)
    flags = []
    for _ in range(3):
        _, state, _, done, info = step(env, state, [C.DONE])
        flags.append((bool(done), bool(info["terminated"]), bool(info["truncated"])))
    assert flags == [(False, False, False), (False, False, False), (True, False, True)]


# ----- several agents: the acting order --------------------------------------------------------
# Agents 0 and 1 face the same empty cell (2, 2) from both sides.
CONTEST_MAP = """
WEWEWEWEWE
WE......WE
WE0>..1<WE
WE......WE
WEWEWEWEWE
"""


def test_contested_cell_goes_to_the_first_in_the_order():
    state = start(ENV2, CONTEST_MAP)
    _, new, *_ = step(ENV2, state, [C.FORWARD, C.FORWARD], [0, 1])
    assert new.agent_pos.tolist() == [[2, 2], [3, 2]]
    _, new, *_ = step(ENV2, state, [C.FORWARD, C.FORWARD], [1, 0])
    assert new.agent_pos.tolist() == [[1, 2], [2, 2]]


def test_contested_pickup_goes_to_the_first_in_the_order():
    state = start(ENV2, CONTEST_MAP.replace("0>..1<", "0>KB1<"))
    _, new, *_ = step(ENV2, state, [C.PICKUP, C.PICKUP], [0, 1])
    assert new.carrying.tolist() == [list(KEY_BLUE), [0, 0, 0]]
    _, new, *_ = step(ENV2, state, [C.PICKUP, C.PICKUP], [1, 0])
    assert new.carrying.tolist() == [[0, 0, 0], list(KEY_BLUE)]
    assert cell(new, FRONT) == EMPTY


def test_follow_through_only_if_the_leader_acts_first():
    state = start(ENV2, FRONT_MAP.replace("0>XX", "1>0>"))  # agent 1 at (1, 2) behind agent 0
    _, new, *_ = step(ENV2, state, [C.FORWARD, C.FORWARD], [0, 1])
    assert new.agent_pos.tolist() == [[3, 2], [2, 2]]
    _, new, *_ = step(ENV2, state, [C.FORWARD, C.FORWARD], [1, 0])
    assert new.agent_pos.tolist() == [[3, 2], [1, 2]]


def test_follow_through_chain_of_three():
    text = """
WEWEWEWEWEWE
WE........WE
WE2>1>0>..WE
WE........WE
WE........WE
WEWEWEWEWEWE
"""
    state = start(ENV3, text)  # agent 2 at x = 1, 1 at x = 2, 0 at x = 3, all facing right
    cases = {(0, 1, 2): [[4, 2], [3, 2], [2, 2]], (2, 1, 0): [[4, 2], [2, 2], [1, 2]],
             (1, 0, 2): [[4, 2], [2, 2], [1, 2]], (0, 2, 1): [[4, 2], [3, 2], [1, 2]]}
    for order, expected in cases.items():
        _, new, *_ = step(ENV3, state, [C.FORWARD] * 3, list(order))
        assert new.agent_pos.tolist() == expected, order


def test_head_on_swap_is_impossible():
    state = start(ENV2, FRONT_MAP.replace("0>XX", "0>1<"))
    for order in ([0, 1], [1, 0]):
        _, new, *_ = step(ENV2, state, [C.FORWARD, C.FORWARD], order)
        assert new.agent_pos.tolist() == [[1, 2], [2, 2]]
        assert_unchanged(state, new)


def test_step_uses_the_order_drawn_from_its_key():
    state = start(ENV2, CONTEST_MAP)
    step_fn = jax.jit(ENV2.step, compiler_options=FAST)
    for k in range(6):
        key = jax.random.key(k)
        order = rng.permutation(rng.seed_from_key(key), 0, 2)
        _, ours, *_ = jax.tree.map(np.asarray, step_fn(key, state, jnp.asarray([2, 2])))
        _, ref, *_ = step(ENV2, state, [C.FORWARD, C.FORWARD], np.asarray(order), key=k)
        np.testing.assert_array_equal(ours.agent_pos, ref.agent_pos)


# ----- observations ------------------------------------------------------------------------------
def test_observation_draws_agents_and_hides_box_contents_and_carried_objects():
    text = FRONT_MAP.replace("0>XX..", "0>BR1v")
    state = start(ENV2, text, cells={FRONT: BOX_WITH_BLUE_KEY}, carrying=[KEY_BLUE, NOTHING])
    obs, new, *_ = step(ENV2, state, [C.DONE, C.LEFT])
    image = obs.image
    assert image.shape == (2, 5, 5, 3) and image.dtype == np.uint8
    np.testing.assert_array_equal(image[0], image[1])
    assert image[0, 2, 1].tolist() == [C.AGENT, 0, 0]
    assert image[0, 2, 3].tolist() == [C.AGENT, 1, 0]  # agent 1 turned left from down
    assert image[0, 2, 2].tolist() == [C.BOX, C.RED, 0]
    assert cell(new, FRONT) == BOX_WITH_BLUE_KEY
    assert obs.direction.tolist() == [0, 0] and obs.position.tolist() == [[1, 2], [3, 2]]
    # nothing else but the walls and the empty floor
    other = np.ones((5, 5), bool)
    other[2, 1:4] = False
    assert set(map(tuple, image[0][other].tolist())) == {(1, 0, 0), (2, 5, 0)}


# ----- regression: the front cell off the grid ---------------------------------------------------
BORDERLESS = Empty(size=3, num_agents=1, goal=False)
BORDERLESS_BATCH = jax.jit(jax.vmap(BORDERLESS.step_in_order), compiler_options=FAST)


@pytest.mark.parametrize("pos,d,wrapped", [
    ((2, 0), 0, (0, 1)),  # right of the last column: the flat index wraps to the next row
    ((0, 1), 2, (2, 0)),  # left of the first column: wraps to the row above
    ((0, 2), 1, (2, 2)),  # below the last row: read clamped to the last cell
    ((0, 0), 3, (0, 2)),  # above the first row: a negative index wraps to the end
], ids=["right", "left", "down", "up"])
@pytest.mark.parametrize("action,obj,carried", [
    (C.FORWARD, EMPTY, None), (C.PICKUP, KEY_BLUE, None), (C.TOGGLE, BOX_WITH_BLUE_KEY, None),
    (C.TOGGLE, (C.DOOR, C.RED, C.DOOR_CLOSED), None), (C.DROP, EMPTY, KEY_BLUE)],
    ids=["forward", "pickup", "toggle-box", "toggle-door", "drop"])
def test_regression_front_cell_off_the_grid_is_a_wall(pos, d, wrapped, action, obj, carried):
    """A layout without a wall ring: facing out of the grid, the front cell is a wall. Before
    the fix the front cell's flat index wrapped to another cell: agents walked off the grid,
    picked up, toggled or dropped onto a cell on the far side."""
    grid = np.tile(C.EMPTY_CELL, (3, 3, 1))
    grid[wrapped[1], wrapped[0]] = obj
    _, state = BORDERLESS.reset_to(jax.random.key(0), grid, np.asarray([pos]), np.asarray([d]))
    if carried is not None:
        state = state._replace(carrying=jnp.asarray([carried], jnp.uint8))
    _, new, reward, done, _ = step(BORDERLESS, state, [action])
    assert_unchanged(state, new)
    assert new.agent_pos.tolist() == [list(pos)]
    # the same under vmap
    batch = jax.tree.map(lambda x: jnp.stack([x, x]), state)
    out = BORDERLESS_BATCH(
        jax.random.split(jax.random.key(0), 2), batch, jnp.full((2, 1), action, jnp.int32),
        jnp.zeros((2, 1), jnp.int32))
    np.testing.assert_array_equal(np.asarray(out[1].grid), np.stack([grid, grid]))
    np.testing.assert_array_equal(np.asarray(out[1].agent_pos), [[pos], [pos]])
