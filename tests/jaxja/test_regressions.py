"""One test per bug found, named after it."""

import subprocess
import sys
import textwrap

import pytest

HANG = textwrap.dedent("""
    import jax
    from jaxja.config import preset
    from jaxja.algos.learner import training_env
    from jaxja.algos.ppo import collect_trajectory, make_ppo
    cfg = preset("small", env="Meetup", method="ippo", env_overrides=(("size", 6),
                 ("num_agents", 2)), num_envs=32, rollout_len=32, eval_every=8192,
                 num_minibatches=2)
    learner = make_ppo(cfg)
    state = jax.jit(learner.init)(jax.random.PRNGKey(0))
    env = training_env(learner.env)
    rollout = lambda s: collect_trajectory(env, learner.agents, cfg.rollout_len, s)
    jax.block_until_ready(jax.jit(rollout)(state))
    print("finished")
""")


@pytest.mark.slow
def test_regression_two_agent_rollout_hung_on_xla_cpu():
    """XLA:CPU's concurrency-optimized scheduler deadlocked this program (every thread idle,
    forever); jaxja_envs turns the scheduler off at import. Run in a subprocess so a hang
    fails the test instead of stalling the suite."""
    out = subprocess.run([sys.executable, "-c", HANG], capture_output=True, text=True,
                         timeout=400)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "finished" in out.stdout
