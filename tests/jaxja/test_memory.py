"""Runs that cannot fit say so before they run: the arithmetic against XLA's memory analysis,
real processes under an address-space limit, and a sweep split to fit."""

import json
import math
import os
import subprocess
import sys
import time

import jax
import numpy as np
import pytest

from jaxja.algos.hparams import hparams, stack
from jaxja.cli.commands import parse_bytes
from jaxja.config import preset
from jaxja.run import memory
from jaxja.run.devices import seed_sharding
from jaxja.run.programs import programs
from jaxja.run.rundir import read_metrics
from jaxja.run.runner import Run
from jaxja.run.sweep import Sweep, parse_grid

pytestmark = pytest.mark.xdist_group("test_memory")


def tiny(num_envs: int = 8, **kw):
    return preset("tiny", env="Meetup", method="ja", num_envs=num_envs,
                  eval_every=num_envs * 8, total_steps=num_envs * 8, **kw)


def compiled_need(config, lanes: int = 1):
    """The chunk of `config` for `lanes` seeds on one device: (its Need, its memory stats)."""
    p = programs(config, seed_sharding(1, 1))
    like = jax.eval_shape(p.init, jax.vmap(jax.random.PRNGKey)(np.arange(lanes)))
    compiled = p.chunk.lower(like, stack([hparams(config)] * lanes)).compile()
    return memory.program_need(compiled, like, config.num_envs, lanes, 1), compiled, like


def free_for(need: memory.Need, fraction: float) -> int:
    """The free bytes at which `fraction` of `need` is what a run may use."""
    room = (fraction * need.total + memory.HEADROOM) / (1 - memory.MARGIN)
    return math.ceil(room) + 1 - need.held


def test_the_need_is_xlas_account_of_the_program_and_the_state_copy():
    need, compiled, like = compiled_need(tiny(), lanes=2)
    s = compiled.memory_analysis()
    state = sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(like))
    assert need.total == (s.argument_size_in_bytes + s.output_size_in_bytes
                          + s.temp_size_in_bytes - s.alias_size_in_bytes + state)
    assert need.held == s.argument_size_in_bytes
    assert 0 < need.fixed < need.total and need.lanes == 2 and need.num_envs == 8
    assert memory.fits(need, free_for(need, 1.0))
    assert not memory.fits(need, free_for(need, 0.99))


def test_what_the_refusal_suggests_fits_and_twice_it_does_not():
    config = tiny(64)
    need, _, _ = compiled_need(config)
    free = free_for(need, 0.5)
    line = memory.refusal(need, free, "available memory", config.rollout_len, 2)
    assert line.startswith(f"the run needs {memory.gb(need.total)} of memory and ")
    assert "bound by available memory" in line and "Lower --num-envs" in line
    envs = memory.max_envs(need, free, 2)
    assert f"at most about {envs:,} envs per seed at rollout 8" in line
    assert envs % 2 == 0 and 8 <= envs < 64
    smaller, _, _ = compiled_need(tiny(envs))
    assert memory.fits(smaller, free)  # the linear estimate holds at the size it names
    larger, _, _ = compiled_need(tiny(2 * envs))
    assert not memory.fits(larger, free)  # and is not far below what would fit


def test_seeds_are_suggested_when_fewer_seeds_fit():
    need, _, _ = compiled_need(tiny(), lanes=4)
    free = free_for(need, 0.6)
    assert memory.max_lanes(need, free) == 2
    assert "or 2 seed(s) at 8 envs" in memory.refusal(need, free, "x", 8, 2)
    assert memory.split_lanes(need, free, 4, devices=1) == 2


@pytest.mark.parametrize("text,value", [("8GB", 8e9), ("512mb", 512e6), ("2GiB", 2**31),
                                        ("1000", 1000), ("2.5G", 2.5e9)])
def test_sizes_parse(text, value):
    assert parse_bytes(text) == int(value)


@pytest.mark.parametrize("text", ["", "GB", "8XB", "-1GB", "0"])
def test_bad_sizes_are_named(text):
    import argparse

    with pytest.raises(argparse.ArgumentTypeError, match="size such as 8GB|must be positive"):
        parse_bytes(text)


def test_the_available_memory_is_the_smallest_bound(monkeypatch):
    monkeypatch.setattr(memory, "_meminfo", lambda field: 10 * 2**30)
    monkeypatch.setattr(memory, "_cgroup_free", lambda: 6 * 2**30)
    monkeypatch.setattr(memory, "_address_space_free", lambda: None)
    assert memory.available() == (6 * 2**30, "the cgroup's memory limit")
    assert memory.available(2**30) == (2**30, "the run's memory limit")


def test_a_refused_run_leaves_no_directory(tmp_path):
    out = tmp_path / "run"
    run = Run(tiny(), out, progress=False, memory_limit=1000)
    assert (out / "config.json").exists()
    with pytest.raises(memory.DoesNotFit, match="needs .* of memory"):
        run.train()
    assert not out.exists()
    Run(tiny(), out, progress=False).train()  # the same directory, without --overwrite
    assert len(read_metrics(out / "metrics.csv")) == tiny().num_chunks


# ----- real processes under an address-space limit -----------------------------------------------
LIMIT = 6 * 2**30  # address space: JAX alone reserves about 2.6 GB of it


def _limited_train(tmp_path, name: str, *flags: str) -> tuple[subprocess.CompletedProcess, float]:
    """`jaxja train` in a process whose address space is limited before JAX starts."""
    argv = ["jaxja", "train", "--env", "Meetup", "--preset", "tiny", "--no-progress",
            "--no-attention", "--out", str(tmp_path / name), *flags]
    code = ("import resource, runpy, sys; "
            f"resource.setrlimit(resource.RLIMIT_AS, ({LIMIT}, {LIMIT})); "
            f"sys.argv = {argv!r}; runpy.run_module('jaxja', run_name='__main__')")
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=dict(os.environ, JAX_PLATFORMS="cpu"), timeout=600)
    return done, time.perf_counter() - t0


@pytest.mark.slow
def test_under_an_address_space_limit_a_run_too_big_is_refused_and_one_that_fits_trains(
        tmp_path):
    big, seconds = _limited_train(tmp_path, "big", "--num-envs", "40000", "--eval-every",
                                  "320000", "--total-steps", "320000")
    assert big.returncode == 1, big.stderr[-2000:]
    errors = [line for line in big.stderr.splitlines() if line.strip()]
    assert len(errors) == 1 and "Traceback" not in big.stderr, big.stderr[-2000:]
    assert "needs" in errors[0] and "bound by the address-space limit" in errors[0]
    assert "at most about" in errors[0] and "envs per seed at rollout 8" in errors[0]
    assert not (tmp_path / "big").exists()
    assert seconds < 240  # compiling, then the line: nothing of the run itself
    small, _ = _limited_train(tmp_path, "small")
    assert small.returncode == 0, small.stderr[-2000:]
    assert len(read_metrics(tmp_path / "small" / "metrics.csv")) == 2


# ----- a sweep split to fit ----------------------------------------------------------------------
@pytest.mark.slow
def test_a_sweep_that_does_not_fit_is_split_and_trains_what_separate_runs_train(tmp_path,
                                                                                capsys):
    base = tiny()
    one, _, _ = compiled_need(base, lanes=1)
    two, _, _ = compiled_need(base, lanes=2)
    limit = (free_for(one, 1.0) + free_for(two, 1.0)) // 2  # one lane fits, two do not
    sweep = Sweep(base, parse_grid(["beta_max=0,0.1"]), tmp_path / "sweep", num_seeds=1,
                  seed=3, progress=False, devices=1, memory_limit=limit)
    sweep.train()
    assert "split into 2 programs of at most 1 lane(s)" in capsys.readouterr().out
    assert json.loads((tmp_path / "sweep" / "sweep.json").read_text())["splits"] == {"0": 1}
    assert sorted(p.name for p in (tmp_path / "sweep" / "programs").iterdir()) == ["p0-0",
                                                                                  "p0-1"]
    rows = read_metrics(tmp_path / "sweep" / "metrics.csv")
    for beta in (0.0, 0.1):
        alone = Run(base.replace(beta_max=beta), tmp_path / f"alone{beta}", seed=3,
                    progress=False, devices=1)
        alone.train()
        theirs = read_metrics(tmp_path / f"alone{beta}" / "metrics.csv")
        ours = [r for r in rows if r["beta_max"] == pytest.approx(beta)]
        assert len(ours) == len(theirs) == 1
        for k in theirs[0].keys() - {"steps_per_s"}:
            np.testing.assert_allclose(ours[0][k], theirs[0][k], rtol=1e-6, err_msg=k)
    resumed = Sweep(None, None, tmp_path / "sweep", resume=True, progress=False)
    assert resumed.splits == {0: 1} and len(resumed.parts(0)) == 2
