"""Meetup's distance rewards over a cycle of states: `current_target` pays a back-and-forth walk
across a selection switch, the original and `group` (a potential difference) pay 0; `group`'s
exact values on scripted steps and against a NumPy potential on random play."""

import jax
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


@pytest.mark.parametrize("reward", ["previous_target", "group"])
def test_potential_rewards_pay_nothing_over_a_cycle(reward):
    np.testing.assert_array_equal(_cycles(reward, 5), [0.0, 0.0])


def test_group_reward_is_the_mean_decrease_of_the_least_summed_distance():
    env = jaxja_envs.make("Meetup", size=7, num_agents=2, num_landmarks=2,
                          distance_reward="group")
    s = Script(env, room(*SWITCH))
    # sums at the start: L0 7 + 1 = 8, L1 2 + 6 = 8 (least 8); after a0's step: L0 9, L1 7
    r, done, _ = s.step(FWD, DONE)
    np.testing.assert_array_equal(r, [0.5, 0.5])  # (8 - 7) / 2 each, the mover and a1
    assert not done and int(s.state.env.target) == 1
    r, _, _ = s.step(LEFT, DONE)
    np.testing.assert_array_equal(r, [0.0, 0.0])
    assert s.state.env.past_landmark_dist is None  # no extra state


def test_group_reward_on_a_meeting_adds_the_bonus():
    env = jaxja_envs.make("Meetup", size=7, num_agents=2, num_landmarks=2,
                          distance_reward="group")
    s = Script(env, room("..........", "..........", "..0>LR....", "..........",
                         "....1^...."))
    r, done, info = s.step(DONE, FWD)  # least sum 1 + 2 = 3 -> 2: 0.5 each, and the +1
    np.testing.assert_array_equal(r, [1.5, 1.5])
    assert done and info["events"]["meetings"] == 1


def _potential(agent_pos: np.ndarray, landmark_pos: np.ndarray) -> np.ndarray:
    """NumPy: the least summed Manhattan distance over the landmarks, per env [N]."""
    dist = np.abs(agent_pos[:, :, None, :] - landmark_pos[:, None, :, :]).sum(-1)  # [N, A, K]
    return dist.sum(1).min(-1)


def test_group_reward_matches_a_numpy_potential_on_random_play():
    env = jaxja_envs.make("Meetup", size=5, distance_reward="group")
    n, A = 64, env.num_agents
    reset = jax.jit(jax.vmap(env.reset))
    step = jax.jit(jax.vmap(env.step))
    obs, state = reset(jax.random.split(jax.random.key(3), n))
    alive = np.ones(n, bool)
    before = _potential(np.asarray(state.agent_pos), np.asarray(state.env.landmark_pos))
    for t in range(60):
        k_act, k_step = jax.random.split(jax.random.key(100 + t))
        actions = jax.random.randint(k_act, (n, A), 0, 7)
        obs, state, reward, done, info = step(jax.random.split(k_step, n), state, actions)
        after = _potential(np.asarray(state.agent_pos), np.asarray(state.env.landmark_pos))
        met = np.asarray(info["events"]["meetings"], np.float32)
        shaping = np.asarray(reward) - met[:, None]
        expected = np.repeat(((before - after) / A)[:, None], A, 1).astype(np.float32)
        np.testing.assert_allclose(shaping[alive], expected[alive], rtol=0, atol=1e-6)
        assert np.abs(shaping[alive]).max() <= 1.0  # no spikes: at most 1 per agent and step
        alive &= ~np.asarray(done)
        before = after
    assert alive.sum() < n  # some episodes met: the meeting steps were checked too


def test_group_is_an_allowed_choice():
    # reset and auto-reset under vmap: test_meetup_current_target.py, for both options
    with pytest.raises(ValueError, match="allowed previous_target, current_target, group"):
        jaxja_envs.make("Meetup", distance_reward="nearest")
