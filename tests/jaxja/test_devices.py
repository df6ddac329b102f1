"""Seeds split over devices: the same metrics and parameters on 4 (forced host) devices as on 1,
and clear errors for device counts that do not fit.

Not bitwise: with 1 seed per device XLA vectorises each seed's arithmetic differently from a
batch of 4 on one device, so parameters differ in the last bits (about 1e-8 after a tiny run).
"""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from jaxja.config import preset
from jaxja.run.devices import seed_devices
from jaxja.run.rundir import read_metrics
from jaxja.run.runner import Run

# Runs in a subprocess: the host device count must be set before JAX starts.
FOUR_DEVICES = textwrap.dedent("""
    import sys, jax, numpy as np
    from jaxja.config import preset
    from jaxja.run.runner import Run
    assert jax.local_device_count() == 4, jax.devices()
    cfg = preset("tiny", env="Meetup", method="ja")
    states = {}
    for d in (1, 4):
        run = Run(cfg, f"{sys.argv[1]}/d{d}", num_seeds=4, progress=False, devices=d)
        states[d] = run.train()
        assert run.num_devices == d
    resumed, _ = run.initial_state(truncate=False)  # the 4-device run, from its checkpoint
    shards = {s.device for s in jax.tree.leaves(resumed.params)[0].addressable_shards}
    assert len(shards) == 4, shards
    worst = 0.0
    for a, b in zip(jax.tree.leaves(states[1]), jax.tree.leaves(states[4]), strict=True):
        a, b = np.asarray(a), np.asarray(b)
        if a.dtype.kind == "f":
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
            worst = max(worst, float(np.abs(a - b).max(initial=0.0)))
        else:
            np.testing.assert_array_equal(a, b)
    print("same", worst)
""")


@pytest.mark.slow
def test_four_devices_train_the_same_as_one(tmp_path):
    env = {**os.environ, "XLA_FLAGS": os.environ.get("XLA_FLAGS", "")
           + " --xla_force_host_platform_device_count=4"}
    out = subprocess.run([sys.executable, "-c", FOUR_DEVICES, str(tmp_path)], env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "same" in out.stdout
    one, four = (read_metrics(tmp_path / d / "metrics.csv") for d in ("d1", "d4"))
    assert len(one) == len(four) == 4 * 2
    for a, b in zip(one, four, strict=True):
        for k in a.keys() - {"steps_per_s"}:
            np.testing.assert_allclose(a[k], b[k], rtol=1e-4, atol=1e-5, err_msg=k)


def test_device_counts_that_do_not_fit_are_named_before_anything_is_written(tmp_path):
    # the worker may hold host devices already: an in-process `jaxja train --seeds 2` that
    # started JAX there made them (jaxja.run.devices.use_host_devices)
    import jax

    have = jax.local_device_count()
    with pytest.raises(ValueError, match=f"this process has {have}"):
        Run(preset("tiny"), tmp_path / "run", num_seeds=2 * (have + 1), devices=have + 1)
    assert not (tmp_path / "run").exists()
    # the default: all local devices the seeds divide over, for every method
    assert seed_devices(2 * have) == have


def test_default_uses_the_devices_the_seeds_divide_over(monkeypatch):
    import jax

    monkeypatch.setattr(jax, "local_device_count", lambda: 4)
    assert seed_devices(6) == 2
    assert seed_devices(8) == 4
    with pytest.raises(ValueError, match=r"--devices one of \[1, 3\]"):
        seed_devices(3, 2)


@pytest.mark.parametrize("seeds, expected", [(1, 1), (2, 2), (5, 5), (7, 7), (9, 3), (10, 5),
                                             (16, 8), (27, 3)])
def test_host_devices_for_is_the_largest_divisor_up_to_eight(seeds, expected):
    from jaxja.run.devices import host_devices_for

    assert host_devices_for(seeds) == expected
    assert host_devices_for(seeds, devices=3) == 3  # --devices asks for its own


HOST_SPLIT = textwrap.dedent("""
    import sys, jax
    from jaxja.run.devices import use_host_devices
    print("set", use_host_devices(int(sys.argv[1])))
    print("devices", jax.local_device_count())
    print("again", use_host_devices(2))  # JAX has started: nothing changes
""")


@pytest.mark.parametrize("flags, seeds, expected", [
    ("", 5, "set 5|devices 5|again None"),
    ("", 1, "set 1|devices 1|again None"),
    (" --xla_force_host_platform_device_count=3", 2, "set None|devices 3|again None"),
])
def test_use_host_devices_before_jax_starts(flags, seeds, expected):
    env = {**os.environ, "XLA_FLAGS": os.environ.get("XLA_FLAGS", "") + flags,
           "JAX_PLATFORMS": "cpu"}
    out = subprocess.run([sys.executable, "-c", HOST_SPLIT, str(seeds)], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "|".join(out.stdout.split("\n")[:3]) == expected


@pytest.mark.parametrize("method", ["ja", "maddpg"])
def test_the_cli_splits_the_seeds_over_host_devices(tmp_path, method):
    # a fresh process: `jaxja train --seeds 2` on CPU runs its seeds on 2 host devices, MADDPG's
    # too (its `small` program hung there until the orthogonal init stopped calling LAPACK:
    # tests/jaxja/test_init.py)
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    out = subprocess.run([sys.executable, "-m", "jaxja", "train", "--preset", "tiny",
                          "--method", method, "--seeds", "2", "--total-steps", "128", "--out",
                          str(tmp_path / "r"), "--no-progress", "--no-attention"], env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "seeds split over 2 devices" in out.stdout + out.stderr
