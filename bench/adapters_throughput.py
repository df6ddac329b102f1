"""Adapter throughput: steps/s of the PettingZoo, Gymnasium and JaxMARL adapters.

    python bench/adapters_throughput.py                     # the default set
    python bench/adapters_throughput.py --envs StagHunt --steps 5000

PettingZoo and Gymnasium step one env from Python (one compiled step a call, outputs copied to
NumPy and split per agent), with actions drawn beforehand, resetting when an episode ends; the
figure beside them, "jit step from Python", is the same loop calling the adapters' compiled
step directly (outputs fetched to the host, no resets, no dicts): the floor that any
host-side adapter pays. JaxMARL runs inside
one program (`lax.scan` over `vmap(env.step)`, its auto-reset included, the observation summed
so XLA keeps it), against the same program on `AutoReset(env)`. Compilation is excluded; best
of --repeats. Prints a table and writes JSON (bench/results/adapters_throughput.json).
"""

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from machine import machine  # bench/machine.py (scripts run from bench/)

import jaxja_envs
from jaxja_envs.adapters import _host

DEFAULT_ENVS = ("Meetup", "ColorGather", "StagHunt", "TaskList")
DEFAULT_JSON = Path(__file__).resolve().parent / "results" / "adapters_throughput.json"


def best(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def python_loop(name, steps, repeats):
    """steps/s of pettingzoo_env and of the bare jitted step, both driven from Python."""
    pz = jaxja_envs.pettingzoo_env(name)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 7, (steps, pz.env.num_agents))
    pz.reset(seed=0)

    def run_pz():
        for t in range(steps):
            if not pz.agents:
                pz.reset()
            pz.step(dict(zip(pz.possible_agents, actions[t], strict=True)))

    env = pz.env
    _, step = _host.compiled(env)  # the adapter's own compiled step (key split inside)
    key, _, state = _host.compiled(env)[0](jax.random.key(0))
    acts = actions.astype(np.int32)

    def run_raw():
        k, st = key, state
        for t in range(steps):
            k, obs, st, reward, done, _ = step(k, st, acts[t])
            jax.device_get((obs, reward, done))  # what a host-side adapter must fetch

    run_pz()  # compile and warm
    run_raw()
    return steps / best(run_pz, repeats), steps / best(run_raw, repeats)


def gymnasium_loop(name, overrides, steps, repeats):
    env = jaxja_envs.gymnasium_env(name, **overrides)
    actions = np.random.default_rng(0).integers(0, 3, steps)  # turns and forward
    env.reset(seed=0)

    def run():
        for t in range(steps):
            _, _, term, trunc, _ = env.step(int(actions[t]))
            if term or trunc:
                env.reset()

    run()
    return steps / best(run, repeats)


def in_program(env, stepper, num_envs, steps, repeats, jaxmarl):
    """env-steps/s of lax.scan over vmap(step) inside one jitted program."""
    A = env.num_agents

    def run(key):
        keys = jax.random.split(key, num_envs)
        obs, state = jax.vmap(stepper.reset)(keys)

        def body(carry, k):
            state, acc = carry
            k_act, k_step = jax.random.split(k)
            a = jax.random.randint(k_act, (num_envs, A), 0, 7, jnp.int32)
            if jaxmarl:
                a = {name: a[:, i] for i, name in enumerate(stepper.agents)}
            obs, state, reward, done, _ = jax.vmap(stepper.step)(
                jax.random.split(k_step, num_envs), state, a)
            acc = acc + sum(jnp.sum(x.astype(jnp.float32)) for x in jax.tree.leaves(obs))
            acc = acc + sum(jnp.sum(r) for r in jax.tree.leaves(reward))
            return (state, acc), None

        (_, acc), _ = jax.lax.scan(body, (state, jnp.float32(0)), jax.random.split(key, steps))
        return acc

    compiled = jax.jit(run).lower(jax.random.key(0)).compile()
    jax.block_until_ready(compiled(jax.random.key(0)))
    return num_envs * steps / best(lambda: jax.block_until_ready(
        compiled(jax.random.key(1))), repeats)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS))
    p.add_argument("--steps", type=int, default=2000, help="Python-loop steps per measurement")
    p.add_argument("--num-envs", type=int, nargs="+", default=[1, 1024],
                   help="batch sizes of the in-program (JaxMARL) measurement")
    p.add_argument("--scan-steps", type=int, default=500)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", type=Path, default=DEFAULT_JSON)
    args = p.parse_args(argv)

    from jaxja_envs.adapters.jaxmarl import JaxMARLEnv

    info = machine()
    records = []
    for name in args.envs:
        pz, raw = python_loop(name, args.steps, args.repeats)
        records.append(dict(adapter="pettingzoo", env=name, num_envs=1, steps_per_s=pz))
        records.append(dict(adapter="jit step from Python", env=name, num_envs=1,
                            steps_per_s=raw))
        env = jaxja_envs.make(name)
        for n in args.num_envs:
            jm = in_program(env, JaxMARLEnv(env), n, args.scan_steps, args.repeats, True)
            base = in_program(env, jaxja_envs.AutoReset(env), n, args.scan_steps,
                              args.repeats, False)
            records.append(dict(adapter="jaxmarl (in jit)", env=name, num_envs=n,
                                steps_per_s=jm))
            records.append(dict(adapter="AutoReset (in jit)", env=name, num_envs=n,
                                steps_per_s=base))
        print(f"  {name}: done", file=sys.stderr)
    for overrides in ({"size": 8},):
        gs = gymnasium_loop("Empty", overrides, args.steps, args.repeats)
        records.append(dict(adapter="gymnasium", env="Empty-8x8", num_envs=1, steps_per_s=gs))

    load = Path("/proc/loadavg").read_text().split()[:3] if Path("/proc/loadavg").exists() \
        else None
    for r in records:
        r.update(machine=info, load_average=load)
    print(f"{'adapter':24s} {'env':12s} {'envs':>6s} {'env-steps/s':>14s}")
    for r in records:
        print(f"{r['adapter']:24s} {r['env']:12s} {r['num_envs']:6d} "
              f"{r['steps_per_s']:14,.0f}")
    print(f"(load average {load}, {info['nproc']} cores, jax {info['jax']})")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(records, indent=1))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
