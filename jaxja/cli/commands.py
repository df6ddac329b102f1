"""`jaxja`: train, evaluate and draw attention from the command line.

    jaxja train --env Meetup --method ja --seeds 5 --total-steps 200000 --out runs/meetup-ja
    jaxja sweep --env Meetup --grid lr=1e-4,3e-4 --grid beta_max=0,1e-2 --seeds 3 --out sweeps/m
    jaxja eval --run runs/meetup-ja --env Meetup-MultiTarget --episodes 30
    jaxja attention --run runs/meetup-ja --out attention.gif
    jaxja plot --runs runs/meetup-ippo runs/meetup-ja --out compare.png
    jaxja reproduce --budget cpu --out study/
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import sys
import warnings
from typing import Any

from jaxja.config import (
    METHODS,
    PRESET_ENVS,
    PRESETS,
    TrainConfig,
    describe,
    preset,
    preset_settings,
)
from jaxja.config.flags import add_flags, given
from jaxja.config.maddpg import PREFIX as MADDPG_PREFIX
from jaxja.config.maddpg import MaddpgConfig
from jaxja.config.net import NetConfig
from jaxja.run import rundir
from jaxja.run.distributed import LOST_EXIT_CODE, multi_process
from jaxja.run.distributed import is_writer as run_writes
from jaxja.run.distributed import lost_process_message as _lost_process_message
from jaxja.run.interrupts import RunInterrupted
from jaxja.run.rundir import DiskFullError
from jaxja_envs.overrides import parse_overrides

SWEEP_HELP = """A grid of settings x seeds, trained as few compiled programs as the shapes
allow:

    jaxja sweep --env Meetup --method ja --grid lr=1e-4,3e-4,1e-3 --grid beta_max=0,1e-3,1e-2 \\
        --seeds 3 --out sweeps/meetup-lr-beta

Continuous settings (lr, gamma, gae_lambda, clip_eps, vf_coef, ent_coef, max_grad_norm,
beta_max, beta_warmup_steps; for maddpg: maddpg_lr, max_grad_norm, gamma, maddpg_tau,
maddpg_gumbel_temperature) are inputs of the program: all their values and seeds are rows of
ONE vmapped program. Every other setting (network sizes, num_envs, rollout_len, divergence,
...) shapes the program: the grid is split into one program per combination of those,
trained one after another. Values are comma-separated (';' for a tuple such as fc_sizes).
"""

# TrainConfig fields with flags of their own shape (--env, --method, --env-arg) or none.
_NOT_FLAGS = ("env", "method", "env_overrides", "net", "maddpg")


def _version() -> str:
    """The installed distribution's version (jaxja.__version__, which the cli, a layer below
    the package root, does not import)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("jaxja")
    except PackageNotFoundError:
        return "(not installed)"


def _task_budgets() -> str:
    """'Meetup 1,000,000 steps (evaluated every 81,920), ...' from the small preset's tasks."""
    tasks = {k: v for k, v in PRESET_ENVS["small"].items() if "-" not in k}
    return ", ".join(f"{env} {v['total_steps']:,} steps (evaluated every {v['eval_every']:,})"
                     for env, v in tasks.items())


def _preset_values(net: bool) -> dict[str, dict[str, Any]]:
    """preset -> field -> value, for the help texts (a field a preset sets per task is
    named so, not given one value)."""
    if not net:
        per_task = {name: {k for v in PRESET_ENVS.get(name, {}).values() for k in v}
                    for name in PRESETS}
        return {name: {k: "per task" if k in per_task[name] else v for k, v in p.items()
                       if k not in ("net", "maddpg")}
                for name, p in PRESETS.items()}
    return {name: dataclasses.asdict(p["net"]) for name, p in PRESETS.items() if "net" in p}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="jaxja", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"jaxja {_version()}")
    sub = p.add_subparsers(dest="command", required=True)

    t = sub.add_parser("train", help="train agents; writes config.json, metrics.csv, "
                                     "curves.png, attention.png and checkpoints")
    _add_run_flags(t, "run")
    t.add_argument("--no-attention", action="store_true", help="skip attention.png")
    t.add_argument("--tensorboard", action="store_true", help="also log every metric and the "
                   "config to RUN/tensorboard/ (needs tensorboardX: jaxja[tensorboard])")

    sw = sub.add_parser("sweep", help="a grid of settings x seeds: traced settings share one "
                        "program; writes metrics.csv, summary.csv, sweep_SETTING.png",
                        description=SWEEP_HELP,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    sw.add_argument("--grid", action="append", default=[], metavar="NAME=V1,V2,...",
                    help="a swept setting and its values (repeatable; the grid is every "
                    "combination); any TrainConfig or NetConfig setting")
    _add_run_flags(sw, "sweep")

    e = sub.add_parser("eval", help="greedy evaluation of a trained run on any env")
    e.add_argument("--run", required=True)
    e.add_argument("--env", default=None, help="registered env name (default: the run's)")
    e.add_argument("--env-arg", action="append", default=[], metavar="KEY=VALUE")
    e.add_argument("--episodes", type=int, default=30)
    e.add_argument("--json", default=None, help="output path (default RUN/eval-ENV.json)")
    e.add_argument("--epsilon", type=float, default=0.0,
                   help="also evaluate epsilon-greedily (the argmax, a uniform action with this "
                   "probability per agent and step; DQN's protocol uses 0.05) under eval_eps_*; "
                   "default 0: greedy and stochastic only")

    a = sub.add_parser("attention", help="an evaluation episode with attention drawn over it")
    a.add_argument("--run", required=True)
    a.add_argument("--out", required=True, help="FILE.gif or FILE.png")
    a.add_argument("--seed", type=int, default=0, help="which seed's agents (index)")
    a.add_argument("--steps", type=int, default=None)
    a.add_argument("--tile", type=int, default=24)
    a.add_argument("--overwrite", action="store_true")

    r = sub.add_parser("reproduce", help="the paper's claims as one resumable study: trains "
                       "what is missing, writes DIR/REPORT.md, DIR/results.json, DIR/figures")
    r.add_argument("--budget", default="smoke", help="smoke (minutes on 2 cores: checks the "
                   "pipeline, measures nothing), cpu (a night or more on 2 cores: 3 seeds, the "
                   "`small` preset's networks, said in the report), night (Meetup, StagHunt "
                   "and the mechanism only, StagHunt past 3M steps, ja, attention and ippo: "
                   "about 10 hours on 2 cores), paper (the paper's sizes, 25M steps, 5 seeds: "
                   "for accelerators)")
    r.add_argument("--out", required=True, help="study directory")
    r.add_argument("--only", default=None, metavar="CLAIM,...",
                   help="claims to run: meetup, staghunt, colorgather, attention, mechanism, "
                   "generalisation, experts, divergences, cost (default: all of the budget's)")
    r.add_argument("--seeds", type=int, default=None,
                   help="seeds per run (default: the budget's, 2 for smoke, 3 cpu and night, "
                   "5 paper)")
    r.add_argument("--resume", action="store_true",
                   help="continue the study in --out: finished runs are skipped")
    r.add_argument("--report-only", action="store_true", help="train nothing: write the "
                   "report of the runs finished in --out (partial claims marked so)")
    r.add_argument("--no-progress", action="store_true")

    pl = sub.add_parser("plot", help="compare runs on one figure (mean and std over seeds)")
    pl.add_argument("--runs", nargs="+", required=True)
    pl.add_argument("--out", required=True)
    return p


def _add_run_flags(p: argparse.ArgumentParser, what: str) -> None:
    """The flags `train` and `sweep` share: the env, method, preset, seeds, devices,
    processes, directory and every setting of TrainConfig and NetConfig."""
    p.add_argument("--env", default="Meetup", help="any registered env name")
    p.add_argument("--method", default="ja", help=f"one of {', '.join(METHODS)}")
    p.add_argument("--preset", default="small", help=f"one of {', '.join(PRESETS)} "
                   "(default small: a small network, and for each task the 8x8 grid, inputs "
                   f"and budget of docs/learning.md: {_task_budgets()}; paper: the paper's "
                   "sizes; tiny: seconds, for tests)")
    p.add_argument("--seeds", type=int, default=1, help="seeds run as one vmapped program")
    p.add_argument("--seed", type=int, default=0, help="first seed")
    p.add_argument("--devices", type=int, default=None, help="local devices the seed axis is "
                   "split over (default: all that the seeds divide evenly over; on CPU, a "
                   "host device per seed, up to 8, so that seeds run concurrently)")
    _add_process_flags(p)
    p.add_argument("--out", required=True, help=f"{what} directory")
    p.add_argument("--resume", action="store_true", help=f"continue the {what} in --out")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    p.add_argument("--env-arg", action="append", default=[], metavar="KEY=VALUE",
                   help="env setting override, e.g. --env-arg size=8 (repeatable)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--memory-limit", type=parse_bytes, default=None, metavar="SIZE",
                   help="memory the run's programs may use, e.g. 8GB (default: what the "
                   "machine, a cgroup or ulimit -v leave free); a run that needs more is "
                   "refused before it runs" + (", a sweep split into programs that fit"
                                               if what == "sweep" else ""))
    add_flags(p, TrainConfig, skip=_NOT_FLAGS, preset_values=_preset_values(net=False))
    add_flags(p, NetConfig, preset_values=_preset_values(net=True))
    add_flags(p, MaddpgConfig, prefix=MADDPG_PREFIX)


def parse_bytes(text: str) -> int:
    """'8GB', '512MB', '2.5G', '1000000' -> bytes (decimal units; GiB and MiB are binary)."""
    units = {"": 1, "k": 1e3, "kb": 1e3, "m": 1e6, "mb": 1e6, "g": 1e9, "gb": 1e9, "t": 1e12,
             "tb": 1e12, "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40}
    t = text.strip().lower()
    number = t.rstrip("kmgtib")
    unit = t[len(number):]
    try:
        value = float(number) * units[unit]
    except (ValueError, KeyError):
        raise argparse.ArgumentTypeError(f"expected a size such as 8GB, 512MB or 2GiB, got "
                                         f"{text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"a memory limit must be positive, got {text!r}")
    return int(value)


def _add_process_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("several processes or hosts (jax.distributed; docs/scaling.md)")
    g.add_argument("--coordinator", default=None, metavar="HOST:PORT",
                   help="process 0's address; every process of the run gets the same flags "
                   "but its own --process-id (or JAXJA_COORDINATOR; 'auto': SLURM, Open MPI "
                   "or Kubernetes give all three)")
    g.add_argument("--num-processes", type=int, default=None, metavar="P",
                   help="processes in the run (or JAXJA_NUM_PROCESSES)")
    g.add_argument("--process-id", type=int, default=None, metavar="I",
                   help="this process, 0..P-1; process 0 writes the run directory (or "
                   "JAXJA_PROCESS_ID)")


def _join_processes(args: argparse.Namespace) -> None:
    """jax.distributed before any JAX computation, when the flags or JAXJA_* ask for it."""
    from jaxja.run import distributed

    distributed.initialize(*distributed.settings_from_env(
        args.coordinator, args.num_processes, args.process_id))


def _split_host(args: argparse.Namespace, num_seeds: int, env_devices: int = 1,
                seed_devices: int | None = None) -> None:
    """One process on CPU: a host device per seed (up to 8) or `seed_devices`, times each
    seed's env devices, before JAX starts (`jaxja.run.devices.use_host_devices`: seeds then
    run concurrently; which runs use them is `jaxja.run.devices.seed_devices`'s choice)."""
    from jaxja.run import devices, distributed

    coordinator, _, _ = distributed.settings_from_env(args.coordinator, args.num_processes,
                                                      args.process_id)
    if coordinator is None:
        devices.use_host_devices(num_seeds, seed_devices, env_devices)


def _run_layout(args: argparse.Namespace) -> tuple[int, int, int | None]:
    """(seeds, env devices per seed, seed devices): the flags', or with --resume the run's own
    (run.json, config.json), when they read."""
    if not args.resume:
        return args.seeds, args.env_devices or 1, args.devices
    found = rundir.RunDir(args.out).layout()
    if found is None:
        return 1, 1, args.devices  # the run's own checks will name what is wrong
    seeds, env_devices, devices = found
    return seeds, env_devices, args.devices if args.devices is not None else devices


def _sweep_layout(args: argparse.Namespace) -> tuple[int, int, int | None]:
    """(seeds, env devices per seed, seed devices) of a sweep: the flags', or with --resume
    its sweep.json's."""
    if not args.resume:
        return args.seeds, args.env_devices or 1, args.devices
    from jaxja.run.sweep import recorded_layout

    found = recorded_layout(args.out)
    if found is None:
        return args.seeds, 1, args.devices  # the sweep's own checks will name what is wrong
    seeds, env_devices, devices = found
    return seeds, env_devices, args.devices if args.devices is not None else devices


def _train_config(args: argparse.Namespace) -> TrainConfig:
    """The preset, then the flags given on top of it."""
    base = preset_settings(args.preset, args.env)
    env_overrides = {**dict(base.get("env_overrides", ())),
                     **parse_overrides(args.env_arg, "--env-arg")}
    net = dataclasses.replace(base.get("net", NetConfig()),
                              **given(args, [f.name for f in dataclasses.fields(NetConfig)]))
    train = given(args, [f.name for f in dataclasses.fields(TrainConfig)
                         if f.name not in _NOT_FLAGS]
                  + [MADDPG_PREFIX + f.name for f in dataclasses.fields(MaddpgConfig)])
    if train.get("experts"):  # the run directory is recorded as an absolute path
        train["experts"] = str(pathlib.Path(train["experts"]).resolve())
    return preset(args.preset, env=args.env, method=args.method, env_overrides=env_overrides,
                  net=net, **train)


def _train(args: argparse.Namespace) -> None:
    from jaxja.run.runner import Run

    _split_host(args, *_run_layout(args))
    _join_processes(args)  # before the config: building an env starts JAX
    config = None if args.resume else _train_config(args)
    if config is not None and run_writes():
        print(describe(config), flush=True)
    run = Run(config, args.out,
              num_seeds=args.seeds, seed=args.seed, resume=args.resume,
              overwrite=args.overwrite, progress=not args.no_progress,
              tensorboard=args.tensorboard, devices=args.devices,
              memory_limit=args.memory_limit)
    state = run.train(handle_signals=True)
    if not run.writer:
        return
    print(f"wrote {run.out / 'metrics.csv'} and {run.out / 'curves.png'}")
    if not args.no_attention and run.learner.agents.has_attention:
        import jax

        from jaxja.figures.episode import write_attention
        from jaxja.run.finished import seed_params

        path = write_attention(run.learner.env, run.learner.agents, seed_params(run, state, 0),
                               jax.random.PRNGKey(0), run.out / "attention.png",
                               overwrite=True, title=f"{run.config.env}, {run.config.method}, "
                               "seed 0, greedy")
        print(f"wrote {path}")


def _sweep(args: argparse.Namespace) -> None:
    from jaxja.run.sweep import Sweep, parse_grid

    _split_host(args, *_sweep_layout(args))
    _join_processes(args)
    base = grid = None
    if not args.resume:
        grid = parse_grid(args.grid)
        base = _train_config(args)
        if run_writes():
            print(describe(base), flush=True)
    sweep = Sweep(base, grid, args.out, num_seeds=args.seeds, seed=args.seed,
                  resume=args.resume, overwrite=args.overwrite,
                  progress=not args.no_progress, devices=args.devices,
                  memory_limit=args.memory_limit)
    if run_writes():
        print(f"{len(sweep.programs)} program(s) for {sum(len(p.settings) for p in sweep.programs)}"
              f" setting(s) x {sweep.num_seeds} seed(s)", flush=True)
    sweep.train()
    if run_writes():
        print(f"wrote {sweep.out / 'metrics.csv'}, {sweep.out / 'summary.csv'} and "
              f"{len(sweep.grid)} plot(s)")


def _eval(args: argparse.Namespace) -> None:
    from jaxja.run.finished import evaluate_run

    result = evaluate_run(args.run, args.env, args.episodes,
                          parse_overrides(args.env_arg, "--env-arg"), args.epsilon)
    path = pathlib.Path(args.json) if args.json else (
        pathlib.Path(args.run) / f"eval-{result['env']}.json")
    path.write_text(json.dumps(result, indent=2))
    print(f"{args.run} at {result['env_steps']:,} env steps, {result['episodes']} episodes "
          f"per seed on {result['env']}")
    for k, v in result["mean"].items():
        print(f"{k:24s} {v: .4f}  (std over seeds {result['std'][k]:.4f})")
    print(f"wrote {path}")


def _attention(args: argparse.Namespace) -> None:
    import jax

    from jaxja.figures.episode import write_attention
    from jaxja.run.finished import load_run, seed_params

    run, state = load_run(args.run)
    if not 0 <= args.seed < run.num_seeds:
        raise ValueError(f"--seed {args.seed}: the run has seeds 0..{run.num_seeds - 1}")
    path = write_attention(run.learner.env, run.learner.agents, seed_params(run, state, args.seed),
                           jax.random.PRNGKey(args.seed), pathlib.Path(args.out), args.tile,
                           args.steps, args.overwrite)
    print(f"wrote {path}")


def _reproduce(args: argparse.Namespace) -> None:
    from jaxja.run import devices
    from jaxja.study import reproduce
    from jaxja.study.matrix import BUDGETS

    budget = BUDGETS.get(args.budget)
    if budget is not None:  # an unknown budget is named by reproduce
        devices.use_host_devices(args.seeds or budget.seeds)
    path = reproduce(args.budget, args.out, args.only, args.seeds, args.resume,
                     progress=not args.no_progress, report_only=args.report_only)
    print(f"wrote {path}")


def _plot(args: argparse.Namespace) -> None:
    from jaxja.figures.curves import plot_runs
    from jaxja.run.rundir import RunDir

    runs = {}
    for r in map(RunDir, args.runs):
        runs[f"{r.config()[0].method} ({r.path.name})"] = r.metrics()
    plot_runs(runs, pathlib.Path(args.out))
    print(f"wrote {args.out}")


def _one_line_warning(message: Warning | str, category: type[Warning], *_: Any,
                      **__: Any) -> str:
    return f"jaxja: warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    warnings.formatwarning = _one_line_warning  # a warning is one line, as an error is
    from jaxja.run import compile_cache

    compile_cache.enable()
    try:
        {"train": _train, "sweep": _sweep, "eval": _eval, "attention": _attention, "plot": _plot,
         "reproduce": _reproduce}[
            args.command](args)
    except RunInterrupted as stop:
        print(f"\njaxja {args.command}: {stop}", file=sys.stderr)
        # A compiled call still running in a worker thread, or the other processes of the
        # run (which stop on their own once this one is gone): do not wait for them.
        if stop.busy or multi_process():
            _exit_now(stop.exit_code)
        return stop.exit_code
    except Exception as err:
        return _report(args.command, err)
    return 0


def _report(command: str, err: Exception) -> int:
    """The one-line error of a failed command and its exit status (errors of other kinds
    propagate with their traceback: they are bugs)."""
    lost = _lost_process_message(err)
    if lost:  # the exit's shutdown barrier would wait for the lost process, then abort
        print(f"jaxja {command}: error: {lost}", file=sys.stderr)
        _exit_now(LOST_EXIT_CODE)
    usage = isinstance(err, (ValueError, TypeError, FileExistsError, FileNotFoundError))
    if not usage and not isinstance(err, RuntimeError):
        raise err
    print(f"jaxja {command}: error: {err}", file=sys.stderr)
    if isinstance(err, DiskFullError):  # orbax's threads may still hold failed writes
        _exit_now(1)
    # RunDirError (a full disk too) and NonFiniteLossError are RuntimeErrors
    return 2 if usage else 1


def _exit_now(code: int) -> None:
    """Exit without the interpreter's teardown (threads of JAX or orbax still at work would
    print tracebacks there); what matters is on disk already."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    sys.exit(main())
