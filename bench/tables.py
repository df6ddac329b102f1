"""bench/README.md's tables of results, written from the JSON records under bench/results/.

    python bench/tables.py            # rewrite the tables in bench/README.md
    python bench/tables.py --check    # exit 1 if one differs from its records (the suite's test)

A table sits between `<!-- table:NAME -->` and `<!-- /table -->`; NAME is a function here.
Every table says which machine and dates its records come from.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import re
import sys
from collections.abc import Callable
from typing import Any

HERE = pathlib.Path(__file__).resolve().parent
RESULTS = HERE / "results"
README = HERE / "README.md"


def _load(name: str) -> Any:
    return json.loads((RESULTS / f"{name}.json").read_text())


def _rate(x: float) -> str:
    return f"{x / 1e6:.2f} M" if x >= 1e6 else f"{x / 1e3:.0f} k"


def _source(records: list[dict[str, Any]]) -> str:
    """'(2 cores of CPU, recorded DATE to DATE, 1-minute load L to L)'."""
    cpus = sorted({f"{r['machine']['nproc']} cores of {r['machine']['cpu']}" for r in records})
    days = sorted(r["time"][:10] for r in records)
    span = days[0] if days[0] == days[-1] else f"{days[0]} to {days[-1]}"
    return f"*{'; '.join(cpus)}, recorded {span}.*"


def env_throughput() -> list[str]:
    """env-steps/s per env and batch size, with AutoReset, the observation consumed."""
    records = [r for r in _load("env_throughput") if r["autoreset"]]
    sizes = sorted({r["num_envs"] for r in records})
    envs = list(dict.fromkeys(r["env"] for r in records))
    latest = {(r["env"], r["num_envs"]): r for r in sorted(records, key=lambda r: r["time"])}
    lines = ["| env (agents) | " + " | ".join(f"{n} env{'s' * (n > 1)}" for n in sizes) + " |",
             "|---" * (len(sizes) + 1) + "|"]
    for env in envs:
        agents = next(r["num_agents"] for r in records if r["env"] == env)
        cells = [_rate(latest[env, n]["env_steps_per_s"]) if (env, n) in latest else ""
                 for n in sizes]
        lines.append(f"| {env} ({agents}) | " + " | ".join(cells) + " |")
    navix = _load("navix_throughput")[-1]
    ours = latest.get(("Meetup", navix["num_envs"]))
    lines += ["", f"navix's {navix['env'].split(':')[-1]} at {navix['num_envs']} envs, the same "
              f"protocol: {_rate(navix['env_steps_per_s'])}"
              + (f" (Meetup: {ours['env_steps_per_s'] / navix['env_steps_per_s']:.1f}x)"
                 if ours else "") + ".", "", _source(records + [navix])]
    return lines


def _current(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Our own records (not a --baseline revision's), the latest per job."""
    out: dict[tuple, dict[str, Any]] = {}
    for r in sorted(records, key=lambda r: r["time"]):
        if "revision" not in r and "skipped" not in r and "error" not in r:
            out[r["config"], r["method"], r["seeds"], r.get("env_devices", 1)] = r
    return list(out.values())


def train_throughput() -> list[str]:
    """One PPO (or MADDPG) update per configuration and method: its speed and cost."""
    records = _current(_load("train_throughput"))
    lines = ["| config | grid, envs x steps | method | seeds | env devices | agent-steps/s | "
             "update s | GFLOP/s | % of the matmul ceiling | peak RSS MB | recorded |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(records, key=lambda r: (r["config"], r["method"], r["seeds"],
                                            r.get("env_devices", 1))):
        shape = f"{r['grid'][0]}x{r['grid'][1]}, {r['num_envs']} x {r['rollout_len']}"
        lines.append(
            f"| {r['config']} | {shape} | {r['method']} | {r['seeds']} | "
            f"{r.get('env_devices', 1)} | "
            f"{r['agent_steps_per_s']:,.0f} | {r['update_s']:.3f} | {r['gflops_per_s']:.1f} | "
            f"{100 * r['fraction_of_matmul']:.1f}% | {r['peak_rss_mb']:,.0f} | {r['time'][:10]} |")
    seeds = [r for r in records if r["seeds"] > 1 and "seed_ratio_devices" in r]
    for r in seeds:
        lines += ["", f"{r['seeds']} seeds of {r['config']} {r['method']} in one program: "
                  f"{r['seed_ratio']:.2f}x one seed's time on one device, "
                  f"{r['seed_ratio_devices']:.2f}x split over {r['seed_devices']} host devices "
                  f"(one seed: {r['update_s_1seed']:.2f} s)."]
    return lines + ["", "A config's rows recorded on different days ran different code: the "
                    "`small` rows on a 6x6 grid are the preset before it became 8x8 one-hot "
                    "(`small6raw` is that preset rerun).", "", _source(records)]


def adapters_throughput() -> list[str]:
    """Steps/s of each adapter, per env and batch size."""
    records = _load("adapters_throughput")
    cols = list(dict.fromkeys((r["adapter"], r["num_envs"]) for r in records))
    envs = list(dict.fromkeys(r["env"] for r in records))
    got = {(r["env"], r["adapter"], r["num_envs"]): r["steps_per_s"] for r in records}
    lines = ["| env | " + " | ".join(f"{a}, {n} env{'s' * (n > 1)}" for a, n in cols) + " |",
             "|---" * (len(cols) + 1) + "|"]
    for env in envs:
        cells = [_rate(got[env, a, n]) if (env, a, n) in got else "" for a, n in cols]
        lines.append(f"| {env} | " + " | ".join(cells) + " |")
    load = records[0]["load_average"]
    cpu = records[0]["machine"]
    return lines + ["", f"*{cpu['nproc']} cores of {cpu['cpu']}; load average {', '.join(load)} "
                    "(1, 5, 15 minutes) when it ran: read the ratios, not the figures.*"]


TABLES: dict[str, Callable[[], list[str]]] = {
    "env_throughput": env_throughput, "train_throughput": train_throughput,
    "adapters_throughput": adapters_throughput}
BLOCK = re.compile(r"<!-- table:(\w+) -->\n.*?<!-- /table -->", re.S)


def fill(text: str) -> str:
    """`text` with every table block rewritten from its records."""
    return BLOCK.sub(lambda m: f"<!-- table:{m.group(1)} -->\n"
                     + "\n".join(TABLES[m.group(1)]()) + "\n<!-- /table -->", text)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--check", action="store_true", help="only compare; exit 1 on a difference")
    args = p.parse_args()
    text = README.read_text()
    new = fill(text)
    if args.check:
        sys.exit(0 if new == text else 1)
    README.write_text(new)
    print(f"wrote {README}")


if __name__ == "__main__":
    main()
