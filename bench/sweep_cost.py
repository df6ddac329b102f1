"""Cost of a sweep of K settings in one program against K separate runs.

    python bench/sweep_cost.py                       # K=4 learning rates x 2 seeds (minutes)
    python bench/sweep_cost.py --k 2 --steps 10240 --env Meetup --preset tiny

Each arm runs in a fresh subprocess with the persistent compilation cache off (so K separate
runs each compile, as they would in K fresh processes without a cache) and once with a shared
cache (runs 2..K of the same shapes then load run 1's program: the settings are traced,
`jaxja.algos.hparams`). Wall time includes compiling and writing the run directories.
Writes bench/results/sweep_cost.json (see bench/README.md).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import machine  # bench/machine.py (scripts run from bench/)

RESULTS = Path(__file__).parent / "results" / "sweep_cost.json"


def timed(cmd: list[str], cache: str | None) -> float:
    env = {**os.environ, "JAXJA_COMPILATION_CACHE": "1" if cache else "0"}
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    if cache:
        env["JAXJA_CACHE_DIR"] = cache
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="StagHunt")
    p.add_argument("--method", default="ja")
    p.add_argument("--preset", default="small")
    p.add_argument("--k", type=int, default=4, help="learning rates swept")
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--steps", type=int, default=20_480)
    p.add_argument("--json", default=str(RESULTS))
    args = p.parse_args()
    lrs = [f"{1e-4 * 3 ** i:.3g}" for i in range(args.k)]
    common = ["--env", args.env, "--method", args.method, "--preset", args.preset,
              "--seeds", str(args.seeds), "--total-steps", str(args.steps),
              "--eval-every", str(args.steps), "--no-progress"]
    jaxja = [sys.executable, "-m", "jaxja"]
    load = os.getloadavg()[0]
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        for cached in (False, True):
            cache = f"{tmp}/cache" if cached else None
            sweep = timed(jaxja + ["sweep", *common, "--grid", f"lr={','.join(lrs)}",
                                   "--out", f"{tmp}/sweep-{cached}"], cache)
            separate = sum(timed(jaxja + ["train", *common, "--lr", lr, "--no-attention",
                                          "--out", f"{tmp}/run-{cached}-{lr}"], cache)
                           for lr in lrs)
            records.append({"cache": cached, "sweep_s": round(sweep, 1),
                            "separate_s": round(separate, 1),
                            "speedup": round(separate / sweep, 2)})
    out = {"env": args.env, "method": args.method, "preset": args.preset, "k": args.k,
           "seeds": args.seeds, "steps": args.steps, "lrs": lrs, "load_before": load,
           "load_after": os.getloadavg()[0], "machine": machine(), "records": records}
    print(f"{args.k} settings x {args.seeds} seeds, {args.steps:,} steps, {args.preset} "
          f"{args.env} {args.method} (load {load:.1f})")
    print("| compilation cache | one sweep (s) | K separate runs (s) | speed-up |")
    print("|---|---|---|---|")
    for r in records:
        print(f"| {'shared' if r['cache'] else 'off'} | {r['sweep_s']} | {r['separate_s']} | "
              f"{r['speedup']}x |")
    Path(args.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
