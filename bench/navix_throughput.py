"""navix's throughput under env_throughput.py's protocol: the reference the speed aim names.

    pip install navix          # not a jaxja dependency; Python 3.11 resolves navix 0.7.4
    python bench/navix_throughput.py                       # DoorKey-8x8 at 1024 and 4096 envs
    python bench/navix_throughput.py --envs Navix-Empty-8x8-v0 --num-envs 64 4096

Same program shape as `env_throughput.py`: one jit of `lax.scan` over T steps of
`jax.vmap(env.step)` (navix's built-in auto-reset), actions pre-sampled outside the timed call,
the observation consumed into an accumulator; best of --repeats runs after a first run. Records
go to bench/results/navix_throughput.json (same fields as env_throughput's, `env` prefixed
"navix:"); run it beside `env_throughput.py --envs Meetup --num-envs 4096`, in turn, on a quiet
machine, and compare figures of the same session only.
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
from machine import machine  # bench/machine.py (scripts run from bench/)
from timing import time_program

try:
    import navix as nx
except ImportError:
    sys.exit("navix is not installed: `pip install navix` (not a jaxja dependency; it may "
             "want its own virtual environment)")

DEFAULT_JSON = Path(__file__).resolve().parent / "results" / "navix_throughput.json"


def build(name: str, num_envs: int, steps: int):
    """(run, args): `run(*args)` steps `num_envs` navix envs `steps` times."""
    env = nx.make(name, observation_fn=nx.observations.symbolic)
    num_actions = len(env.action_set)

    def body(carry, action):
        timestep, acc = carry
        timestep = jax.vmap(env.step)(timestep, action)
        obs_sum = timestep.observation.astype(jnp.float32).sum(
            axis=tuple(range(1, timestep.observation.ndim)))
        acc = acc + obs_sum + timestep.reward + (timestep.step_type > 0)
        return (timestep, acc), None

    def run(timestep, actions):
        acc = jnp.zeros((num_envs,), jnp.float32)
        (timestep, acc), _ = jax.lax.scan(body, (timestep, acc), actions)
        return timestep, acc

    k_reset, k_act = jax.random.split(jax.random.PRNGKey(0))
    timestep = jax.jit(jax.vmap(env.reset))(jax.random.split(k_reset, num_envs))
    actions = jax.random.randint(k_act, (steps, num_envs), 0, num_actions, jnp.int32)
    return run, (timestep, actions)


def measure(name: str, num_envs: int, steps: int, repeats: int) -> dict:
    run, args = build(name, num_envs, steps)
    load = round(os.getloadavg()[0], 2)
    timing = time_program(run, args, repeats)
    best = timing["best_s"]
    return {"env": f"navix:{name}", "num_envs": num_envs, "num_agents": 1, "steps": steps,
            "autoreset": True, "obs_consumed": True, "sampling": "presampled",
            "env_steps_per_s": num_envs * steps / best, "agent_steps_per_s":
            num_envs * steps / best, **timing,
            "navix": nx.__version__ if hasattr(nx, "__version__") else "?",
            "loadavg_1m_before": load, "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
            "machine": machine()}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", nargs="+", default=["Navix-DoorKey-8x8-v0"])
    p.add_argument("--num-envs", nargs="+", type=int, default=[1024, 4096])
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", type=Path, default=DEFAULT_JSON)
    args = p.parse_args(argv)
    records = json.loads(args.json.read_text()) if args.json.exists() else []
    for name in args.envs:
        for n in args.num_envs:
            rec = measure(name, n, args.steps, args.repeats)
            print(f"{rec['env']:32s} {n:6d} envs  {rec['env_steps_per_s'] / 1e3:8.0f} k "
                  f"env-steps/s  (best {rec['best_s']:.2f} s, load {rec['loadavg_1m_before']})",
                  flush=True)
            records = [r for r in records if (r["env"], r["num_envs"]) != (rec["env"], n)]
            records.append(rec)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(records, indent=1))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
