"""Environment throughput: env-steps/s of `lax.scan` over `vmap(env.step)` with a random policy.

    python bench/env_throughput.py                                  # the default sweep
    python bench/env_throughput.py --envs Meetup --num-envs 1024 4096 --steps 500
    python bench/env_throughput.py --reset both                     # with and without AutoReset

For each environment and batch size N one jitted program runs T steps of `jax.vmap(step)` in a
`jax.lax.scan`, with `AutoReset` (default), random actions and per-step keys pre-sampled outside
the timed call (or drawn inside the scan with --sampling scan), and the observation CONSUMED: every
step adds the sum of obs.image, obs.position, obs.direction, obs.extra, the rewards and the done
flags to an accumulator the program returns, so XLA cannot drop any of it. Compilation
(lower + compile) is timed apart; then one untimed-for-speed first run, then the best of
--repeats runs gives the steady-state figure. Prints a table and writes a JSON list of records
(bench/results/env_throughput.json by default); every record carries the machine (nproc, JAX
version, platform, load average when it was taken). See bench/README.md.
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

import jaxja_envs
from jaxja_envs import AutoReset, make

DEFAULT_ENVS = ("Meetup", "ColorGather", "StagHunt", "TaskList")
DEFAULT_SIZES = (1, 64, 1024, 4096)
DEFAULT_JSON = Path(__file__).resolve().parent / "results" / "env_throughput.json"


def _consume(obs, reward, done) -> jax.Array:
    """float32[N]: one number per env that depends on every part of the observation."""
    img = obs.image.astype(jnp.int32).sum(axis=tuple(range(1, obs.image.ndim)))
    small = (obs.position.sum((1, 2)) + obs.direction.sum(1)).astype(jnp.float32)
    return (img.astype(jnp.float32) + small + obs.extra.sum((1, 2)) + reward.sum(1)
            + done.astype(jnp.float32))


def build(env, num_envs: int, steps: int, autoreset: bool, sampling: str, consume: bool):
    """(run, args): `run(*args)` steps `num_envs` envs `steps` times and returns (state, acc)."""
    stepper = AutoReset(env) if autoreset else env
    vstep = jax.vmap(stepper.step)
    A, N = env.num_agents, num_envs

    def body(carry, x):
        state, acc = carry
        if sampling == "scan":
            k_act, k_step = jax.random.split(x)
            keys = jax.random.split(k_step, N)
            actions = jax.random.randint(k_act, (N, A), 0, env.num_actions, jnp.int32)
        else:
            keys, actions = x[0], x[1].astype(jnp.int32)
        obs, state, reward, done, _ = vstep(keys, state, actions)
        if consume:
            acc = acc + _consume(obs, reward, done)
        return (state, acc), None

    def run(state, xs):
        acc = jnp.zeros((N,), jnp.float32)
        (state, acc), _ = jax.lax.scan(body, (state, acc), xs)
        return state, acc

    key = jax.random.key(0)
    reset_key, key = jax.random.split(key)
    _, state = jax.jit(jax.vmap(env.reset))(jax.random.split(reset_key, N))
    if sampling == "scan":
        xs = jax.random.split(key, steps)
    else:
        k_act, k_step = jax.random.split(key)
        keys = jax.random.split(k_step, steps * N).reshape(steps, N)
        actions = jax.random.randint(k_act, (steps, N, A), 0, env.num_actions, jnp.int32)
        xs = (keys, actions.astype(jnp.uint8))
    jax.block_until_ready((state, xs))
    return run, (state, xs)


def measure(name: str, num_envs: int, steps: int, repeats: int, autoreset: bool,
            sampling: str, consume: bool) -> dict:
    env = make(name)
    load = os.getloadavg()[0]
    run, args = build(env, num_envs, steps, autoreset, sampling, consume)
    timing = time_program(run, args, repeats)
    best = timing["best_s"]
    env_steps = num_envs * steps
    return {
        "env": name, "num_envs": num_envs, "num_agents": env.num_agents,
        "grid": [env.height, env.width], "steps": steps, "autoreset": autoreset,
        "sampling": sampling, "obs_consumed": consume, "repeats": repeats,
        "env_steps_per_s": env_steps / best, "agent_steps_per_s": env_steps * env.num_agents / best,
        **timing,
        "loadavg_1m_before": load, "loadavg_1m_after": os.getloadavg()[0],
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def _si(x: float) -> str:
    for div, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if x >= div:
            return f"{x / div:.3g} {suffix}"
    return f"{x:.3g}"


HEADER = (f"{'env':<12} {'num_envs':>8} {'reset':>5} {'env-steps/s':>12} "
          f"{'agent-steps/s':>14} {'compile s':>9} {'best s':>7} {'load':>5}")


def row(r: dict) -> str:
    return (f"{r['env']:<12} {r['num_envs']:>8} {'auto' if r['autoreset'] else 'none':>5} "
            f"{_si(r['env_steps_per_s']):>12} {_si(r['agent_steps_per_s']):>14} "
            f"{r['compile_s']:>9.2f} {r['best_s']:>7.3f} {r['loadavg_1m_before']:>5.2f}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS),
                   help=f"registered names (default: {' '.join(DEFAULT_ENVS)})")
    p.add_argument("--num-envs", nargs="+", type=int, default=list(DEFAULT_SIZES),
                   help="parallel envs (default: 1 64 1024 4096)")
    p.add_argument("--steps", type=int, default=1000, help="scan length T (default 1000)")
    p.add_argument("--repeats", type=int, default=3, help="timed runs, best kept (default 3)")
    p.add_argument("--reset", choices=("auto", "none", "both"), default="auto",
                   help="with AutoReset (auto, default), without (none), or both")
    p.add_argument("--sampling", choices=("presampled", "scan"), default="presampled",
                   help="actions and step keys pre-sampled outside the timed call (default) "
                        "or drawn inside the scan")
    p.add_argument("--no-consume", action="store_true",
                   help="do not consume the observation (XLA may then drop it: inflated figures)")
    p.add_argument("--json", type=Path, default=DEFAULT_JSON,
                   help=f"where to write the records (default {DEFAULT_JSON})")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --json file")
    args = p.parse_args(argv)

    for name in args.envs:  # bad input fails before anything compiles
        try:
            make(name)
        except (ValueError, TypeError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    if any(n < 1 for n in args.num_envs) or args.steps < 1 or args.repeats < 1:
        print("error: --num-envs, --steps and --repeats must be >= 1", file=sys.stderr)
        return 2
    if args.json.exists() and not args.overwrite:
        print(f"error: {args.json} exists; pass --overwrite or choose --json PATH",
              file=sys.stderr)
        return 2
    args.json.parent.mkdir(parents=True, exist_ok=True)

    info = machine()
    print(f"jax {info['jax']} on {info['backend']} ({info['device']}), nproc {info['nproc']}, "
          f"{info['cpu']}; jaxja_envs at {Path(jaxja_envs.__file__).parent}")
    print(f"T={args.steps} steps per run, best of {args.repeats}, sampling={args.sampling}, "
          f"observation {'NOT ' if args.no_consume else ''}consumed")
    print(HEADER, flush=True)
    resets = {"auto": (True,), "none": (False,), "both": (True, False)}[args.reset]
    records = []
    for name in args.envs:
        for n in args.num_envs:
            for autoreset in resets:
                r = measure(name, n, args.steps, args.repeats, autoreset, args.sampling,
                            not args.no_consume)
                r["machine"] = info
                records.append(r)
                print(row(r), flush=True)
                args.json.write_text(json.dumps(records, indent=1) + "\n")
    print(f"wrote {len(records)} records to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
