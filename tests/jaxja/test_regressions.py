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


def test_regression_a_stray_token_in_xla_flags_hid_the_scheduler_flag(monkeypatch):
    """XLA stops reading XLA_FLAGS at a token it cannot parse: appended after a user's
    `... intra_op_parallelism_threads=1`, the flag that keeps XLA:CPU from deadlocking was
    never read. It goes first now."""
    from jaxja_envs import _xla_flags

    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false "
                                    "intra_op_parallelism_threads=1")
    monkeypatch.setattr(_xla_flags, "backend_started", lambda default: False)
    _xla_flags.apply()
    flags = os.environ["XLA_FLAGS"].split()
    assert flags[:len(_xla_flags.FLAGS)] == list(_xla_flags.FLAGS)
    assert flags[-1] == "intra_op_parallelism_threads=1"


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
