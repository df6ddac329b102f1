"""Meetup's distance rewards over a cycle of states: `current_target` pays a back-and-forth walk
across a selection switch, the original, `group` and `personal` (potential differences) pay 0;
`group`'s and `personal`'s exact values on scripted steps and against NumPy potentials on random
play."""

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


def test_start_target_charges_a_walk_back_and_forth_across_a_switch():
    # a0 steps to (5,5): measured to L0 (the target at the step's start), 7 -> 8 (-1); back to
    # (4,5): measured to L1, 1 -> 2 (-1). current_target pays +1 for each of these steps
    np.testing.assert_array_equal(_cycles("start_target", 5), [-10.0, 0.0])


@pytest.mark.parametrize("reward", ["previous_target", "group", "personal"])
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


def test_personal_reward_pays_each_agent_the_decrease_of_its_own_potential():
    env = jaxja_envs.make("Meetup", size=7, num_agents=3, num_landmarks=2,
                          distance_reward="personal")
    s = Script(env, room("LR..0>....", "..........", "1v......2v", "..........",
                         "........LR"))
    # distances to L0 (1,1), L1 (5,5): a0 2, 6; a1 2, 6; a2 6, 2. Potential: the least over
    # landmarks of own + the others' mean: a0 min(2 + 4, 6 + 4) = 6, a1 6, a2 min(6 + 2, 2 + 6) 8
    r, done, _ = s.step(DONE, DONE, FWD)  # a2 (5,3) -> (5,4): 7 to L0, 1 to L1
    # a0, a1: min(2 + 4.5, 6 + 3.5) = 6.5 (-0.5 each); a2: min(7 + 2, 1 + 6) = 7 (+1)
    np.testing.assert_array_equal(r, [-0.5, -0.5, 1.0])  # group would give -1/3 each
    assert not done


def test_personal_reward_on_a_meeting_adds_the_bonus():
    env = jaxja_envs.make("Meetup", size=7, num_agents=2, num_landmarks=2,
                          distance_reward="personal")
    s = Script(env, room("..........", "..........", "..0>LR....", "..........",
                         "....1^...."))
    r, done, info = s.step(DONE, FWD)  # two agents: each potential is the sum, 1 + 2 -> 1 + 1
    np.testing.assert_array_equal(r, [2.0, 2.0])
    assert done and info["events"]["meetings"] == 1


def _distances(agent_pos: np.ndarray, landmark_pos: np.ndarray) -> np.ndarray:
    """NumPy: Manhattan distance of every agent to every landmark [N, A, K]."""
    return np.abs(agent_pos[:, :, None, :] - landmark_pos[:, None, :, :]).sum(-1)


def _group_shaping(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """NumPy: the least summed distance's decrease / A, for every agent [N, A]."""
    A = before.shape[1]
    gain = (before.sum(1).min(-1) - after.sum(1).min(-1)) / A
    return np.repeat(gain[:, None], A, 1)


def _personal_shaping(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """NumPy: each agent's decrease of min over landmarks of own + the others' mean [N, A]."""
    def potential(d):
        others = d.sum(1, keepdims=True) - d
        return (d + others / (d.shape[1] - 1)).min(-1)
    return potential(before) - potential(after)


@pytest.mark.parametrize("reward, expected_shaping, bound", [
    ("group", _group_shaping, 1.0), ("personal", _personal_shaping, 2.0)])
def test_potential_rewards_match_numpy_on_random_play(reward, expected_shaping, bound):
    env = jaxja_envs.make("Meetup", size=5, distance_reward=reward)
    n, A = 64, env.num_agents
    reset = jax.jit(jax.vmap(env.reset))
    step = jax.jit(jax.vmap(env.step))
    obs, state = reset(jax.random.split(jax.random.key(3), n))
    alive = np.ones(n, bool)
    before = _distances(np.asarray(state.agent_pos), np.asarray(state.env.landmark_pos))
    for t in range(60):
        k_act, k_step = jax.random.split(jax.random.key(100 + t))
        actions = jax.random.randint(k_act, (n, A), 0, 7)
        obs, state, reward, done, info = step(jax.random.split(k_step, n), state, actions)
        after = _distances(np.asarray(state.agent_pos), np.asarray(state.env.landmark_pos))
        met = np.asarray(info["events"]["meetings"], np.float32)
        shaping = np.asarray(reward) - met[:, None]
        expected = expected_shaping(before, after).astype(np.float32)
        np.testing.assert_allclose(shaping[alive], expected[alive], rtol=0, atol=1e-6)
        # no spikes: at most 1 per agent and step (group), 1 + 1 (personal: own, the others')
        assert np.abs(shaping[alive]).max() <= bound
        alive &= ~np.asarray(done)
        before = after
    assert alive.sum() < n  # some episodes met: the meeting steps were checked too


def test_start_target_is_each_agents_step_to_the_target_selected_before_it():
    env = jaxja_envs.make("Meetup", size=5, distance_reward="start_target")
    n = 64
    reset = jax.jit(jax.vmap(env.reset))
    step = jax.jit(jax.vmap(env.step))
    obs, state = reset(jax.random.split(jax.random.key(5), n))
    alive, switches = np.ones(n, bool), 0
    for t in range(60):
        target = np.asarray(state.env.target)  # selected at the step's start
        before = _distances(np.asarray(state.agent_pos), np.asarray(state.env.landmark_pos))
        k_act, k_step = jax.random.split(jax.random.key(200 + t))
        actions = jax.random.randint(k_act, (n, env.num_agents), 0, 7)
        obs, state, reward, done, info = step(jax.random.split(k_step, n), state, actions)
        after = _distances(np.asarray(state.agent_pos), np.asarray(state.env.landmark_pos))
        shaping = np.asarray(reward) - np.asarray(info["events"]["meetings"])[:, None]
        rows = np.arange(n)
        expected = before[rows, :, target] - after[rows, :, target]  # [N, A]
        np.testing.assert_array_equal(shaping[alive], expected[alive])
        # the agents' sum never exceeds the least summed distance's decrease (cycles pay <= 0)
        least_decrease = before.sum(1).min(-1) - after.sum(1).min(-1)
        assert (shaping.sum(1)[alive] <= least_decrease[alive] + 1e-6).all()
        switches += int((np.asarray(state.env.target) != target)[alive].sum())
        alive &= ~np.asarray(done)
    assert switches > 0 and alive.sum() < n  # switches and meetings were both checked


def test_group_and_personal_are_allowed_choices():
    # reset and auto-reset under vmap: test_meetup_current_target.py, for every option
    allowed = "allowed previous_target, current_target, group, personal, start_target"
    with pytest.raises(ValueError, match=allowed):
        jaxja_envs.make("Meetup", distance_reward="nearest")
