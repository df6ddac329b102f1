"""The runner: compiles one chunk of updates for all seeds (vmap) and drives it from Python,
writing metrics, checkpoints and plots between chunks, and resuming interrupted runs.

A run directory holds config.json, metrics.csv (one row per seed and evaluation point),
checkpoints/ (orbax, the last two chunk ends) and curves.png.
"""

from __future__ import annotations

import csv
import json
import math
import pathlib
import shutil
import time
from typing import Any

import jax
import numpy as np
from tqdm.auto import tqdm

from jaxja.checkpoints import Checkpoints
from jaxja.config import TrainConfig
from jaxja.learner import make_learner
from jaxja.plots import plot_runs, read_metrics

FIRST_COLUMNS = ("seed", "chunk", "env_steps", "eval_return", "train_return", "ja_bonus",
                 "divergence", "entropy", "steps_per_s")


class NonFiniteLossError(RuntimeError):
    pass


class RunDirError(RuntimeError):
    pass


def seed_keys(seed: int, num_seeds: int) -> jax.Array:
    """Seed s of a run uses PRNGKey(seed + s), whatever the number of seeds beside it."""
    return jax.vmap(jax.random.PRNGKey)(seed + np.arange(num_seeds))


def prepare_dir(out: pathlib.Path, resume: bool, overwrite: bool) -> None:
    if resume:
        if not (out / "config.json").exists():
            raise RunDirError(f"--resume: {out} holds no run (config.json is missing)")
        return
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise RunDirError(f"{out} exists and is not empty: pass --resume to continue the "
                              "run in it or --overwrite to replace it")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


class Run:
    """A training run of `num_seeds` seeds in one compiled program."""

    def __init__(self, config: TrainConfig | None, out: str | pathlib.Path, num_seeds: int = 1,
                 seed: int = 0, resume: bool = False, overwrite: bool = False,
                 progress: bool = True, tensorboard: bool = False):
        self.out = pathlib.Path(out)
        if num_seeds < 1:
            raise ValueError(f"num_seeds={num_seeds}: must be >= 1")
        if not resume:
            config = config.validate()  # before touching the directory or compiling
        prepare_dir(self.out, resume, overwrite)
        meta_path = self.out / "run.json"
        if resume:
            config = TrainConfig.from_dict(json.loads((self.out / "config.json").read_text()))
            meta = json.loads(meta_path.read_text())
            num_seeds, seed = meta["num_seeds"], meta["seed"]
        else:
            (self.out / "config.json").write_text(config.to_json())
            meta_path.write_text(json.dumps({"num_seeds": num_seeds, "seed": seed}))
        self.config, self.num_seeds, self.seed = config, num_seeds, seed
        self.tensorboard = None  # jaxja/logging_tb.py: RUN/tensorboard/seed_N/
        if tensorboard:
            from jaxja.logging_tb import TensorBoardWriter

            self.tensorboard = TensorBoardWriter(self.out, config.to_json(),
                                                 range(seed, seed + num_seeds))
        self.progress = progress
        self.learner = make_learner(config)
        self.checkpoints = Checkpoints(self.out)
        self._init = jax.jit(jax.vmap(self.learner.init))
        self._chunk = jax.jit(jax.vmap(self.learner.chunk))

    # ----- state ---------------------------------------------------------------------------
    def initial_state(self, truncate: bool = True) -> tuple[Any, int]:
        """(state, chunks done): fresh, or the latest checkpoint of a resumed run."""
        keys = seed_keys(self.seed, self.num_seeds)
        latest = self.checkpoints.latest()
        if latest is None:
            return self._init(keys), 0
        like = jax.eval_shape(self._init, keys)
        state = self.checkpoints.restore(latest, like)
        if truncate:
            self._truncate_metrics(latest)
        return state, latest

    def _truncate_metrics(self, chunks_done: int) -> None:
        path = self.out / "metrics.csv"
        if not path.exists():
            return
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
            fields = rows[0].keys() if rows else None
        keep = [r for r in rows if int(r["chunk"]) < chunks_done]
        with open(path, "w", newline="") as f:
            if fields is not None:
                w = csv.DictWriter(f, fieldnames=list(fields))
                w.writeheader()
                w.writerows(keep)

    # ----- the loop ------------------------------------------------------------------------
    def train(self, stop_after: int | None = None) -> Any:
        """Run every remaining chunk (or `stop_after` more); returns the final state."""
        state, done = self.initial_state()
        total = self.config.num_chunks
        todo = total if stop_after is None else min(total, done + stop_after)
        bar = tqdm(total=total * self.config.steps_per_chunk, initial=done *
                   self.config.steps_per_chunk, unit="step", disable=not self.progress,
                   desc=f"{self.config.method} {self.config.env}", dynamic_ncols=True)
        if done < todo:
            t0 = time.perf_counter()
            step = self._chunk.lower(state).compile()
            self.compile_seconds = time.perf_counter() - t0
            bar.write(f"compiled one chunk ({self.config.updates_per_chunk} updates + "
                      f"evaluation) for {self.num_seeds} seed(s) in {self.compile_seconds:.1f} s")
        for chunk in range(done, todo):
            t0 = time.perf_counter()
            new_state, metrics = step(state)
            metrics = jax.device_get(metrics)
            seconds = time.perf_counter() - t0
            self._check_finite(metrics, chunk)
            state = new_state
            steps_per_s = self.config.steps_per_chunk * self.num_seeds / seconds
            self._write_metrics(chunk, metrics, steps_per_s)
            if self.tensorboard is not None:
                self.tensorboard.write(chunk, {**metrics, "steps_per_s": np.full(
                    self.num_seeds, round(steps_per_s, 1))})
            self.checkpoints.save(chunk + 1, state)
            bar.update(self.config.steps_per_chunk)
            bar.set_postfix(eval_return=f"{np.mean(metrics['eval_return']):.2f}",
                            steps_per_s=f"{steps_per_s:,.0f}")
        bar.close()
        if self.tensorboard is not None:
            self.tensorboard.close()
        self.plot()
        return state

    def _check_finite(self, metrics: dict[str, np.ndarray], chunk: int) -> None:
        bad = np.asarray(metrics["first_nonfinite_update"])
        if (bad >= 0).any():
            seed = int(np.argmax(bad >= 0))
            raise NonFiniteLossError(
                f"non-finite loss at update {int(bad[seed])} (seed {self.seed + seed}, chunk "
                f"{chunk}); the run stopped and its last good checkpoint is chunk {chunk} in "
                f"{self.out / 'checkpoints'}")

    def _write_metrics(self, chunk: int, metrics: dict[str, np.ndarray],
                       steps_per_s: float) -> None:
        path = self.out / "metrics.csv"
        names = [k for k in FIRST_COLUMNS if k in metrics or k in ("seed", "chunk",
                                                                   "steps_per_s")]
        names += sorted(k for k in metrics if k not in names)
        new = not path.exists()
        with open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=names)
            if new:
                w.writeheader()
            for s in range(self.num_seeds):
                row = {k: _scalar(metrics[k][s]) for k in metrics}
                row.update(seed=self.seed + s, chunk=chunk, steps_per_s=round(steps_per_s, 1))
                w.writerow(row)

    def plot(self) -> pathlib.Path:
        path = self.out / "curves.png"
        rows = read_metrics(self.out / "metrics.csv")
        plot_runs({self.config.method: rows}, path,
                  title=f"{self.config.env}: {self.num_seeds} seed(s)")
        return path


def _scalar(x: Any) -> float | int:
    x = np.asarray(x).item()
    if isinstance(x, float) and not math.isfinite(x):
        return float("nan")
    return round(x, 6) if isinstance(x, float) else x
