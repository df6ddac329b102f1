"""Run directories written before MADDPG's settings were grouped (config.json with flat
maddpg_* keys, and options since removed, off) still read, resume and evaluate.

tests/data/old-run-ippo is a tiny run (`jaxja train --preset tiny --env Meetup --method ippo
--seeds 2`) written by that older version, with its checkpoint after chunk 1 of 2 and both
chunks' metrics: resuming it must recompute chunk 2's training exactly as the older version
did. Its greedy evaluation draws other episodes since the rollout primitive's keys changed
(each step's key split in three, as training splits it), so those columns are recomputed.
"""

import csv
import json
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

from jaxja.config import TrainConfig
from jaxja.run import rundir
from jaxja.run.finished import evaluate_run

OLD = pathlib.Path(__file__).resolve().parents[1] / "data" / "old-run-ippo"
pytestmark = pytest.mark.xdist_group("old_runs")


def _rows(path):
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k != "steps_per_s"} for r in csv.DictReader(f)]


def test_the_old_config_has_flat_keys_and_reads_into_the_nested_settings():
    flat = json.loads((OLD / "config.json").read_text())
    assert flat["maddpg_batch_size"] == 1024 and "maddpg" not in flat
    assert flat["maddpg_n_step"] == 1 and flat["maddpg_ent_coef"] == 0.0  # removed, off
    config, seeds, seed = rundir.read_config(OLD)
    assert (seeds, seed) == (2, 0)
    assert config.maddpg.batch_size == 1024 and config.maddpg.lr == flat["maddpg_lr"]
    assert config.method == "ippo" and config.total_steps == 256
    assert flat["maddpg_critic"] == "action_input"  # removed since, off: read
    assert not hasattr(config.maddpg, "critic")
    assert TrainConfig.from_dict(config.to_dict()) == config  # the new form round-trips


def test_a_removed_option_that_was_on_is_refused_by_name():
    flat = json.loads((OLD / "config.json").read_text())
    with pytest.raises(ValueError, match=r"maddpg_n_step=3: this option was removed"):
        TrainConfig.from_dict({**flat, "maddpg_n_step": 3})


def test_the_old_run_resumes_to_the_older_versions_metrics(tmp_path):
    run_dir = tmp_path / "old"
    shutil.copytree(OLD, run_dir)
    old_rows = _rows(OLD / "metrics.csv")
    # as a user resumes it: the CLI, XLA's own optimisation (not the suite's -O0)
    env = {**os.environ, "XLA_FLAGS": ""}
    subprocess.run([sys.executable, "-m", "jaxja", "train", "--out", str(run_dir), "--resume",
                    "--no-progress", "--no-attention"], check=True, env=env,
                   capture_output=True)
    new_rows = _rows(run_dir / "metrics.csv")
    assert [r["chunk"] for r in new_rows] == [r["chunk"] for r in old_rows]
    trained = lambda rows: [{k: v for k, v in r.items() if not k.startswith("eval_")}  # noqa: E731
                            for r in rows]
    assert trained(new_rows) == trained(old_rows)  # chunk 2's training recomputed, bitwise
    assert [r.keys() for r in new_rows] == [r.keys() for r in old_rows]
    kept = [r for r in new_rows if r["chunk"] == "0"]
    assert kept == [r for r in old_rows if r["chunk"] == "0"]  # chunk 1's rows as written
    result = evaluate_run(run_dir, episodes=2)
    assert result["env_steps"] == 256 and len(result["per_seed"]["eval_return"]) == 2


def test_a_removed_net_option_reads_when_off_and_is_refused_when_on():
    """`conv_impl` ("conv": a reference 20-30x slower in scans) was removed; older config
    files recorded "patches"."""
    d = TrainConfig().to_dict()
    d["net"]["conv_impl"] = "patches"
    assert TrainConfig.from_dict(d) == TrainConfig()
    d["net"]["conv_impl"] = "conv"
    with pytest.raises(ValueError, match="net.conv_impl='conv': this option was removed"):
        TrainConfig.from_dict(d)
