"""Interrupted, damaged, crowded and full runs lose nothing, and say what to do in one line."""

import csv
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import jax.numpy as jnp
import pytest

from jaxja.cli.commands import main
from jaxja.config import preset
from jaxja.run import rundir
from jaxja.run.interrupts import RunInterrupted
from jaxja.run.runner import NonFiniteLossError, Run

# Its module-scoped fixture is costly: keep the module on one xdist worker (--dist loadgroup).
pytestmark = pytest.mark.xdist_group("test_reliability")

CFG = preset("tiny", method="attention", total_steps=640)  # 5 chunks of 2 updates
# --devices 1: the CLI would split 2 seeds over 2 host devices, not bitwise the in-process
# reference's arithmetic (tests/jaxja/test_devices.py)
TINY_FLAGS = ["--preset", "tiny", "--method", "attention", "--total-steps", "640",
              "--no-progress", "--no-attention", "--devices", "1"]


def rows(run_dir):
    with open(pathlib.Path(run_dir) / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "steps_per_s"} for r in csv.DictReader(f)]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "run"
    Run(CFG, out, num_seeds=2, progress=False).train()
    return rows(out)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    """A persistent compilation cache the subprocesses share: one compile, not one each."""
    return tmp_path_factory.mktemp("xla-cache")


def jaxja(args, cache_dir, **kw):
    env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": str(cache_dir),
           "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
           "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "0"}
    return subprocess.Popen([sys.executable, "-m", "jaxja", *args], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def wait_for_rows(path, n, proc, timeout=400):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if path.exists() and len(path.read_text().splitlines()) >= 1 + n:
            return
        if proc.poll() is not None:
            pytest.fail(f"the run ended early: {proc.communicate()[1][-2000:]}")
        time.sleep(0.2)
    pytest.fail("no metrics row in time")


@pytest.mark.slow
def test_sigint_and_sigterm_stop_cleanly_and_resume_ends_equal(tmp_path, reference, cache_dir):
    out = tmp_path / "run"
    for signum, flags in ((signal.SIGINT, ["--seeds", "2"]), (signal.SIGTERM, ["--resume"])):
        proc = jaxja(["train", "--out", str(out), *TINY_FLAGS, *flags], cache_dir)
        done_rows = len(rows(out)) if (out / "metrics.csv").exists() else 0
        wait_for_rows(out / "metrics.csv", done_rows + 2, proc)
        t0 = time.time()
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
        assert time.time() - t0 < 30, "did not stop within seconds"
        assert proc.returncode == 128 + signum, err
        assert "Traceback" not in err
        assert f"stopped by {signal.Signals(signum).name}" in err and "--resume" in err
        assert not (out / rundir.LOCK).exists()
        got = rows(out)
        assert got == reference[:len(got)]  # only whole chunks, all of them right
    proc = jaxja(["train", "--out", str(out), "--resume", "--no-progress", "--no-attention",
                  "--devices", "1"], cache_dir)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert rows(out) == reference


@pytest.mark.slow
def test_a_damaged_latest_checkpoint_falls_back_to_the_previous(tmp_path, reference):
    out = tmp_path / "run"
    Run(CFG, out, num_seeds=2, progress=False).train(stop_after=3)
    latest = out / "checkpoints" / "3"
    for f in latest.rglob("*"):
        if f.is_file():
            f.write_bytes(b"\xff" * 17)
    with pytest.warns(UserWarning, match=r"checkpoint 3 .* is damaged .*falling back to "
                                         r"checkpoint 2"):
        Run(None, out, resume=True, progress=False).train()
    assert (out / "checkpoints-damaged" / "3").is_dir()  # kept for inspection
    assert rows(out) == reference  # rows past chunk 2 rewritten, none duplicated


def test_a_live_holder_is_refused_and_a_dead_one_taken_over(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    rundir.write_config(out, CFG, 1, 0)
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    try:
        lock = {"pid": holder.pid, "host": os.uname().nodename, "started": "now"}
        (out / rundir.LOCK).write_text(json.dumps(lock))
        before = sorted(p.name for p in out.iterdir())
        for flags in (["--resume"], ["--overwrite", *TINY_FLAGS]):
            assert main(["train", "--out", str(out), *flags]) == 1
            err = capsys.readouterr().err
            assert f"in use by process {holder.pid}" in err and err.count("\n") == 1
        assert sorted(p.name for p in out.iterdir()) == before  # nothing touched
    finally:
        holder.kill()
        holder.wait()
    with pytest.warns(UserWarning, match="stale lock"):
        release = rundir.acquire(out)  # the holder is dead now
    assert json.loads((out / rundir.LOCK).read_text())["pid"] == os.getpid()
    release()
    assert not (out / rundir.LOCK).exists()


@pytest.mark.parametrize("edit, message", [
    (lambda text: text[:40], "config.json is not valid JSON"),
    (lambda text: text.replace('"lr": 0.001', '"lr": "fast"'), "lr='fast'"),
    (lambda text: text.replace('"num_envs": 8', '"num_envs": -3'), "num_envs=-3"),
    (lambda text: text.replace('"conv_filters": 4', '"conv_filters": 4, "colour": 1'),
     "net.colour"),
])
@pytest.mark.parametrize("command", ["train", "eval", "attention"])
def test_a_garbled_config_is_named_without_a_traceback(tmp_path, capsys, edit, message,
                                                       command):
    out = tmp_path / "run"
    out.mkdir()
    rundir.write_config(out, CFG, 1, 0)
    path = out / "config.json"
    text = path.read_text()
    path.write_text(edit(text))
    assert path.read_text() != text
    argv = {"train": ["train", "--out", str(out), "--resume"],
            "eval": ["eval", "--run", str(out)],
            "attention": ["attention", "--run", str(out), "--out", str(tmp_path / "a.gif")]}
    assert main(argv[command]) == 1
    err = capsys.readouterr().err
    assert message in err and "config.json" in err and "Traceback" not in err


def test_a_non_finite_env_reward_stops_the_run_naming_the_env(tmp_path, monkeypatch):
    from jaxja_envs import registry
    from jaxja_envs.envs import Meetup

    class Broken(Meetup):
        def _end_step(self, seed, state, reward, counts):
            state, reward, met, counts = super()._end_step(seed, state, reward, counts)
            return state, jnp.where(state.step_count == 3, jnp.nan, reward), met, counts

    monkeypatch.setitem(registry._REGISTRY, "BrokenMeetup", (Broken, {}))
    run = Run(CFG.replace(env="BrokenMeetup"), tmp_path / "run", progress=False)
    with pytest.raises(NonFiniteLossError, match=r"environment BrokenMeetup returned a "
                                                 r"non-finite reward at update 0"):
        run.train()


def _mount_tmpfs(size: str) -> pathlib.Path | None:
    where = pathlib.Path(tempfile.mkdtemp(prefix="jaxja-full-"))
    ok = shutil.which("mount") and subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
        capture_output=True).returncode == 0
    return where if ok else None


@pytest.mark.slow
def test_a_full_disk_stops_with_the_path_and_keeps_what_was_written(cache_dir):
    where = _mount_tmpfs("600k")
    if where is None:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        out = where / "run"
        proc = jaxja(["train", "--out", str(out), *TINY_FLAGS, "--total-steps", "100000"],
                     cache_dir)
        _, err = proc.communicate(timeout=600)
        assert proc.returncode == 1, err
        assert "no space left on the device writing" in err and "Traceback" not in err
        lines = err.strip().splitlines()  # the disk warning before the run, then the error
        assert len(lines) == 2 and "no space left" in lines[-1], err
        assert lines[0].startswith("jaxja: warning: ") and "the disk has" in lines[0], err
        json.loads((out / "config.json").read_text())  # intact
        fields, complete = rundir.read_rows(out / "metrics.csv")
        text = (out / "metrics.csv").read_text() if (out / "metrics.csv").exists() else ""
        assert len(complete) == max(0, len(text.splitlines()) - 1)  # no half-written row
    finally:
        subprocess.run(["umount", str(where)], capture_output=True)
        shutil.rmtree(where, ignore_errors=True)


@pytest.mark.parametrize("other", [
    {"a": jnp.zeros((2, 5)), "b": jnp.ones((3,), jnp.int32)},  # an array of another shape
    {"a": jnp.zeros((2, 4)), "b": jnp.ones((3,), jnp.int32), "c": jnp.zeros(2)},  # one more
], ids=["shape", "count"])
def test_a_checkpoint_of_another_state_is_refused_and_left_in_place(tmp_path, other):
    # regression: orbax restored an array of another shape as it was saved (a later error
    # inside the program), and a checkpoint of another structure was taken for a damaged one
    # and moved aside
    from jaxja.run.checkpoints import CheckpointMismatch, Checkpoints

    ckpt = Checkpoints(tmp_path)
    saved = {"a": jnp.arange(8.0).reshape(2, 4), "b": jnp.ones((3,), jnp.int32)}
    ckpt.save(1, saved)
    assert jnp.array_equal(ckpt.restore(1, saved)["a"], saved["a"])
    with pytest.raises(CheckpointMismatch, match="holds another training state.*new --out"):
        ckpt.restore_latest_good(other)
    assert ckpt.latest() == 1 and not (tmp_path / "checkpoints-damaged").exists()
    ckpt.close()


@pytest.mark.slow
def test_a_signal_during_the_last_chunks_writes_finishes_the_run_then_stops(tmp_path):
    """It was swallowed: the last chunk's writes ended, the run returned as if no signal had
    come (a study went on to its next run), or a signal during the final plot killed the
    process before curves.png was written."""
    out = tmp_path / "run"
    cfg = CFG.replace(total_steps=256)  # 2 chunks

    def signal_at_the_last(steps, seen=[]):  # noqa: B006  (counts the chunks)
        seen.append(steps)
        if len(seen) == cfg.num_chunks:
            os.kill(os.getpid(), signal.SIGTERM)

    with pytest.raises(RunInterrupted, match=r"stopped by SIGTERM: .* holds chunks 0\.\.1 of 2"):
        Run(cfg, out, num_seeds=1, progress=False).train(handle_signals=True,
                                                         on_chunk=signal_at_the_last)
    assert (out / "curves.png").stat().st_size > 1000
    assert len(rows(out)) == cfg.num_chunks
    assert not (out / rundir.LOCK).exists()
