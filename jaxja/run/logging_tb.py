"""TensorBoard logging of a run (tensorboardX, no TensorFlow): `jaxja train --tensorboard`.

RUN/tensorboard/seed_N/ holds one event file per seed: every metric of metrics.csv as a scalar
at step = env_steps, and the run's config as text. The runner calls `write` between chunks,
on host values (never from inside jit); `tensorboard --logdir RUN/tensorboard` shows the seeds
as runs side by side. A resumed run purges the steps it rewrites (TensorBoard's purge_step).
"""

from __future__ import annotations

import json
import os
import pathlib
import uuid
from collections.abc import Sequence
from typing import Any

import numpy as np


def _summary_writer():
    try:
        from tensorboardX import SummaryWriter
    except ModuleNotFoundError as err:
        raise ModuleNotFoundError("--tensorboard needs tensorboardX: pip install "
                                  "'jaxja[tensorboard]' (or pip install tensorboardX)",
                                  name="tensorboardX") from err
    return SummaryWriter


class TensorBoardWriter:
    """Per-seed event files under `run_dir/tensorboard/`; `write(chunk, metrics_per_seed)` after
    each chunk (metric -> values [num_seeds]), `close()` at the end."""

    def __init__(self, run_dir: str | pathlib.Path, config: Any, seeds: Sequence[int]):
        self.SummaryWriter = _summary_writer()  # fail before anything compiles
        self.root = pathlib.Path(run_dir) / "tensorboard"
        self.seeds = list(seeds)
        self.config_text = _config_markdown(config)
        self._writers: dict[int, Any] = {}

    def _writer(self, seed: int, first_step: int):
        if seed not in self._writers:
            logdir = self.root / f"seed_{seed}"
            resumed = logdir.exists() and any(logdir.iterdir())
            # A resumed run rewrites the chunks after its checkpoint: drop what was logged
            # from there on.
            # tensorboardX names files by the second: a unique suffix keeps a quick resume
            # from overwriting the first file.
            writer = self.SummaryWriter(str(logdir), purge_step=first_step if resumed else None,
                                        filename_suffix=f".{os.getpid()}.{uuid.uuid4().hex[:8]}")
            if not resumed:
                writer.add_text("config", self.config_text, 0)
            self._writers[seed] = writer
        return self._writers[seed]

    def write(self, chunk: int, metrics_per_seed: dict[str, Any]) -> None:
        """Every scalar metric of every seed at step env_steps (the chunk index if absent)."""
        for s, seed in enumerate(self.seeds):
            steps = metrics_per_seed.get("env_steps")
            step = int(np.asarray(steps)[s]) if steps is not None else int(chunk)
            writer = self._writer(seed, step)
            for name in sorted(metrics_per_seed):
                value = np.asarray(metrics_per_seed[name])
                if value.ndim != 1 or value.dtype.kind not in "biuf":
                    continue  # per-seed scalars only (what metrics.csv holds)
                writer.add_scalar(name, float(value[s]), step)
            writer.add_scalar("chunk", float(chunk), step)
            writer.flush()

    def close(self) -> None:
        for writer in self._writers.values():
            writer.close()
        self._writers.clear()


def _config_markdown(config: Any) -> str:
    """The config as an indented (code-block) JSON text, as TensorBoard's text tab shows it."""
    text = config if isinstance(config, str) else json.dumps(config, indent=2, default=str)
    return "\n".join("    " + line for line in text.splitlines())
