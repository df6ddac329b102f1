"""The rollout primitive: what each trajectory field means, its keys, and batched policies."""

import chex
import jax
import jax.numpy as jnp
import numpy as np

import jaxja_envs
from jaxja_envs.rollout import random_policy, rollout, rollout_from

ENV = jaxja_envs.make("Meetup", size=5, num_landmarks=1, max_steps=3)


def run(env, policy, key, steps, n, carry=()):
    return jax.jit(lambda k: rollout(env, policy, k, steps, n, carry))(key)


def test_shapes_and_the_alive_and_first_flags_without_autoreset():
    end, traj = run(ENV, random_policy(ENV), jax.random.key(0), 7, 4)
    chex.assert_shape(traj.actions, (7, 4, ENV.num_agents))
    chex.assert_shape(traj.reward, (7, 4, ENV.num_agents))
    chex.assert_shape(traj.obs.image, (7, 4, ENV.num_agents, 5, 5, 3))
    chex.assert_shape(end.obs.image, (4, ENV.num_agents, 5, 5, 3))
    done, alive, first = (np.asarray(x) for x in (traj.done, traj.alive, traj.first))
    assert first[0].all() and alive[0].all()
    np.testing.assert_array_equal(first[1:], done[:-1])
    ended = np.cumsum(done, 0) > 0  # an episode of the env ended at or before step t
    np.testing.assert_array_equal(alive[1:], ~ended[:-1])
    assert done[2].all() or (ended[2]).all()  # max_steps 3: every episode is over by step 3
    assert not alive[3:].any()


def test_with_autoreset_episodes_go_on_and_first_marks_each_start():
    auto = jaxja_envs.AutoReset(ENV)
    _, traj = run(auto, random_policy(ENV), jax.random.key(1), 9, 3)
    done, first = np.asarray(traj.done), np.asarray(traj.first)
    assert done.sum() >= 3 * 2  # time-outs at steps 3, 6, 9 at the latest
    np.testing.assert_array_equal(first[1:], done[:-1])
    steps = np.asarray(traj.obs.image)  # first observations come from resets: step count 0
    assert steps.shape[0] == 9


def test_same_key_same_trajectory_and_keys_differ_per_step_and_env():
    def policy(carry, obs, first, key):
        return carry, jnp.zeros(obs.direction.shape, jnp.int32), jax.random.key_data(key)

    a = run(ENV, policy, jax.random.key(2), 4, 2)[1]
    b = run(ENV, policy, jax.random.key(2), 4, 2)[1]
    chex.assert_trees_all_equal(a, b)
    keys = np.asarray(a.out)
    assert len({k.tobytes() for k in keys}) == 4  # a fresh policy key every step
    assert not np.array_equal(np.asarray(a.obs.image[0, 0]), np.asarray(a.obs.image[0, 1]))


def test_the_policy_carry_threads_through_the_steps():
    def counting(carry, obs, first, key):
        n = obs.direction.shape[0]
        return carry + 1, jnp.zeros((n, ENV.num_agents), jnp.int32), carry

    end, traj = run(ENV, counting, jax.random.key(3), 5, 2, jnp.int32(10))
    assert int(end.carry) == 15
    np.testing.assert_array_equal(traj.out, [10, 11, 12, 13, 14])


def test_going_on_from_the_end_is_one_longer_rollout():
    """`rollout_from(end)` continues where `rollout` stopped: 3 steps then 4 are the 7 steps
    of one rollout, with the envs' states, the carry, the first flags and the key carried."""
    auto = jaxja_envs.AutoReset(ENV)

    def counting(carry, obs, first, key):  # random actions, a carry that counts
        n = obs.direction.shape[0]
        actions = jax.random.randint(key, (n, ENV.num_agents), 0, ENV.num_actions)
        return carry + 1, actions, carry

    whole_end, whole = run(auto, counting, jax.random.key(4), 7, 3, jnp.int32(0))
    part_end, part = run(auto, counting, jax.random.key(4), 3, 3, jnp.int32(0))
    end, rest = jax.jit(lambda e: rollout_from(auto, counting, e, 4))(part_end)
    joined = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), part, rest)
    chex.assert_trees_all_equal(joined._replace(alive=None), whole._replace(alive=None))
    chex.assert_trees_all_equal(end, whole_end)
    assert np.asarray(rest.alive[0]).all()  # alive counts from the start it is given


def test_keep_is_what_a_step_stores():
    keep = lambda step: (step.reward.sum(-1), step.first)  # noqa: E731
    _, whole = run(ENV, random_policy(ENV), jax.random.key(5), 4, 2)
    start, _ = run(ENV, random_policy(ENV), jax.random.key(5), 0, 2)  # the envs reset
    _, kept = jax.jit(lambda s: rollout_from(ENV, random_policy(ENV), s, 4, keep))(start)
    chex.assert_trees_all_equal(kept, (whole.reward.sum(-1), whole.first))
