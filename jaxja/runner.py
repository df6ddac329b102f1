"""The runner: compiles one chunk of updates for all seeds (vmap) and drives it from Python,
writing metrics, checkpoints and plots between chunks, and resuming interrupted runs.

A run directory holds config.json, metrics.csv (one row per seed and evaluation point),
checkpoints/ (orbax, the last two chunk ends) and curves.png; `jaxja.rundir` writes them so
that a crash, a full disk, a signal or a second process never damages what is there.
"""

from __future__ import annotations

import math
import pathlib
import signal
import time
from collections.abc import Callable
from typing import Any

import jax
import numpy as np
from tqdm.auto import tqdm

from jaxja import rundir
from jaxja.checkpoints import Checkpoints
from jaxja.config import TrainConfig
from jaxja.devices import seed_devices, seed_sharding
from jaxja.interrupts import NoSignals, RunInterrupted, StopOnSignal
from jaxja.learner import make_learner
from jaxja.plots import plot_runs, read_metrics
from jaxja.rundir import RunDirError  # noqa: F401  (part of the runner's API)

FIRST_COLUMNS = ("seed", "chunk", "env_steps", "eval_return", "train_return", "ja_bonus",
                 "divergence", "entropy", "steps_per_s")


class NonFiniteLossError(RuntimeError):
    pass


def seed_keys(seed: int, num_seeds: int) -> jax.Array:
    """Seed s of a run uses PRNGKey(seed + s), whatever the number of seeds beside it."""
    return jax.vmap(jax.random.PRNGKey)(seed + np.arange(num_seeds))


class Run:
    """A training run of `num_seeds` seeds in one compiled program.

    With `resume`, the config and seeds are read from the directory (`config` is ignored).
    `read_only` (evaluation, pictures) reads a run without locking or writing it. `devices`
    (default: all local devices the seeds divide evenly over) splits the seed axis over a
    device mesh (`jaxja.devices`).
    """

    def __init__(self, config: TrainConfig | None, out: str | pathlib.Path, num_seeds: int = 1,
                 seed: int = 0, resume: bool = False, overwrite: bool = False,
                 progress: bool = True, read_only: bool = False, tensorboard: bool = False,
                 devices: int | None = None):
        self.out = pathlib.Path(out)
        if num_seeds < 1:
            raise ValueError(f"num_seeds={num_seeds}: must be >= 1")
        if not resume:
            config = config.validate()  # before touching the directory or compiling
            seed_devices(num_seeds, devices)
        rundir.prepare(self.out, resume, overwrite)
        if resume:
            config, num_seeds, seed = rundir.read_config(self.out)
        self.num_devices = seed_devices(num_seeds, devices)
        self.release = (lambda: None) if read_only else rundir.acquire(self.out)
        try:
            if not resume:
                rundir.write_config(self.out, config, num_seeds, seed)
            self.config, self.num_seeds, self.seed = config, num_seeds, seed
            self.progress = progress
            self.learner = make_learner(config)
            self.checkpoints = Checkpoints(self.out)
            self.tensorboard = None  # jaxja/logging_tb.py: RUN/tensorboard/seed_N/
            if tensorboard:
                from jaxja.logging_tb import TensorBoardWriter

                self.tensorboard = TensorBoardWriter(self.out, config.to_json(),
                                                     range(seed, seed + num_seeds))
        except BaseException:
            self.release()
            raise
        # Every leaf of the state and the metrics has the seed axis first: split it.
        self.sharding = seed_sharding(self.num_devices)
        self._init = jax.jit(jax.vmap(self.learner.init), out_shardings=self.sharding)
        self._chunk = jax.jit(jax.vmap(self.learner.chunk), in_shardings=self.sharding,
                              out_shardings=self.sharding)

    # ----- state ---------------------------------------------------------------------------
    def initial_state(self, truncate: bool = True) -> tuple[Any, int]:
        """(state, chunks done): fresh, or the latest good checkpoint of a resumed run; with
        `truncate`, metrics.csv rows past it are dropped (they will be recomputed)."""
        keys = jax.device_put(seed_keys(self.seed, self.num_seeds), self.sharding)
        restored = self.checkpoints.restore_latest_good(jax.eval_shape(self._init, keys))
        if restored is not None:
            state, done = jax.device_put(restored[0], self.sharding), restored[1]
        else:
            state, done = self._init(keys), 0
        if truncate:
            rundir.keep_rows_before(self.out / "metrics.csv", done)
        return state, done

    # ----- the loop ------------------------------------------------------------------------
    def train(self, stop_after: int | None = None, handle_signals: bool = False,
              on_chunk: Callable[[int], None] | None = None) -> Any:
        """Run every remaining chunk (or `stop_after` more); returns the final state. With
        `handle_signals` (the CLI), SIGINT and SIGTERM stop it cleanly (RunInterrupted).
        `on_chunk(env_steps)` is called after each chunk is saved (a study's progress)."""
        try:
            with StopOnSignal() if handle_signals else NoSignals() as stop:
                state = self._train(stop, stop_after, on_chunk or (lambda steps: None))
            self.plot()
            return state
        finally:
            if self.tensorboard is not None:
                self.tensorboard.close()
            self.release()

    def _train(self, stop: Any, stop_after: int | None,
               on_chunk: Callable[[int], None]) -> Any:
        state, done = self.initial_state()
        total = self.config.num_chunks
        todo = total if stop_after is None else min(total, done + stop_after)
        bar = tqdm(total=total * self.config.steps_per_chunk, initial=done *
                   self.config.steps_per_chunk, unit="step", disable=not self.progress,
                   desc=f"{self.config.method} {self.config.env}", dynamic_ncols=True)
        step = self._compile(stop, state, done, bar) if done < todo else None
        for chunk in range(done, todo):
            t0 = time.perf_counter()
            out = stop.call(lambda s=state: jax.device_get(step(s)))
            if out is None:
                raise self._interrupted(stop, chunk, busy=True)
            new_state, metrics = out
            seconds = time.perf_counter() - t0
            self._check_finite(metrics, chunk)
            state = new_state
            steps_per_s = self.config.steps_per_chunk * self.num_seeds / seconds
            self._write_metrics(chunk, metrics, steps_per_s)
            if self.tensorboard is not None:
                self.tensorboard.write(chunk, {**metrics, "steps_per_s": np.full(
                    self.num_seeds, round(steps_per_s, 1))})
            with rundir.writing(self.checkpoints.dir / str(chunk + 1), chunk, self.out):
                self.checkpoints.save(chunk + 1, state)
            bar.update(self.config.steps_per_chunk)
            on_chunk(self.config.steps_per_chunk)
            bar.set_postfix(eval_return=f"{np.mean(metrics['eval_return']):.2f}",
                            steps_per_s=f"{steps_per_s:,.0f}")
            if stop.signum is not None and chunk + 1 < todo:
                raise self._interrupted(stop, chunk + 1, busy=False)
        bar.close()
        return state

    def _compile(self, stop: Any, state: Any, done: int, bar: Any) -> Any:
        t0 = time.perf_counter()
        step = stop.call(lambda: self._chunk.lower(state).compile())
        if step is None:
            raise self._interrupted(stop, done, busy=True)
        self.compile_seconds = time.perf_counter() - t0
        bar.write(f"compiled one chunk ({self.config.updates_per_chunk} updates + "
                  f"evaluation) for {self.num_seeds} seed(s) in {self.compile_seconds:.1f} s"
                  + (f", seeds split over {self.num_devices} devices"
                     if self.num_devices > 1 else ""))
        return step

    def _interrupted(self, stop: Any, chunks_done: int, busy: bool) -> RunInterrupted:
        name = signal.Signals(stop.signum).name
        return RunInterrupted(
            f"stopped by {name}: {self.out} holds chunks 0..{chunks_done - 1} of "
            f"{self.config.num_chunks}; continue with `jaxja train --out {self.out} --resume`",
            stop.signum, busy)

    def _check_finite(self, metrics: dict[str, np.ndarray], chunk: int) -> None:
        kept = (f"the run stopped and its last good checkpoint is chunk {chunk} in "
                f"{self.out / 'checkpoints'}")
        bad = np.asarray(metrics.get("first_nonfinite_reward_update", -1))
        if (bad >= 0).any():
            seed = int(np.argmax(bad >= 0))
            raise NonFiniteLossError(
                f"the environment {self.config.env} returned a non-finite reward at update "
                f"{int(bad.flat[seed])} (seed {self.seed + seed}, chunk {chunk}); {kept}")
        bad = np.asarray(metrics["first_nonfinite_update"])
        if (bad >= 0).any():
            seed = int(np.argmax(bad >= 0))
            raise NonFiniteLossError(
                f"non-finite loss at update {int(bad[seed])} (seed {self.seed + seed}, chunk "
                f"{chunk}); {kept}")

    def _write_metrics(self, chunk: int, metrics: dict[str, np.ndarray],
                       steps_per_s: float) -> None:
        names = [k for k in FIRST_COLUMNS if k in metrics or k in ("seed", "chunk",
                                                                   "steps_per_s")]
        names += sorted(k for k in metrics if k not in names)
        rows = []
        for s in range(self.num_seeds):
            row = {k: _scalar(metrics[k][s]) for k in metrics}
            row.update(seed=self.seed + s, chunk=chunk, steps_per_s=round(steps_per_s, 1))
            rows.append(row)
        rundir.append_rows(self.out / "metrics.csv", names, rows, chunk)

    def plot(self) -> pathlib.Path:
        path = self.out / "curves.png"
        rows = read_metrics(self.out / "metrics.csv")
        with rundir.writing(path):
            plot_runs({self.config.method: rows}, path,
                      title=f"{self.config.env}: {self.num_seeds} seed(s)")
        return path


def _scalar(x: Any) -> float | int:
    x = np.asarray(x).item()
    if isinstance(x, float) and not math.isfinite(x):
        return float("nan")
    return round(x, 6) if isinstance(x, float) else x
