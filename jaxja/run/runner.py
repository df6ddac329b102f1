"""The runner: compiles one chunk of updates for all seeds (vmap) and drives it from Python,
writing metrics, checkpoints and plots between chunks, and resuming interrupted runs.

A run directory holds config.json, metrics.csv (one row per seed and evaluation point),
checkpoints/ (orbax, the last two chunk ends), machines.jsonl (where each `train` call ran:
`jaxja.run.machine`) and curves.png; `jaxja.run.rundir` writes them so
that a crash, a full disk, a signal or a second process never damages what is there.
"""

from __future__ import annotations

import functools
import json
import math
import pathlib
import shutil
import signal
import time
import warnings
from collections.abc import Callable
from typing import Any

import jax
import numpy as np
from tqdm.auto import tqdm

from jaxja.algos.evaluation import random_return
from jaxja.algos.hparams import check_row_settings, hparams
from jaxja.algos.hparams import stack as stack_hparams
from jaxja.config import TrainConfig
from jaxja.figures.curves import plot_runs
from jaxja.run import distributed, memory, rundir
from jaxja.run.checkpoints import Checkpoints
from jaxja.run.devices import seed_devices, seed_sharding
from jaxja.run.expert_runs import load_experts
from jaxja.run.interrupts import NoSignals, RunInterrupted, StopOnSignal
from jaxja.run.machine import record_machine
from jaxja.run.programs import programs

FIRST_COLUMNS = ("seed", "chunk", "env_steps", "eval_return", "train_return", "ja_bonus",
                 "divergence", "entropy", "steps_per_s")


class NonFiniteLossError(RuntimeError):
    pass


def seed_keys(seed: int, num_seeds: int) -> jax.Array:
    """Seed s of a run uses PRNGKey(seed + s), whatever the number of seeds beside it."""
    return jax.vmap(jax.random.PRNGKey)(seed + np.arange(num_seeds))


class Run:
    """A training run of `num_seeds` seeds in one compiled program.

    `rows` (a sweep: `jaxja.run.sweep`) replaces the seeds by lanes of their own, each
    {"seed": S, setting: value, ...} with settings among `jaxja.algos.hparams.traced_settings`.

    With `resume`, the config and seeds are read from the directory (`config` is ignored).
    Reading a finished run (evaluation, pictures, experts) is `jaxja.run.finished`. `devices`
    (default: all local devices the seeds divide evenly over) splits the seed axis over a
    device mesh (`jaxja.run.devices`). After `jaxja.run.distributed.initialize`, the mesh spans
    every process's devices and only process 0 touches `out` (`jaxja.run.distributed`).
    """

    def __init__(self, config: TrainConfig | None, out: str | pathlib.Path, num_seeds: int = 1,
                 seed: int = 0, resume: bool = False, overwrite: bool = False,
                 progress: bool = True, tensorboard: bool = False,
                 devices: int | None = None, rows: list[dict[str, Any]] | None = None,
                 memory_limit: int | None = None):
        self.out = pathlib.Path(out)
        self.dir = rundir.RunDir(self.out)
        self.memory_limit = memory_limit  # bytes the programs may use (None: what is free)
        self.fresh, self.created_dir = not resume, not self.out.exists()
        self._disk_measured = self._disk_warned = False
        self.memory_needed: int | None = None  # bytes, once a program is checked
        self.writer = distributed.is_writer()
        num_seeds = len(rows) if rows else num_seeds
        if num_seeds < 1:
            raise ValueError(f"num_seeds={num_seeds}: must be >= 1")
        if not resume:  # before touching the directory or compiling
            config = _checked_new_run(config, rows, num_seeds, devices)
        # Process 0 checks, reads and locks the directory; its errors reach every process.
        found = distributed.on_writer(lambda: self._prepare(resume, overwrite))
        self.release = self.dir.release  # nothing to release in processes other than 0
        try:
            if resume:
                config, num_seeds, seed, rows, trained_on = _parse_run(found)
                devices = _resume_devices(self.out, devices, trained_on, num_seeds,
                                          config.env_devices)
            self.rows = rows or rundir.default_rows(seed, num_seeds)
            distributed.check_same_settings(dict(config=config.to_json(), rows=self.rows,
                                                 out=str(self.out)))
            self.num_devices = seed_devices(num_seeds, devices, config.env_devices)
            # Every leaf of the state and the metrics has the seed axis first: split it.
            self.sharding = seed_sharding(self.num_devices, config.env_devices)
            if not resume and self.writer:
                self.dir.write(config, num_seeds, seed, rows,
                               self.num_devices if jax.process_count() == 1 else None)
            self.config, self.num_seeds, self.seed = config, num_seeds, seed
            self.progress = progress and distributed.is_writer()
            experts = load_experts(config, config.make_env().num_agents, self.out)
            self.learner, self._init, self._chunk = programs(config, self.sharding, experts)
            self.checkpoints = Checkpoints(self.out) if distributed.is_writer() else None
            self.tensorboard = self._tensorboard() if tensorboard and self.writer else None
        except BaseException:
            self.release()
            raise
        # The continuous settings enter as inputs, one value per row (jaxja.algos.hparams).
        self.hparams = distributed.to_global(row_hparams(config, self.rows), self.sharding)

    def _tensorboard(self) -> Any:
        """The TensorBoard writer (jaxja/run/logging_tb.py: RUN/tensorboard/seed_N/)."""
        from jaxja.run.logging_tb import TensorBoardWriter

        return TensorBoardWriter(self.out, self.config.to_json(),
                                 range(self.seed, self.seed + self.num_seeds))

    def _prepare(self, resume: bool, overwrite: bool) -> str | None:
        """Process 0: check `out`, lock it, and (resume) read its config and seeds as JSON."""
        self.dir.prepare(resume, overwrite)
        found = json.dumps(self.dir.record()) if resume else None
        self.dir.lock()
        return found

    # ----- state ---------------------------------------------------------------------------
    def initial_state(self, truncate: bool = True) -> tuple[Any, int]:
        """(state, chunks done): fresh, or the latest good checkpoint of a resumed run; with
        `truncate`, metrics.csv rows past it are dropped (they will be recomputed)."""
        seeds = np.array([row["seed"] for row in self.rows])
        keys = distributed.to_global(jax.vmap(jax.random.PRNGKey)(seeds), self.sharding)
        like = jax.eval_shape(self._init, keys)
        restored = None
        if distributed.is_writer():
            restored = self.checkpoints.restore_latest_good(like)
        done = int(distributed.from_writer(np.int32(-1 if restored is None else restored[1])))
        if done >= 0:
            host = restored[0] if restored is not None else jax.tree.map(
                lambda x: np.zeros(x.shape, x.dtype), like)
            state = distributed.to_global(distributed.from_writer(host), self.sharding)
        else:
            init = self._init.lower(keys).compile()
            self._check_memory(init, like, "the run's initial state", host_copy=False)
            state, done = init(keys), 0
        if truncate and self.writer:
            rundir.keep_rows_before(self.dir.metrics_file, done)
        return state, done

    # ----- the loop ------------------------------------------------------------------------
    def train(self, stop_after: int | None = None, handle_signals: bool = False,
              on_chunk: Callable[[int], None] | None = None) -> Any:
        """Run every remaining chunk (or `stop_after` more); returns the final state. With
        `handle_signals` (the CLI), SIGINT and SIGTERM stop it cleanly (RunInterrupted).
        `on_chunk(env_steps)` is called after each chunk is saved (a study's progress)."""
        try:
            with StopOnSignal() if handle_signals else NoSignals() as stop:
                try:
                    state = self._train(stop, stop_after, on_chunk or (lambda steps: None))
                except memory.DoesNotFit:
                    self._discard_if_fresh()
                    raise
                if self.writer:
                    self.plot()
            if stop.signum is not None:  # during the last chunk's writes or the plot
                done = self.checkpoints.latest() if self.checkpoints is not None else None
                raise self._interrupted(stop, done or 0, busy=False)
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
        if step is not None and self.writer:
            record_machine(self.out, done, self.memory_needed)
        host = None
        for chunk in range(done, todo):
            t0 = time.perf_counter()
            out = stop.call(lambda s=state: self._step_and_fetch(step, s, self.hparams))
            if out is None:
                raise self._interrupted(stop, chunk, busy=True)
            new_state, host, metrics = out
            seconds = time.perf_counter() - t0
            self._check_finite(metrics, chunk)
            state = new_state
            steps_per_s = self.config.steps_per_chunk * self.num_seeds / seconds
            if self.writer:
                self._save_chunk(chunk, host, metrics, steps_per_s)
            bar.update(self.config.steps_per_chunk)
            on_chunk(self.config.steps_per_chunk)
            bar.set_postfix(eval_return=f"{np.mean(metrics['eval_return']):.2f}",
                            steps_per_s=f"{steps_per_s:,.0f}")
            if stop.signum is not None and chunk + 1 < todo:
                raise self._interrupted(stop, chunk + 1, busy=False)
        bar.close()
        return host if host is not None else distributed.to_host(state)

    @staticmethod
    def _step_and_fetch(step: Any, state: Any,
                        hp: Any) -> tuple[Any, Any, dict[str, np.ndarray]]:
        """One chunk: (the new state on the devices, its host copy, the metrics on host)."""
        new_state, metrics = step(state, hp)
        host, metrics = distributed.to_host((new_state, metrics))
        return new_state, host, metrics

    def _save_chunk(self, chunk: int, state: Any, metrics: dict[str, np.ndarray],
                    steps_per_s: float) -> None:
        self._write_metrics(chunk, metrics, steps_per_s)
        if self.tensorboard is not None:
            self.tensorboard.write(chunk, {**metrics, "steps_per_s": np.full(
                self.num_seeds, round(steps_per_s, 1))})
        with rundir.writing(self.checkpoints.dir / str(chunk + 1), chunk, self.out):
            self.checkpoints.save(chunk + 1, state)
        if not self._disk_measured:  # the real size, once per invocation
            self._disk_measured = True
            self._warn_if_disk_short(0)

    def _compile(self, stop: Any, state: Any, done: int, bar: Any) -> Any:
        t0 = time.perf_counter()
        step = stop.call(lambda: self._chunk.lower(state, self.hparams).compile())
        if step is None:
            raise self._interrupted(stop, done, busy=True)
        self.compile_seconds = time.perf_counter() - t0
        self._check_memory(step, state, "the run")
        if self.writer:
            self._warn_if_disk_short(memory.state_bytes(state))
        if distributed.is_writer():
            bar.write(f"compiled one chunk ({self.config.updates_per_chunk} updates + "
                      f"evaluation) for {self.num_seeds} seed(s) in {self.compile_seconds:.1f} s"
                      + (f", seeds split over {self.num_devices} devices"
                         if self.num_devices > 1 else "")
                      + (f", each seed's envs over {self.config.env_devices} devices"
                         if self.config.env_devices > 1 else ""))
        return step

    def memory_need(self, program: Any, state: Any, host_copy: bool = True) -> memory.Need:
        """What compiled `program` needs when run on `state` (jaxja.run.memory)."""
        return memory.program_need(program, state, self.config.num_envs, self.num_seeds,
                                   len(self.sharding.addressable_devices), host_copy)

    def _check_memory(self, program: Any, state: Any, what: str, host_copy: bool = True) -> None:
        """Refuse (memory.DoesNotFit, one line) a program that would not fit, before it runs;
        `memory_needed` keeps what the last one checked needs."""
        multiple = self.config.num_minibatches * self.config.env_devices
        need = self.memory_need(program, state, host_copy)
        self.memory_needed = need.total
        memory.check(need, self.config.rollout_len, multiple, self.memory_limit, what)

    def _warn_if_disk_short(self, checkpoint_bytes: int) -> None:
        """One line, before a run of hours, when the disk cannot hold what it will keep: its
        checkpoints (as measured after the first one, else the state's size), one more while
        a save replaces the oldest, and its logs."""
        found = self.checkpoints.latest()
        if found is not None:
            checkpoint_bytes = rundir.tree_bytes(self.checkpoints.dir / str(found))
        chunks = self.config.num_chunks
        needed = (self.checkpoints.keep + 1) * checkpoint_bytes + chunks * self.num_seeds * 4096
        free = shutil.disk_usage(self.out).free
        if free < needed and not self._disk_warned:
            self._disk_warned = True  # once: at the start, or once a checkpoint measures it
            warnings.warn(f"{self.out}: the disk has {memory.gb(free)} free and this run keeps "
                          f"about {memory.gb(needed)} ({self.checkpoints.keep} checkpoints of "
                          f"{memory.gb(checkpoint_bytes)}, one more while saving, and its logs):"
                          " free some space, or it stops when the disk is full (its last "
                          "checkpoint kept)", UserWarning, stacklevel=2)

    def _discard_if_fresh(self) -> None:
        """A new run refused before its first chunk leaves nothing behind: the same command,
        corrected, starts it without --overwrite."""
        if not self.fresh or not self.writer or (self.checkpoints and self.checkpoints.latest()):
            return
        self.release()
        if self.created_dir:
            shutil.rmtree(self.out, ignore_errors=True)
        else:
            for p in self.out.iterdir():
                if p.is_dir():
                    shutil.rmtree(p, ignore_errors=True)
                else:
                    p.unlink(missing_ok=True)

    def _interrupted(self, stop: Any, chunks_done: int, busy: bool) -> RunInterrupted:
        name = signal.Signals(stop.signum).name
        held = (f"chunks 0..{chunks_done - 1} of {self.config.num_chunks}" if chunks_done
                else f"no chunk yet (of {self.config.num_chunks})")
        return RunInterrupted(
            f"stopped by {name}: {self.out} holds {held}; continue with "
            f"`jaxja train --out {self.out} --resume`", stop.signum, busy)

    def _check_finite(self, metrics: dict[str, np.ndarray], chunk: int) -> None:
        kept = (f"the run stopped and its last good checkpoint is chunk {chunk} in "
                f"{self.out / 'checkpoints'}")
        bad = np.asarray(metrics.get("first_nonfinite_reward_update", -1))
        if (bad >= 0).any():
            seed = int(np.argmax(bad >= 0))
            raise NonFiniteLossError(
                f"the environment {self.config.env} returned a non-finite reward at update "
                f"{int(bad.flat[seed])} (seed {self.rows[seed]['seed']}, chunk {chunk}); "
                f"{kept}")
        bad = np.asarray(metrics["first_nonfinite_update"])
        if (bad >= 0).any():
            seed = int(np.argmax(bad >= 0))
            raise NonFiniteLossError(
                f"non-finite loss at update {int(bad[seed])} (seed "
                f"{self.rows[seed]['seed']}, chunk {chunk}); {kept}")

    def _write_metrics(self, chunk: int, metrics: dict[str, np.ndarray],
                       steps_per_s: float) -> None:
        names = [k for k in FIRST_COLUMNS if k in metrics or k in ("seed", "chunk",
                                                                   "steps_per_s")]
        names += sorted(k for k in metrics if k not in names)
        rows = []
        settings = [k for k in self.rows[0] if k != "seed"]  # a sweep's columns
        names[1:1] = settings
        for s in range(self.num_seeds):
            row = {k: _scalar(metrics[k][s]) for k in metrics}
            row.update(self.rows[s], chunk=chunk, steps_per_s=round(steps_per_s, 1))
            rows.append(row)
        rundir.append_rows(self.dir.metrics_file, names, rows, chunk)

    def plot(self) -> pathlib.Path:
        """curves.png: every metric's mean over seeds (+-1 std), the greedy return beside the
        uniform random policy's (dashed, 64 episodes)."""
        path = self.out / "curves.png"
        rows = self.dir.metrics()
        random = _random_return(self.learner.env)
        with rundir.writing(path):
            plot_runs({self.config.method: rows}, path,
                      title=f"{self.config.env}: {self.num_seeds} seed(s)",
                      baselines={"eval_return": random})
        return path


_random_return = functools.cache(random_return)  # once per env in a process


def _parse_run(found: str) -> tuple[TrainConfig, int, int, list[dict[str, Any]] | None,
                                    int | None]:
    data = json.loads(found)
    return (TrainConfig.from_dict(data["config"]).validate(), data["num_seeds"], data["seed"],
            data["rows"], data["devices"])


def _resume_devices(out: pathlib.Path, asked: int | None, trained_on: int | None,
                    num_seeds: int, env_devices: int) -> int | None:
    """The seed devices of a resumed run: those asked for, else those it was trained on
    (its numbers then match an uninterrupted run's bit for bit), where they exist here."""
    if asked is not None or trained_on is None or jax.process_count() > 1:
        return asked
    if trained_on <= jax.local_device_count() // env_devices and num_seeds % trained_on == 0:
        return trained_on
    warnings.warn(f"{out} was trained with its seeds on {trained_on} devices and this process "
                  f"has {jax.local_device_count()}: resumed on these, its numbers will differ from "
                  "an uninterrupted run's in the last digits", UserWarning, stacklevel=3)
    return None


def row_hparams(config: TrainConfig, rows: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """The traced settings of every row [rows]: the config's, with the row's own on top."""
    return stack_hparams([hparams(config.replace(**{k: v for k, v in row.items()
                                                    if k != "seed"})) for row in rows])


def _scalar(x: Any) -> float | int:
    x = np.asarray(x).item()
    if isinstance(x, float) and not math.isfinite(x):
        return float("nan")
    return round(x, 6) if isinstance(x, float) else x


def _checked_new_run(config: TrainConfig, rows: list[dict[str, Any]] | None, num_seeds: int,
                     devices: int | None) -> TrainConfig:
    """A new run's settings, validated before its directory is touched: the config, the
    sweep rows' settings (traced ones only) and the seed devices."""
    config = config.validate()
    for row in rows or ():
        check_row_settings(config, {k: v for k, v in row.items() if k != "seed"})
    seed_devices(num_seeds, devices, config.env_devices)
    return config
