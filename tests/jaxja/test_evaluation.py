"""Evaluation passes: greedy (the paper's), stochastic and epsilon-greedy, on scripted agents."""

import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxja_envs
from jaxja.algos.evaluation import epsilon_greedy, make_evaluate

FORWARD = 2  # MiniGrid's action codes: left 0, right 1, forward 2


class PressForward:
    """Agents whose argmax is always forward (logits favour it): on Empty, the agent walks to
    the wall in front and presses into it until the time-out."""

    has_attention = False
    cfg = types.SimpleNamespace(num_actions=7)

    def initial_carry(self, n):
        return ()

    def act_greedy(self, params, carry, obs_a, starts):
        num_agents, n = obs_a.position.shape[:2]
        return carry, jnp.full((num_agents, n), FORWARD, jnp.int32), None

    def step(self, params, carry, obs_a, starts):  # the agents protocol (AgentsLike)
        num_agents, n = obs_a.position.shape[:2]
        return carry, jnp.zeros((num_agents, n, 7)).at[..., FORWARD].set(1.0), None


def test_epsilon_greedy_keeps_the_argmax_or_draws_uniformly():
    greedy = jnp.full((200_000,), 3, jnp.int32)
    assert (epsilon_greedy(jax.random.key(0), greedy, 7, 0.0) == greedy).all()
    uniform = np.asarray(epsilon_greedy(jax.random.key(1), greedy, 7, 1.0))
    np.testing.assert_allclose(np.bincount(uniform, minlength=7) / uniform.size, 1 / 7,
                               atol=0.005)
    mixed = np.asarray(epsilon_greedy(jax.random.key(2), greedy, 7, 0.3))
    # a uniform draw keeps the argmax 1 time in 7: changed with probability 0.3 * 6/7
    np.testing.assert_allclose((mixed != 3).mean(), 0.3 * 6 / 7, atol=0.005)


def test_epsilon_greedy_pass_escapes_a_stall_the_greedy_pass_cannot():
    env = jaxja_envs.make("Empty", size=6)
    evaluate = jax.jit(make_evaluate(env, PressForward(), 64, epsilon=0.3))
    out = evaluate(None, jax.random.key(0))
    # greedy: the goal is reached only where it lies straight ahead of the start (random);
    # everywhere else the agent presses into the wall to the time-out
    greedy, eps = float(out["eval_goals_reached"]), float(out["eval_eps_goals_reached"])
    assert greedy < 0.2 and eps > 0.5  # random turns find the goal
    assert float(out["eval_eps_length"]) < float(out["eval_length"])
    # the greedy and stochastic passes are those of an evaluation without epsilon
    plain = jax.jit(make_evaluate(env, PressForward(), 64))(None, jax.random.key(0))
    assert set(out) - set(plain) == {k for k in out if k.startswith("eval_eps_")} != set()
    for k, v in plain.items():
        np.testing.assert_array_equal(np.asarray(out[k]), np.asarray(v), err_msg=k)


@pytest.mark.parametrize("epsilon", [-0.1, 1.5])
def test_evaluate_run_refuses_an_epsilon_outside_0_1(epsilon):
    from jaxja.run.finished import evaluate_run

    with pytest.raises(ValueError, match=r"epsilon=.*: must be in \[0, 1\]"):
        evaluate_run("/nonexistent-run", epsilon=epsilon)


def test_the_passes_trace_the_policy_once():
    # greedy, stochastic and epsilon-greedy are one rollout vmapped over the passes: the
    # agents' network is traced (and compiled) once, not once per pass
    class Counting(PressForward):
        traces = 0

        def step(self, params, carry, obs_a, starts):
            Counting.traces += 1
            return super().step(params, carry, obs_a, starts)

        def act_greedy(self, params, carry, obs_a, starts):
            Counting.traces += 1
            return super().act_greedy(params, carry, obs_a, starts)

    env = jaxja_envs.make("Empty", size=5)
    jax.jit(make_evaluate(env, Counting(), 4, epsilon=0.1)).lower(None, jax.random.key(0))
    assert Counting.traces == 1
