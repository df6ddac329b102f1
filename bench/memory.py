"""What a run needs in memory, per env and per seed, for each preset on Meetup 8x8: XLA's own
memory analysis of the compiled training chunk (what the runner checks before a run,
`jaxja/run/memory.py`), at two env counts, fitted as fixed + per env.

    python bench/memory.py                          # tiny, small, paper; ja, ippo, maddpg
    python bench/memory.py --presets small --methods ja

Writes bench/results/memory.json and prints a markdown table. Nothing is run: only compiled.
"""

from __future__ import annotations

import argparse
import json
import pathlib
from typing import Any

import jax
import numpy as np
from machine import machine  # bench/machine.py (scripts run from bench/)

from jaxja.algos.hparams import hparams, stack
from jaxja.config import preset
from jaxja.run import memory
from jaxja.run.devices import seed_sharding
from jaxja.run.programs import programs

RESULTS = pathlib.Path(__file__).resolve().parent / "results" / "memory.json"


def need(preset_name: str, method: str, num_envs: int, seeds: int) -> memory.Need:
    config = preset(preset_name, env="Meetup", method=method, num_envs=num_envs,
                    env_overrides=(("size", 8),))
    config = config.replace(eval_every=config.steps_per_update)
    p = programs(config, seed_sharding(1, 1))
    like = jax.eval_shape(p.init, jax.vmap(jax.random.PRNGKey)(np.arange(seeds)))
    compiled = p.chunk.lower(like, stack([hparams(config)] * seeds)).compile()
    return memory.program_need(compiled, like, num_envs, seeds, 1)


def measure(preset_name: str, method: str) -> dict[str, Any]:
    base = preset(preset_name, env="Meetup", method=method)
    n = base.num_envs
    one, two, seeds2 = need(preset_name, method, n, 1), need(preset_name, method, 2 * n, 1), \
        need(preset_name, method, n, 2)
    per_env = (two.total - one.total) / n
    return {"preset": preset_name, "method": method, "num_envs": n,
            "rollout_len": base.rollout_len, "bytes_one_seed": one.total,
            "bytes_per_env": per_env, "bytes_fixed": one.total - n * per_env,
            "bytes_per_seed": seeds2.total - one.total}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--presets", nargs="+", default=["tiny", "small", "paper"])
    ap.add_argument("--methods", nargs="+", default=["ja", "ippo", "maddpg"])
    args = ap.parse_args()
    records = [measure(p, m) for p in args.presets for m in args.methods]
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps({"machine": machine(), "records": records}, indent=1))
    print("| preset | method | envs x rollout | one seed | per env | per extra seed |")
    print("|---|---|---|---|---|---|")
    for r in records:
        print(f"| {r['preset']} | {r['method']} | {r['num_envs']} x {r['rollout_len']} | "
              f"{memory.gb(r['bytes_one_seed'])} | {memory.gb(r['bytes_per_env'])} | "
              f"{memory.gb(r['bytes_per_seed'])} |")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
