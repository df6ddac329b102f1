"""Meetup's distance rewards over a cycle of states: `current_target` (the `small` preset's) pays
a back-and-forth walk across a switch of the selected landmark; the original's
`previous_target` pays nothing over it."""

import numpy as np
import pytest

import jaxja_envs
from tests.jaxja_envs.test_meetup import DONE, FWD, LEFT, SWITCH, Script, room

AROUND = [(FWD, DONE), (LEFT, DONE), (LEFT, DONE)]  # a0: a step, then turn back


def _cycles(reward: str, n: int) -> np.ndarray:
    """a0 steps (4,5) -> (5,5) (the selection switches L0 -> L1) and back, n times; a1 waits.
    Returns each agent's reward summed over the cycles."""
    env = jaxja_envs.make("Meetup", size=7, num_agents=2, num_landmarks=2,
                          distance_reward=reward)
    s = Script(env, room(*SWITCH))
    total = np.zeros(2)
    for _ in range(2 * n):
        for actions in AROUND:
            r, done, _ = s.step(*actions)
            assert not done
            total += r
    np.testing.assert_array_equal(s.state.agent_pos[0], [4, 5])  # back where it started
    return total


def test_current_target_pays_a_walk_back_and_forth_across_a_switch():
    # regression: the preset's reward can be farmed. a0 steps to (5,5): target L1, 2 -> 1 (+1);
    # back to (4,5): target L0 (a tie, lowest index), 8 -> 7 (+1); a1 never moves (0)
    np.testing.assert_array_equal(_cycles("current_target", 5), [10.0, 0.0])



def test_previous_target_pays_nothing_over_the_cycle():
    # the original's reward: the switch's spike takes back what the two steps paid
    np.testing.assert_array_equal(_cycles("previous_target", 5), [0.0, 0.0])


@pytest.mark.parametrize("reward", ["group", "personal", "start_target"])
def test_removed_rewards_are_refused_with_the_allowed_ones(reward):
    with pytest.raises(ValueError, match="distance_reward.*previous_target.*current_target"):
        jaxja_envs.make("Meetup", distance_reward=reward)
