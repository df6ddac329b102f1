"""A sweep killed mid-way (SIGKILL from outside, or in the middle of the writes between
chunks), or resumed over a damaged checkpoint of one of its programs, ends with the tables of
a sweep that ran uninterrupted."""

import csv
import pathlib
import signal
import subprocess
import sys
import time

import pytest

from jaxja.config import preset
from jaxja.run.sweep import Sweep, parse_grid

# Its module-scoped fixture is costly: keep the module on one xdist worker (--dist loadgroup).
pytestmark = pytest.mark.xdist_group("test_sweep_faults")

GRID = ["lr=1e-3,3e-3", "lstm_size=8,16"]  # lstm_size shapes the program: 2 programs
BASE = preset("tiny", env="Meetup", method="ja", total_steps=512)  # 4 chunks
FLAGS = ["--env", "Meetup", "--method", "ja", "--preset", "tiny", "--total-steps", "512",
         "--seeds", "2", "--no-progress", "--devices", "1",
         *[f for g in GRID for f in ("--grid", g)]]
KILL_DURING = pathlib.Path(__file__).with_name("kill_during.py")


def table(path, drop=("steps_per_s",)):
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(f)]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "ref"
    Sweep(BASE, parse_grid(GRID), out, num_seeds=2, progress=False, devices=1).train()
    return out


def sweep(out, *flags, kill=None):
    """`jaxja sweep` in a subprocess; kill=(WHAT, N) kills it in the N-th write of WHAT."""
    hook = [str(KILL_DURING), *map(str, kill)] if kill else ["-m", "jaxja"]
    return subprocess.Popen([sys.executable, *hook, "sweep", "--out", str(out), *flags],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def killed(proc):
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == -signal.SIGKILL, err[-3000:]


@pytest.mark.slow
def test_kills_mid_sweep_and_a_damaged_checkpoint_resume_to_the_same_tables(reference,
                                                                            tmp_path):
    out = tmp_path / "sweep"
    killed(sweep(out, *FLAGS, kill=("metrics", 2)))  # program 0's chunk 1 rows, torn
    assert (out / "programs" / "p0" / "checkpoints" / "1").is_dir()
    killed(sweep(out, "--resume", kill=("checkpoint", 2)))  # a chunk's state, half-saved
    killed(sweep(out, "--resume", kill=("tables", 1)))  # program 0 done, its tables half
    assert (out / "programs" / "p0" / "checkpoints" / "4").is_dir()

    proc = sweep(out, "--resume")  # killed from outside once program 1 saved a chunk
    first = out / "programs" / "p1" / "checkpoints" / "1"
    t0 = time.time()
    while not first.exists() and proc.poll() is None and time.time() - t0 < 600:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    killed(proc)

    latest = max((out / "programs" / "p1" / "checkpoints").iterdir(), key=lambda p: int(p.name))
    for f in latest.rglob("*"):
        if f.is_file():
            f.write_bytes(b"\xff" * 17)
    with pytest.warns(UserWarning, match=f"checkpoint {latest.name} .* is damaged"):
        Sweep(None, None, out, resume=True, progress=False, devices=1).train()

    assert table(out / "metrics.csv") == table(reference / "metrics.csv")
    assert table(out / "summary.csv") == table(reference / "summary.csv")
    assert not list(out.rglob("*.tmp"))  # nothing half-written left behind
    assert (out / "sweep_lr.png").stat().st_size > 1000
