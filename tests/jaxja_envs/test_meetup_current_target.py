"""Meetup's optional reward `distance_reward="current_target"`: exact values on scripted steps
(layouts as in test_meetup.py), and the default staying the original's."""

import jax
import numpy as np
import pytest

import jaxja_envs
from tests.jaxja_envs.test_meetup import DONE, FWD, LEFT, SWITCH, Script, room

ENV2 = jaxja_envs.make("Meetup", size=7, num_agents=2, num_landmarks=2,
                       distance_reward="current_target")


def test_target_switch_gives_no_spike():
    s = Script(ENV2, room(*SWITCH))
    assert s.state.env.past_landmark_dist.shape == (2, 2)
    # a0 (4,5)->(5,5): the target switches to L1 (5,4). Last step's distance to L1: a0 2, a1 6.
    r, done, _ = s.step(FWD, DONE)
    assert int(s.state.env.target) == 1
    np.testing.assert_array_equal(r, [2 - 1, 6 - 6])  # the original gives [6, -5]
    assert not done
    np.testing.assert_array_equal(s.state.env.past_dist, [1, 6])
    np.testing.assert_array_equal(s.state.env.past_landmark_dist, [[8, 1], [1, 6]])
    r, _, _ = s.step(LEFT, DONE)
    np.testing.assert_array_equal(r, [0.0, 0.0])


def test_same_as_original_without_a_switch_and_meeting_pays():
    layout = room("..........", "..........", "..0>LR....", "..........", "....1^....")
    s = Script(ENV2, layout)
    r, done, info = s.step(DONE, FWD)
    np.testing.assert_array_equal(r, [0 + 1, 1 + 1])
    assert done and info["events"]["meetings"] == 1


def test_default_is_the_original_and_the_state_unchanged():
    env = jaxja_envs.make("Meetup", size=6)
    assert env.distance_reward == "previous_target"
    _, state = env.reset(jax.random.key(0))
    assert state.env.past_landmark_dist is None
    with pytest.raises(ValueError, match="distance_reward"):
        jaxja_envs.make("Meetup", distance_reward="nearest")


@pytest.mark.parametrize("reward", ["previous_target", "current_target"])
def test_reset_and_auto_reset_work_under_vmap(reward):
    env = jaxja_envs.AutoReset(jaxja_envs.make("Meetup", size=6, max_steps=3,
                                               distance_reward=reward))
    keys = jax.random.split(jax.random.key(1), 4)
    obs, state = jax.vmap(env.reset)(keys)
    for _t in range(5):
        obs, state, reward, done, info = jax.vmap(env.step)(
            keys, state, np.full((4, 3), FWD, np.int32))
        assert np.abs(np.asarray(reward)).max() <= 2.0
