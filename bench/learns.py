"""Does the default preset learn each task, and how fast? Trains `jaxja train --env X --method M
--seeds 2` (the `small` preset, as a user runs it) and says pass or fail against the task's
target, with the env steps and the wall-clock minutes to reach it.

    python bench/learns.py --env StagHunt            # one task (ja)
    python bench/learns.py --env all                 # every task in turn
    python bench/learns.py --env Meetup --resume     # carry on an interrupted run

The targets (greedy evaluation, the paper's protocol; the mean over the 2 seeds at one
evaluation point; `best blind` is the best image-blind policy's return from
bench/results/baselines.json, written by bench/baselines.py):

| task | method | target | within |
|---|---|---|---|
| StagHunt 8x8 | ja | >= 1 stag hunted per episode and a return >= 1.5 x best blind | 1M env steps |
| ColorGather 8x8 | ja | a return >= 1.5 x best blind | 1M env steps |
| TaskList 8x8, one agent | attention | the goal reached in >= 50% of episodes | 2M env steps |
| Meetup 8x8 | ja | >= 50% of episodes end in a meeting | 1M env steps |

The time to a target counts from the command's start (compilation included) to the moment the
evaluation point that first meets it is written, read by polling metrics.csv every 2 s.
Writes bench/results/learns.json (one record per task, merged with earlier records) and the
runs under --runs (default runs/learns/TASK).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import pathlib
import subprocess
import sys
import time
from typing import Any

from machine import checkout_commit, machine  # bench/machine.py (scripts run from bench/)

BENCH = pathlib.Path(__file__).resolve().parent
RESULTS = BENCH / "results" / "learns.json"
BASELINES = BENCH / "results" / "baselines.json"

# task -> (method, within env steps, [(metric, threshold or "blind x K")])
TARGETS: dict[str, tuple[str, int, list[tuple[str, float | str]]]] = {
    "StagHunt": ("ja", 1_000_000, [("eval_stags_hunted", 1.0), ("eval_return", "blind x 1.5")]),
    "ColorGather": ("ja", 1_000_000, [("eval_return", "blind x 1.5")]),
    "TaskList": ("attention", 2_000_000, [("eval_goals_reached", 0.5)]),
    "Meetup": ("ja", 1_000_000, [("eval_meetings", 0.5)]),
}


def thresholds(task: str, baselines: dict[str, Any]) -> dict[str, float]:
    """The target's metrics and their thresholds, the blind bars read from baselines.json."""
    out = {}
    for metric, value in TARGETS[task][2]:
        if isinstance(value, str):  # "blind x K"
            if task not in baselines:
                raise SystemExit(f"{BASELINES} has no {task}: run python bench/baselines.py")
            value = float(value.split("x")[1]) * baselines[task]["best_blind"]["return"]
        out[metric] = round(float(value), 3)
    return out


def seed_means(path: pathlib.Path) -> dict[int, dict[str, float]]:
    """env_steps -> the mean over seeds of every metric at that evaluation point."""
    by_step: dict[int, list[dict[str, str]]] = {}
    if path.exists():
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                by_step.setdefault(int(row["env_steps"]), []).append(row)
    means = {}
    for step, rows in sorted(by_step.items()):
        means[step] = {k: sum(float(r[k]) for r in rows) / len(rows) for k in rows[0]
                       if k not in ("seed", "chunk") and rows[0][k] not in ("", "nan")}
        means[step]["seeds"] = len(rows)
    return means


def train(task: str, out: pathlib.Path, resume: bool, seeds: int) -> dict[int, float]:
    """Run the CLI; returns env_steps -> seconds since the start when that point was written."""
    method = TARGETS[task][0]
    cmd = [sys.executable, "-m", "jaxja", "train", "--env", task, "--method", method,
           "--seeds", str(seeds), "--out", str(out), "--no-progress"]
    cmd += ["--resume"] if resume else ["--overwrite"]
    print(" ".join(cmd[1:]), flush=True)
    seen: dict[int, float] = {}
    start = time.perf_counter()
    proc = subprocess.Popen(cmd)
    while True:
        done = proc.poll() is not None
        for step in seed_means(out / "metrics.csv"):
            seen.setdefault(step, round(time.perf_counter() - start, 1))
        if done:
            break
        time.sleep(2)
    if proc.returncode:
        raise SystemExit(f"jaxja train failed for {task} (exit {proc.returncode})")
    return seen


def judge(task: str, out: pathlib.Path, seen: dict[int, float], bars: dict[str, float],
          resumed: bool) -> dict[str, Any]:
    means = seed_means(out / "metrics.csv")
    within = TARGETS[task][1]
    hit = next((s for s, m in means.items() if s <= within
                and all(m.get(k, float("-inf")) >= v for k, v in bars.items())), None)
    last = max(means)
    return {
        "task": task, "method": TARGETS[task][0], "target": bars, "within_env_steps": within,
        "passed": hit is not None, "env_steps_to_target": hit,
        "minutes_to_target": None if hit is None or resumed else round(seen[hit] / 60, 1),
        "resumed": resumed,
        "final": {"env_steps": last, **{k: round(means[last][k], 3) for k in
                                        sorted(set(bars) | {"eval_return"})
                                        if k in means[last]}},
        "curve": {s: {k: round(m[k], 3) for k in bars if k in m} for s, m in means.items()},
        "seconds_at": seen,
    }


def commit() -> str:
    return checkout_commit() or "unknown"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", required=True, choices=[*TARGETS, "all"])
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--runs", type=pathlib.Path, default=pathlib.Path("runs/learns"))
    p.add_argument("--resume", action="store_true", help="continue the runs in --runs")
    p.add_argument("--out", type=pathlib.Path, default=RESULTS)
    args = p.parse_args()
    baselines = {r["env"]: r for r in json.loads(BASELINES.read_text())["records"]}
    tasks = list(TARGETS) if args.env == "all" else [args.env]
    records = json.loads(args.out.read_text())["records"] if args.out.exists() else {}
    failed = []
    for task in tasks:
        bars = thresholds(task, baselines)
        load_before = os.getloadavg()
        seen = train(task, args.runs / task, args.resume, args.seeds)
        record = judge(task, args.runs / task, seen, bars, args.resume)
        record.update(command=f"python bench/learns.py --env {task}", commit=commit(),
                      load_average_before=[round(x, 2) for x in load_before],
                      load_average_after=[round(x, 2) for x in os.getloadavg()])
        records[task] = record
        verdict = "PASS" if record["passed"] else "FAIL"
        when = (f"at {record['env_steps_to_target']:,} env steps"
                + (f", {record['minutes_to_target']} min" if record["minutes_to_target"]
                   else "") if record["passed"] else f"not within {record['within_env_steps']:,}")
        print(f"{verdict} {task} ({record['method']}): target {bars} {when}; at the end "
              f"{record['final']}", flush=True)
        failed += [] if record["passed"] else [task]
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"machine": machine(), "records": records}, indent=1)
                            + "\n")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
