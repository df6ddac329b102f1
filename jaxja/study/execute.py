"""Training a study's runs: each once, finished ones skipped, interrupted ones resumed, with
one progress bar over the whole study."""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Callable, Iterable

from jaxja.run import rundir
from jaxja.run.checkpoints import Checkpoints
from jaxja.study.matrix import RunSpec


def run_dir(out: pathlib.Path, name: str) -> pathlib.Path:
    return out / "runs" / name


def chunks_done(path: pathlib.Path) -> int:
    """Chunks a run directory holds: its latest checkpoint's. A run whose checkpoints were
    removed once it was measured (a committed study) holds the chunks its metrics.csv
    records; a run with neither holds 0."""
    if (path / "checkpoints").is_dir():
        return Checkpoints(path).latest() or 0
    _, rows = rundir.read_rows(rundir.RunDir(path).metrics_file)
    return len({int(r["chunk"]) for r in rows})


def check_same_run(spec: RunSpec, path: pathlib.Path) -> None:
    """A run already in the study directory must be the one the study plans."""
    run = rundir.RunDir(path)
    config, lanes, _ = run.config()
    rows = run.rows() if spec.rows else None
    if config != spec.config or lanes != spec.lanes or (spec.rows and rows != list(spec.rows)):
        diff = [f.name for f in dataclasses.fields(config)
                if getattr(config, f.name) != getattr(spec.config, f.name)]
        if lanes != spec.lanes:
            diff.append(f"seeds ({lanes} there, {spec.lanes} planned)")
        elif spec.rows and rows != list(spec.rows):
            diff.append("the swept settings (run.json's rows)")
        raise ValueError(f"{path} was trained with other settings than this study plans "
                         f"(they differ in {diff}); use another --out, or the same --budget "
                         "and --seeds as before")


def steps_left(spec: RunSpec, out: pathlib.Path) -> int:
    """Env steps per seed still to train (summed over seeds: the study's progress unit)."""
    path = run_dir(out, spec.name)
    done = chunks_done(path) if rundir.RunDir(path).started else 0
    return (spec.config.num_chunks - done) * spec.config.steps_per_chunk * spec.lanes


def train_runs(specs: Iterable[RunSpec], out: pathlib.Path, progress: bool = True,
               on_steps: Callable[[int], None] = lambda n: None) -> list[str]:
    """Train every spec not finished yet, in order; returns the names trained now."""
    from jaxja.run.runner import Run

    trained = []
    for spec in specs:
        path = run_dir(out, spec.name)
        exists = rundir.RunDir(path).started
        if exists:
            check_same_run(spec, path)
            if chunks_done(path) >= spec.config.num_chunks:
                continue
        path.parent.mkdir(parents=True, exist_ok=True)
        run = Run(None if exists else spec.config, path, num_seeds=spec.seeds,
                  resume=exists, overwrite=not exists and path.exists(), progress=progress,
                  rows=list(spec.rows) if spec.rows and not exists else None)
        run.train(handle_signals=True,
                  on_chunk=lambda steps, n=spec.lanes: on_steps(steps * n))
        trained.append(spec.name)
    return trained
