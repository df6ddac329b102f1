"""One test per bug found, named after it."""

import os
import subprocess
import sys
import textwrap

import pytest

HANG = textwrap.dedent("""
    import jax
    from jaxja.config import preset
    from jaxja.algos.learner import training_env
    import jaxja
    from jaxja.algos.ppo import collect_trajectory, make_ppo
    cfg = preset("small", env="Meetup", method="ippo", env_overrides=(("size", 6),
                 ("num_agents", 2)), num_envs=32, rollout_len=32, eval_every=8192,
                 num_minibatches=2)
    learner = make_ppo(cfg)
    state = jax.jit(learner.init)(jax.random.PRNGKey(0))
    env = training_env(learner.env)
    rollout = lambda s: collect_trajectory(env, learner.agents, cfg.rollout_len, s)
    jax.block_until_ready(jaxja.jit(rollout)(state))
    print("finished")
""")


@pytest.mark.slow
def test_regression_two_agent_rollout_hung_on_xla_cpu():
    """XLA:CPU's concurrency-optimized scheduler deadlocked this program (every thread idle,
    forever); jaxja compiles its programs with the scheduler off (`jaxja.jit`). Run in a
    subprocess without the suite's XLA flags, so a hang fails the test instead of stalling
    the suite."""
    env = {**os.environ, "XLA_FLAGS": ""}
    out = subprocess.run([sys.executable, "-c", HANG], capture_output=True, text=True,
                         timeout=400, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "finished" in out.stdout


def test_regression_a_run_stopped_before_its_first_chunk_said_it_held_chunks_0_to_minus_1():
    """A SIGTERM during the first chunk's compile read "holds chunks 0..-1 of 12"."""
    import pathlib
    import signal
    from types import SimpleNamespace

    from jaxja.run.runner import Run

    run = SimpleNamespace(out=pathlib.Path("runs/x"), config=SimpleNamespace(num_chunks=12))
    stop = SimpleNamespace(signum=signal.SIGTERM)
    assert "holds no chunk yet (of 12);" in str(Run._interrupted(run, stop, 0, False))
    assert "holds chunks 0..2 of 12;" in str(Run._interrupted(run, stop, 3, False))


def test_regression_importing_jaxja_wrote_xla_flags():
    """`import jaxja_envs` wrote the scheduler flag into XLA_FLAGS, changing how JAX compiled
    everything else in the process. Now each of jaxja's programs carries the option itself."""
    code = ("import os, jaxja, jaxja_envs, jaxja.run.runner, jaxja.cli; "
            "print(repr(os.environ.get('XLA_FLAGS')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={k: v for k, v in os.environ.items() if k != "XLA_FLAGS"})
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "None"


def test_jaxjas_compiler_options_are_options_xla_knows():
    """XLA rejects an option it does not know, so compiling with jaxja's proves the
    scheduler option is read (a misspelt one raises)."""
    import jax
    import jax.numpy as jnp

    import jaxja

    assert jaxja.COMPILER_OPTIONS == {"xla_cpu_enable_concurrency_optimized_scheduler": False}
    assert float(jaxja.jit(jnp.sum)(jnp.ones(3))) == 3.0
    with pytest.raises(Exception, match="No such compile option"):
        jax.jit(jnp.sum, compiler_options={"xla_cpu_enable_concurrency_optimised_scheduler":
                                           False}).lower(jnp.ones(3)).compile()


@pytest.mark.parametrize("kind", ["run", "sweep"])
def test_regression_a_resume_without_devices_changed_the_layout_it_was_started_with(
        tmp_path, kind):
    """`jaxja sweep --devices 1` then `--resume` (no --devices) split the seeds over 2 host
    devices: the resumed numbers differed in the sixth digit. The devices are recorded and a
    resume keeps them; a --devices given to the resume wins."""
    import argparse
    import json

    from jaxja.cli.commands import _run_layout, _sweep_layout

    if kind == "run":
        (tmp_path / "run.json").write_text(json.dumps({"num_seeds": 4, "seed": 0,
                                                       "devices": 1}))
        (tmp_path / "config.json").write_text(json.dumps({"env_devices": 1}))
        layout = _run_layout
    else:
        (tmp_path / "sweep.json").write_text(json.dumps({"num_seeds": 4, "devices": 1,
                                                         "config": {"env_devices": 1}}))
        layout = _sweep_layout
    args = lambda devices: argparse.Namespace(resume=True, out=str(tmp_path), seeds=1,  # noqa: E731
                                              env_devices=None, devices=devices)
    assert layout(args(None)) == (4, 1, 1)
    assert layout(args(2)) == (4, 1, 2)


def test_the_runners_programs_compile_with_jaxjas_options(monkeypatch):
    """The runner's init and chunk go through `jaxja.jit`: an option XLA rejects, put in
    jaxja's options, makes their compile fail."""
    import jax
    import numpy as np

    from jaxja.config import compiler, preset
    from jaxja.run import programs
    from jaxja.run.devices import seed_sharding

    monkeypatch.setitem(compiler.COMPILER_OPTIONS, "xla_not_an_option", True)
    programs.clear()
    config = preset("tiny", env="Meetup", method="ippo", num_envs=4, eval_every=32,
                    total_steps=32)
    p = programs.programs(config, seed_sharding(1, 1))
    with pytest.raises(Exception, match="No such compile option"):
        p.init.lower(jax.vmap(jax.random.PRNGKey)(np.arange(1))).compile()
    programs.clear()
