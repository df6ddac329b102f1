"""Bad layouts and counts get errors that name the problem and what is allowed."""

import jax
import numpy as np
import pytest
from jax.experimental import checkify

import jaxja_envs
from jaxja_envs import constants as C

ENV = jaxja_envs.make("Meetup", size=6)


@pytest.fixture(scope="module")
def layout():
    _, state = ENV.reset(jax.random.key(0))
    return np.asarray(state.grid), np.asarray(state.agent_pos), np.asarray(state.agent_dir)


def broken(layout, what):
    grid, pos, dirs = (x.copy() for x in layout)
    if what == "two agents on one cell":
        pos[1] = pos[0]
    elif what == "agent on a wall":
        pos[0] = (0, 0)
    elif what == "agent off the grid":
        pos[0] = (6, 2)
    elif what == "direction 4":
        dirs[0] = 4
    elif what == "object code 42":
        grid[3, 3] = (42, 0, 0)
    elif what == "colour 9":
        grid[3, 3] = (C.BALL, 9, 0)
    elif what == "door state 3":
        grid[3, 3] = (C.DOOR, C.RED, 3)
    elif what == "an agent code in the grid":
        grid[3, 3] = (C.AGENT, 0, 0)
    return grid, pos, dirs


CASES = {"two agents on one cell": "one agent per cell",
         "agent on a wall": "empty, floor or open-door",
         "agent off the grid": "inside the grid",
         "direction 4": "directions 0..3",
         "object code 42": "object types 0..9",
         "colour 9": "colours 0..5",
         "door state 3": "door states",
         "an agent code in the grid": "object types 0..9"}


@pytest.mark.parametrize("what", CASES)
def test_reset_to_names_the_problem(layout, what):
    grid, pos, dirs = broken(layout, what)
    with pytest.raises(ValueError, match=CASES[what]):
        ENV.reset_to(jax.random.key(1), grid, pos, dirs)


def test_reset_to_wrong_shape_and_dtype(layout):
    grid, pos, dirs = layout
    with pytest.raises(ValueError, match="reset_to expects grid"):
        ENV.reset_to(jax.random.key(1), grid[:-1], pos, dirs)
    with pytest.raises(ValueError, match="integer codes"):
        ENV.reset_to(jax.random.key(1), grid.astype(np.float32), pos, dirs)


def test_a_good_layout_passes_and_under_jit_debug_turns_problems_into_checkify_errors(layout):
    ENV.reset_to(jax.random.key(1), *layout)
    debug = jaxja_envs.make("Meetup", size=6, debug=True)
    checked = jax.jit(checkify.checkify(debug.reset_to))
    err, _ = checked(jax.random.key(1), *layout)
    err.throw()  # nothing to report
    err, _ = checked(jax.random.key(1), *broken(layout, "colour 9"))
    with pytest.raises(checkify.JaxRuntimeError, match="colours 0..5"):
        err.throw()


@pytest.mark.parametrize("name, overrides, setting, largest", [
    ("Meetup", dict(num_landmarks=500), "num_landmarks", 97),
    ("Meetup", dict(num_clutter=99), "num_clutter", 94),
    ("ColorGather", dict(num_coins=400), "num_coins", 97),
    ("StagHunt", dict(num_plants=70), "num_plants", 32),
    ("TaskList", dict(num_agents=8), "num_agents", 7),
])
def test_counts_that_cannot_fit_name_the_setting_and_the_largest_that_fits(
        name, overrides, setting, largest):
    with pytest.raises(ValueError, match=rf"{setting}=\d+ does not fit .* at most "
                                         rf"{setting}={largest} fits"):
        jaxja_envs.make(name, **overrides)
    jaxja_envs.make(name, **{setting: largest})  # and that value does fit
