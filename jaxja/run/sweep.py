"""Hyperparameter sweeps: a grid of settings x seeds trained as few compiled programs as the
shapes allow, written as one table.

Settings among `jaxja.algos.hparams.traced_settings` (learning rates, coefficients, the bonus weight
and its warm-up, clip range, discount, lambda) are inputs of the program: every value of them,
for every seed, is one row of a single vmapped program. Any other setting (network sizes,
envs per update, divergence, ...) changes the program: the grid is split into one program per
combination of those, trained one after another.

DIR/
  sweep.json            the base config, the grid, seeds (what --resume reads)
  programs/pN/          one run directory per program (jaxja.run.runner.Run, resumable)
  metrics.csv           one row per setting, seed and evaluation point, settings as columns
  summary.csv           final and best greedy return per setting: mean, std over seeds
  sweep_SETTING.png     final greedy return against each swept setting
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import pathlib
import typing
from typing import Any

import numpy as np

from jaxja.algos.hparams import traced_settings
from jaxja.config import TrainConfig
from jaxja.config.flags import parser_for
from jaxja.config.maddpg import PREFIX as MADDPG_PREFIX
from jaxja.config.maddpg import MaddpgConfig
from jaxja.config.net import NetConfig
from jaxja.figures.sweep import plot_sweep
from jaxja.run import distributed, memory, rundir
from jaxja.run.rundir import read_metrics

Setting = dict[str, Any]
_INTEGERS = ("seed", "chunk", "env_steps")  # metrics.csv columns read back as floats


# ----- the grid ----------------------------------------------------------------------------------
def _field_types(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


_TRAIN_TYPES = {k: v for k, v in _field_types(TrainConfig).items()
                if k not in ("env", "env_overrides", "net", "maddpg", "method", "experts")} | {
    MADDPG_PREFIX + k: v for k, v in _field_types(MaddpgConfig).items()}
_NET_TYPES = _field_types(NetConfig)


def parse_grid(specs: list[str]) -> dict[str, list[Any]]:
    """['lr=1e-4,3e-4', 'lstm_size=32,64'] -> {'lr': [1e-4, 3e-4], ...}. Values are separated
    by commas (by ';' for a tuple setting such as fc_sizes=64,64;128)."""
    grid: dict[str, list[Any]] = {}
    for spec in specs:
        name, sep, text = spec.partition("=")
        name = name.strip().replace("-", "_")
        kind = _TRAIN_TYPES.get(name, _NET_TYPES.get(name))
        if not sep or not text.strip():
            raise ValueError(f"--grid {spec!r}: expected NAME=V1,V2,... (e.g. lr=1e-4,3e-4)")
        if kind is None:
            raise ValueError(f"--grid {spec!r}: {name!r} is no setting; allowed: "
                             f"{', '.join(sorted(_TRAIN_TYPES | _NET_TYPES))}")
        if name in grid:
            raise ValueError(f"--grid {name} is given twice: give all its values in one flag")
        parse = parser_for(kind)
        parts = text.split(";" if typing.get_origin(kind) is tuple else ",")
        try:
            values = [parse(p.strip()) for p in parts]
        except (ValueError, TypeError) as err:
            raise ValueError(f"--grid {spec!r}: {err}") from None
        if len(set(map(repr, values))) != len(values):
            raise ValueError(f"--grid {spec!r}: a value is repeated")
        grid[name] = values
    if not grid:
        raise ValueError("a sweep needs at least one --grid NAME=V1,V2,...")
    return grid


def settings_of(grid: dict[str, list[Any]]) -> list[Setting]:
    """Every combination of the grid, the last setting varying fastest."""
    names = list(grid)
    return [dict(zip(names, values, strict=True))
            for values in itertools.product(*grid.values())]


def apply(base: TrainConfig, setting: Setting) -> TrainConfig:
    """`base` with the setting's values (network settings go into its NetConfig)."""
    net = {k: v for k, v in setting.items() if k in _NET_TYPES and k not in _TRAIN_TYPES}
    train = {k: v for k, v in setting.items() if k not in net}
    config = base.replace(**train)
    return config.replace(net=dataclasses.replace(config.net, **net)) if net else config


@dataclasses.dataclass(frozen=True)
class Program:
    """One compiled program of a sweep: its config and its settings (each x every seed)."""

    config: TrainConfig
    fixed: Setting  # the settings that shape this program
    settings: list[Setting]  # the full setting of each of its rows' groups


def sweep_programs(base: TrainConfig, grid: dict[str, list[Any]]) -> list[Program]:
    """The sweep split into programs: settings that shape the program fixed in each, the
    traced ones as rows; every config validated before anything is written."""
    traced = set(traced_settings(base.method))
    groups: dict[str, Program] = {}
    for setting in settings_of(grid):
        fixed = {k: v for k, v in setting.items() if k not in traced}
        key = json.dumps(fixed, sort_keys=True, default=str)
        if key not in groups:
            groups[key] = Program(apply(base, fixed).validate(), fixed, [])
        apply(base, setting).validate()
        groups[key].settings.append(setting)
    return list(groups.values())


def program_rows(program: Program, seed: int, num_seeds: int) -> list[Setting]:
    """The rows of a program's run: each traced setting, for every seed."""
    return [{"seed": seed + s, **{k: v for k, v in setting.items() if k not in program.fixed}}
            for setting in program.settings for s in range(num_seeds)]


# ----- running -----------------------------------------------------------------------------------
class Sweep:
    """A sweep in DIR: new (base config, grid, seeds) or `resume` (read from DIR/sweep.json)."""

    def __init__(self, base: TrainConfig | None, grid: dict[str, list[Any]] | None,
                 out: str | pathlib.Path, num_seeds: int = 1, seed: int = 0,
                 resume: bool = False, overwrite: bool = False, progress: bool = True,
                 devices: int | None = None, memory_limit: int | None = None):
        self.out = pathlib.Path(out)
        self.progress, self.devices, self.memory_limit = progress, devices, memory_limit
        found = None
        if not resume:
            base = base.validate()
            found = sweep_programs(base, grid)  # every error before anything is written
        text = distributed.on_writer(lambda: self._prepare(base, grid, num_seeds, seed,
                                                           resume, overwrite))
        spec = json.loads(text)
        if self.devices is None:  # a resumed sweep keeps the devices it was started with
            self.devices = rundir.check_devices(spec.get("devices"), self.out / "sweep.json")
        self.base = TrainConfig.from_dict(spec["config"]).validate()
        self.grid, self.num_seeds, self.seed = spec["grid"], spec["num_seeds"], spec["seed"]
        self.splits = {int(k): int(v) for k, v in spec.get("splits", {}).items()}
        self.programs = found or sweep_programs(self.base, self.grid)

    def _prepare(self, base: TrainConfig | None, grid: dict[str, list[Any]] | None,
                 num_seeds: int, seed: int, resume: bool, overwrite: bool) -> str:
        """Process 0: check DIR, write (or read back) sweep.json; returns its text."""
        path = self.out / "sweep.json"
        if resume:
            if not path.exists():
                raise rundir.RunDirError(f"--resume: {self.out} holds no sweep (sweep.json "
                                         "is missing)")
            return path.read_text()
        if self.out.exists() and any(self.out.iterdir()) and not overwrite:
            raise rundir.RunDirError(f"{self.out} exists and is not empty: pass --resume to "
                                     "continue the sweep in it or --overwrite to replace it")
        rundir.prepare(self.out, resume=False, overwrite=overwrite)
        text = json.dumps({"config": json.loads(base.to_json()), "grid": grid,
                           "num_seeds": num_seeds, "seed": seed, "devices": self.devices},
                          indent=1)
        rundir.replace_text(path, text)
        return text

    def program_dir(self, index: int, part: int | None = None) -> pathlib.Path:
        """programs/pI, or programs/pI-J for part J of a program split to fit in memory."""
        return self.out / "programs" / (f"p{index}" if part is None else f"p{index}-{part}")

    def parts(self, index: int) -> list[tuple[pathlib.Path, list[Setting]]]:
        """The run directories of program `index` and their rows: one, or its parts."""
        rows = program_rows(self.programs[index], self.seed, self.num_seeds)
        per = self.splits.get(index)
        if per is None:
            return [(self.program_dir(index), rows)]
        return [(self.program_dir(index, j), rows[j * per:(j + 1) * per])
                for j in range(memory.parts(len(rows), per))]

    def train(self) -> None:
        """Train every program not finished yet, then write the tables and plots. A program
        that would not fit in memory is split into as few programs as fit (said, and kept in
        sweep.json, so that a resume trains the same parts)."""
        for i in range(len(self.programs)):
            while True:
                try:
                    for path, rows in self.parts(i):
                        self._train_part(self.programs[i], path, rows)
                    break
                except memory.DoesNotFit as err:
                    self._split(i, err)
            if distributed.is_writer():
                self.write_tables()

    def _train_part(self, program: Program, path: pathlib.Path, rows: list[Setting]) -> None:
        from jaxja.run.runner import Run

        started = (path / "config.json").exists()
        run = Run(None if started else program.config, path, resume=started,
                  rows=None if started else rows, progress=self.progress,
                  devices=self.devices, memory_limit=self.memory_limit)
        run.train(handle_signals=True)

    def _split(self, index: int, err: memory.DoesNotFit) -> None:
        """Record fewer lanes per part for program `index`, or re-raise when one lane is
        already too many."""
        lanes = err.need.lanes
        per = min(memory.split_lanes(err.need, err.free, lanes, self.devices or 1), lanes - 1)
        if lanes <= 1:
            raise err
        self.splits[index] = per
        if distributed.is_writer():
            spec = json.loads((self.out / "sweep.json").read_text())
            spec["splits"] = {str(k): v for k, v in sorted(self.splits.items())}
            rundir.replace_text(self.out / "sweep.json", json.dumps(spec, indent=1))
        total = len(program_rows(self.programs[index], self.seed, self.num_seeds))
        print(f"program p{index}: its {lanes} lanes need {memory.gb(err.need.total)} of memory "
              f"and {memory.gb(memory.budget(err.free, err.need.held))} can be used: split into "
              f"{memory.parts(total, per)} programs of at most {per} lane(s)", flush=True)

    # ----- tables and plots ----------------------------------------------------------------
    def rows(self) -> list[dict[str, Any]]:
        """Every finished program's metrics rows, with all swept settings as columns."""
        out = []
        for i, program in enumerate(self.programs):
            for run_dir, _ in self.parts(i):
                path = run_dir / "metrics.csv"
                if path.exists():
                    out += [{**r, **{k: int(r[k]) for k in _INTEGERS}, **program.fixed}
                            for r in read_metrics(path)]
        return out

    def write_tables(self) -> None:
        rows = self.rows()
        names = list(self.grid)
        first = ["seed", *names, "chunk", "env_steps"]
        fields = first + sorted({k for r in rows for k in r} - set(first))
        _write_csv(self.out / "metrics.csv", fields, rows)
        summary = summarize(rows, names)
        _write_csv(self.out / "summary.csv", list(summary[0]) if summary else names, summary)
        plot_sweep(summary, self.grid, self.out, rundir.writing)


def summarize(rows: list[dict[str, Any]], names: list[str],
              key: str = "eval_return") -> list[dict[str, Any]]:
    """Per setting: the final and best (over evaluation points) greedy return of each seed,
    mean and std over seeds."""
    by_setting: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_setting.setdefault(json.dumps([r[n] for n in names], default=str), []).append(r)
    out = []
    for group in by_setting.values():
        seeds = sorted({r["seed"] for r in group})
        per_seed = [sorted((r for r in group if r["seed"] == s), key=lambda r: r["chunk"])
                    for s in seeds]
        final = np.array([rs[-1][key] for rs in per_seed])
        best = np.array([max(r[key] for r in rs) for rs in per_seed])
        out.append({**{n: group[0][n] for n in names}, "seeds": len(seeds),
                    "env_steps": per_seed[0][-1]["env_steps"],
                    "final_return_mean": final.mean(), "final_return_std": final.std(),
                    "best_return_mean": best.mean(), "best_return_std": best.std()})
    return out


def _write_csv(path: pathlib.Path, fields: list[str], rows: list[dict[str, Any]]) -> None:
    tmp = path.with_suffix(".csv.tmp")
    with rundir.writing(path), open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


def recorded_layout(out: str | pathlib.Path) -> tuple[int, int, int | None] | None:
    """(seeds, env devices per seed, recorded seed devices) of the sweep in `out`, read
    without validating (the CLI needs it before JAX starts); None when sweep.json does not
    read: the sweep's own checks then name what is wrong."""
    path = pathlib.Path(out) / "sweep.json"
    try:
        found = json.loads(path.read_text())
        devices = rundir.check_devices(found.get("devices"), path)
        return int(found["num_seeds"]), int(found["config"].get("env_devices", 1)), devices
    except (OSError, ValueError, KeyError, TypeError, AttributeError, rundir.RunDirError):
        return None
