"""Several processes (jax.distributed over gloo on 127.0.0.1, one CPU device each) train one
run: the same metrics as one process, fresh and after a resume (restored by process 0 and
broadcast to the others), and clear errors for settings that cannot start or differ between
processes, and a process that dies takes the others down within seconds, in one line."""

import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from jaxja.config import preset
from jaxja.run import rundir
from jaxja.run.distributed import LOST_EXIT_CODE, check_settings, settings_from_env
from jaxja.run.rundir import read_metrics
from jaxja.run.runner import Run

FLAGS = ["--env", "Meetup", "--method", "ja", "--preset", "tiny", "--seeds", "2",
         "--no-progress", "--no-attention"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(out, *extra, per_process=None):
    """`jaxja train` as 2 processes on this machine."""
    port = _free_port()
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    procs = []
    for i in range(2):
        flags = FLAGS + ["--out", str(out), "--coordinator", f"127.0.0.1:{port}",
                         "--num-processes", "2", "--process-id", str(i), *extra,
                         *(per_process[i] if per_process else [])]
        procs.append(subprocess.Popen([sys.executable, "-m", "jaxja", "train", *flags],
                                      env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True))
    return procs


def launch(out, *extra, per_process=None, timeout=420):
    """[(returncode, stdout, stderr)] of `start`'s processes, run to their end."""
    procs = start(out, *extra, per_process=per_process)
    results = []
    for p in procs:
        try:
            stdout, stderr = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            for q in procs:
                q.kill()
            raise
        results.append((p.returncode, stdout, stderr))
    return results


def assert_same_metrics(a, b, chunks):
    rows_a, rows_b = read_metrics(a / "metrics.csv"), read_metrics(b / "metrics.csv")
    assert len(rows_a) == len(rows_b) == 2 * chunks
    for ra, rb in zip(rows_a, rows_b, strict=True):
        assert ra.keys() == rb.keys()
        for k in ra.keys() - {"steps_per_s"}:
            np.testing.assert_allclose(ra[k], rb[k], rtol=1e-5, atol=1e-6, err_msg=k)


def wait_for(path, procs, timeout=420):
    t0 = time.time()
    while not path.exists():
        if any(p.poll() is not None for p in procs) or time.time() - t0 > timeout:
            for p in procs:
                p.kill()
            pytest.fail(f"no {path.name} in time: {procs[0].communicate()[1][-3000:]}")
        time.sleep(0.05)


@pytest.mark.slow
def test_a_killed_process_stops_the_other_in_one_line_and_resume_trains_what_one_trains(
        tmp_path):
    steps = ["--total-steps", "1024"]  # 8 chunks: process 1 dies early in the run
    cfg = preset("tiny", env="Meetup", method="ja", total_steps=1024)
    Run(cfg, tmp_path / "one", num_seeds=2, progress=False).train()

    procs = start(tmp_path / "two", *steps)
    wait_for(tmp_path / "two" / "checkpoints" / "1", procs)
    procs[1].send_signal(signal.SIGKILL)
    t0 = time.time()
    _, stderr = procs[0].communicate(timeout=120)
    assert time.time() - t0 < 120
    assert procs[0].returncode == LOST_EXIT_CODE, stderr[-3000:]
    assert "Traceback" not in stderr and " @ 0x" not in stderr  # no stack dump
    line = stderr.strip().splitlines()[-1]
    assert line.startswith("jaxja train: error: lost process 1 of 2 "), stderr
    assert "start all 2 processes again with --resume" in line
    assert not (tmp_path / "two" / rundir.LOCK).exists()

    # process 0 restores the latest checkpoint and broadcasts it; both run to the end
    results = launch(tmp_path / "two", "--resume")
    for code, _, stderr in results:
        assert code == 0, stderr[-3000:]
    assert "wrote" in results[0][1] and "wrote" not in results[1][1]  # process 0 writes
    assert_same_metrics(tmp_path / "one", tmp_path / "two", chunks=8)
    assert sorted(os.listdir(tmp_path / "two" / "checkpoints")) == ["7", "8"]


@pytest.mark.slow
def test_processes_started_with_different_settings_all_stop_naming_them(tmp_path):
    results = launch(tmp_path / "run", per_process=[["--seed", "0"], ["--seed", "1"]],
                     timeout=240)
    for code, _, stderr in results:
        assert code == 2 and "started with other settings than process 0" in stderr, stderr
    assert not (tmp_path / "run" / "metrics.csv").exists()


def test_process_settings_are_checked_before_jax_starts(monkeypatch):
    with pytest.raises(ValueError, match="must be HOST:PORT"):
        check_settings("localhost", 2, 0)
    with pytest.raises(ValueError, match="needs --num-processes P and --process-id I"):
        check_settings("127.0.0.1:1234", None, 0)
    with pytest.raises(ValueError, match="0 <= I < P"):
        check_settings("127.0.0.1:1234", 2, 2)
    with pytest.raises(ValueError, match="need --coordinator"):
        check_settings(None, 2, 0)
    check_settings("auto", None, None)
    check_settings(None, None, None)


def test_launchers_can_pass_the_settings_as_environment_variables(monkeypatch):
    monkeypatch.setenv("JAXJA_COORDINATOR", "10.0.0.1:99")
    monkeypatch.setenv("JAXJA_NUM_PROCESSES", "4")
    monkeypatch.setenv("JAXJA_PROCESS_ID", "3")
    assert settings_from_env(None, None, None) == ("10.0.0.1:99", 4, 3)
    assert settings_from_env("h:1", 2, 1) == ("h:1", 2, 1)  # flags win
    monkeypatch.setenv("JAXJA_PROCESS_ID", "three")
    with pytest.raises(ValueError, match="JAXJA_PROCESS_ID='three': must be int"):
        settings_from_env(None, None, None)
