"""`jaxja train --tensorboard`: every metric of metrics.csv, per seed at step = env_steps, and
the config as text, read back from the event files (TFRecord framing parsed here, events
decoded with tensorboardX's protobufs: no TensorFlow, no tensorboard package)."""

import csv
import json
import pathlib
import struct

import numpy as np
import pytest

pytest.importorskip("tensorboardX")
from tensorboardX.proto import event_pb2  # noqa: E402

from jaxja.cli.commands import main  # noqa: E402
from jaxja.run.logging_tb import TensorBoardWriter  # noqa: E402


def read_events(logdir: pathlib.Path) -> list:
    """Every Event of every event file in `logdir` (TFRecord: u64 length, u32 crc, data,
    u32 crc)."""
    events = []
    for path in sorted(logdir.glob("events.out.tfevents.*")):
        data = path.read_bytes()
        i = 0
        while i < len(data):
            (length,) = struct.unpack("<Q", data[i:i + 8])
            events.append(event_pb2.Event.FromString(data[i + 12:i + 12 + length]))
            i += 12 + length + 4
    return events


def scalars(events) -> dict[str, list[tuple[int, float]]]:
    out: dict = {}
    for e in events:
        for v in e.summary.value:
            if v.HasField("simple_value") or v.metadata.plugin_data.plugin_name == "scalars":
                out.setdefault(v.tag, []).append((e.step, v.simple_value))
    return out


@pytest.mark.slow
def test_train_tensorboard_writes_every_metric(tmp_path):
    out = tmp_path / "run"
    rc = main(["train", "--preset", "tiny", "--env", "StagHunt", "--method", "attention",
               "--seeds", "2", "--seed", "3", "--out", str(out), "--tensorboard",
               "--no-progress", "--no-attention"])
    assert rc == 0
    with open(out / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert {r["seed"] for r in rows} == {"3", "4"}
    assert sorted(p.name for p in (out / "tensorboard").iterdir()) == ["seed_3", "seed_4"]
    for seed in ("3", "4"):
        events = read_events(out / "tensorboard" / f"seed_{seed}")
        got = scalars(events)
        mine = [r for r in rows if r["seed"] == seed]
        assert set(got) == (set(mine[0]) - {"seed"}), "every metric (chunk included)"
        for name in got:
            steps = [s for s, _ in got[name]]
            assert steps == [int(r["env_steps"]) for r in mine], name
            np.testing.assert_allclose([v for _, v in got[name]],
                                       [float(r[name]) for r in mine], rtol=1e-5, atol=1e-6,
                                       err_msg=name)
        texts = [v for e in events for v in e.summary.value if v.tag.startswith("config")]
        assert len(texts) == 1
        text = texts[0].tensor.string_val[0].decode()
        assert json.loads("\n".join(line[4:] for line in text.splitlines())) == json.loads(
            (out / "config.json").read_text())


def test_writer_skips_non_scalars_and_purges_on_resume(tmp_path):
    metrics = {"env_steps": np.array([128, 128]), "eval_return": np.array([0.5, 1.5]),
               "per_agent": np.zeros((2, 3))}
    w = TensorBoardWriter(tmp_path, '{"env": "X"}', [0, 1])
    w.write(0, metrics)
    w.write(1, {**metrics, "env_steps": np.array([256, 256])})
    w.close()
    got = scalars(read_events(tmp_path / "tensorboard" / "seed_1"))
    assert set(got) == {"env_steps", "eval_return", "chunk"}
    assert got["eval_return"] == [(128, 1.5), (256, 1.5)]
    # Resumed from chunk 1: the new writer's first event purges steps >= 256.
    w = TensorBoardWriter(tmp_path, '{"env": "X"}', [0, 1])
    w.write(1, {**metrics, "env_steps": np.array([256, 256])})
    w.close()
    events = read_events(tmp_path / "tensorboard" / "seed_0")
    assert any(e.HasField("session_log") and e.step == 256 for e in events)
    assert sum(v.tag.startswith("config") for e in events for v in e.summary.value) == 1
