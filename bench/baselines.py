"""The bars a learned policy must clear: the uniform random policy and the best image-blind policy
(a fixed action distribution that never looks at the observation), per task.

A blind policy can score well: on StagHunt a walk that mostly goes forward eats plants, on
ColorGather forward and pickup in equal parts collect coins. "Learned" therefore means above
the best of these, not above random. The search: the uniform policy, four hand-made walks and
92 Dirichlet(0.5) draws over the 7 actions, each played for `--episodes` episodes with the same
keys; the best is the highest mean return (a maximum over noisy means: a conservative bar).

    python bench/baselines.py                      # the four tasks of the `small` preset
    python bench/baselines.py --env StagHunt --env-arg size=8

Writes bench/results/baselines.json (one record per task: return, events, settings, the
episodes), from which docs/learning.md's table is written (`markdown`; a test checks it).
"""

from __future__ import annotations

import argparse
import json
import pathlib
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from machine import machine  # bench/machine.py (scripts run from bench/)

import jaxja_envs
from jaxja.config.compiler import jit
from jaxja_envs.overrides import parse_overrides

RESULTS = pathlib.Path(__file__).resolve().parent / "results" / "baselines.json"
ACTIONS = ("left", "right", "forward", "pickup", "drop", "toggle", "done")


def tasks() -> list[tuple[str, dict[str, Any]]]:
    """The tasks as the `small` preset trains them (its env settings; TaskList's expert
    alone), and Meetup with the env's own reward (the paper's `previous_target`) beside the
    preset's `current_target`: the two give different bars."""
    from jaxja.config import preset

    def settings(env: str) -> dict[str, Any]:
        return dict(sorted(dict(preset("small", env=env).env_overrides).items()))

    return [("StagHunt", settings("StagHunt")), ("ColorGather", settings("ColorGather")),
            ("TaskList", settings("TaskList") | {"num_agents": 1}),
            ("Meetup", settings("Meetup")),
            ("Meetup", settings("Meetup") | {"distance_reward": "previous_target"})]


def markdown(records: list[dict[str, Any]]) -> list[str]:
    """The bars' table (docs/learning.md's, written from baselines.json by this code)."""
    lines = ["| task (its settings) | agents | uniform random | best image-blind policy | "
             "the best blind policy's events per episode |", "|---|---|---|---|---|"]
    for r in records:
        env = jaxja_envs.make(r["env"], **r["settings"])
        settings = ", ".join(f"{k}={v}" for k, v in r["settings"].items())
        events = ", ".join(f"{k} {v:g}" for k, v in r["best_blind"]["events"].items() if v)
        lines.append(f"| {r['env']} ({settings}) | {env.num_agents} | "
                     f"{r['uniform']['return']:.2f} | {r['best_blind']['return']:.2f} | "
                     f"{events or 'none'} |")
    return lines


def candidates(seed: int = 0) -> np.ndarray:
    """[P, 7] action distributions: uniform, four walks, 92 Dirichlet draws."""
    t = 1e-6
    walks = [[left, left, fwd, pick, t, t, t] for fwd, left, pick in
             ((0.5, 0.25, t), (0.7, 0.15, t), (0.4, 0.1, 0.4), (0.3, 0.2, 0.3))]
    draws = np.random.default_rng(seed).dirichlet(np.full(7, 0.5), 92)
    probs = np.concatenate([np.full((1, 7), 1 / 7), np.array(walks), draws]) + t
    return probs / probs.sum(-1, keepdims=True)


def play(env: Any, probs: np.ndarray, episodes: int, seed: int = 9) -> dict[str, np.ndarray]:
    """Per candidate [P]: mean summed return and mean count of every env event per episode."""
    def one(logp: jax.Array, key: jax.Array) -> dict[str, jax.Array]:
        k_reset, k_run = jax.random.split(key)
        _, state = jax.vmap(env.reset)(jax.random.split(k_reset, episodes))

        def step(carry, k):
            state, alive, total = carry
            k_act, k_env = jax.random.split(k)
            actions = jax.random.categorical(k_act, logp, shape=(episodes, env.num_agents))
            _, state, reward, done, info = jax.vmap(env.step)(
                jax.random.split(k_env, episodes), state, actions)
            got = {"return": reward.sum(-1)} | {e: info["events"][e] for e in env.event_names}
            total = {k: total[k] + alive * jnp.asarray(v, jnp.float32) for k, v in got.items()}
            return (state, alive & ~done, total), None

        zero = {k: jnp.zeros(episodes) for k in ("return", *env.event_names)}
        (_, _, total), _ = jax.lax.scan(step, (state, jnp.ones(episodes, bool), zero),
                                        jax.random.split(k_run, env.max_steps))
        return {k: v.mean() for k, v in total.items()}

    run = jit(jax.vmap(one, in_axes=(0, None)))
    return {k: np.asarray(v) for k, v in run(jnp.log(probs), jax.random.PRNGKey(seed)).items()}


def baselines(name: str, settings: dict[str, Any], episodes: int) -> dict[str, Any]:
    env = jaxja_envs.make(name, **settings)
    probs = candidates()
    out = play(env, probs, episodes)
    best = int(np.argmax(out["return"][1:])) + 1

    def record(i: int) -> dict[str, Any]:
        return {"return": round(float(out["return"][i]), 3),
                "events": {e: round(float(out[e][i]), 3) for e in env.event_names},
                "action_probabilities": dict(zip(ACTIONS, np.round(probs[i], 3).tolist(),
                                                 strict=True))}

    return {"env": name, "settings": settings, "episodes": episodes,
            "uniform": record(0), "best_blind": record(best)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default=None, help="one env (default: the four tasks)")
    p.add_argument("--env-arg", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--episodes", type=int, default=256)
    p.add_argument("--out", type=pathlib.Path, default=RESULTS)
    args = p.parse_args()
    todo = ([(args.env, parse_overrides(args.env_arg, "--env-arg"))] if args.env else tasks())
    records = [baselines(name, settings, args.episodes) for name, settings in todo]
    print(f"{'task':<40} {'uniform':>9} {'best blind':>11}  best blind's events")
    for r in records:
        label = f"{r['env']} {r['settings']}"
        events = ", ".join(f"{k} {v}" for k, v in r["best_blind"]["events"].items() if v)
        print(f"{label:<40} {r['uniform']['return']:>9.2f} {r['best_blind']['return']:>11.2f}"
              f"  {events}")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"machine": machine(), "records": records},
                                       indent=1) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
