"""The Meetup learning study (docs/meetup-learning.md): baselines and run summaries.

    # random and image-blind policies on an env (meeting rate, length, return summed over agents)
    python experiments/meetup_study.py baselines --env Meetup --env-arg size=8 --episodes 1024

    # summarise runs of `jaxja train` (mean and std over seeds at the last evaluation points)
    python experiments/meetup_study.py summary /tmp/runs/A /tmp/runs/B --json results.json

The runs themselves are plain `jaxja train` commands, listed in docs/meetup-learning.md.
"""

from __future__ import annotations

import argparse
import collections
import csv
import json
import pathlib

import numpy as np

from jaxja.config.compiler import jit

KEYS = ("eval_meetings", "eval_length", "eval_return", "eval_stoch_meetings",
        "eval_stoch_length", "eval_stoch_return", "train_return", "entropy")


def image_blind_stats(env, key, probs, num_episodes: int):
    """Meeting rate, length, return of a policy drawing actions from `probs` (7 actions) every
    step, whatever it sees: every image-blind stationary policy is of this kind."""
    import jax
    import jax.numpy as jnp

    keys = jax.random.split(key, num_episodes + 1)
    _, state = jax.vmap(env.reset)(keys[1:])
    logits = jnp.log(jnp.asarray(probs, jnp.float32) + 1e-30)

    def step(c, k):
        state, alive, ret, length, meet = c
        ka, ks = jax.random.split(k)
        actions = jax.random.categorical(ka, logits, shape=(num_episodes, env.num_agents))
        _, state, reward, done, info = jax.vmap(env.step)(jax.random.split(ks, num_episodes),
                                                           state, actions.astype(jnp.int32))
        meet = meet + info["events"]["meetings"] * alive
        return (state, alive & ~done, ret + reward.sum(-1) * alive, length + alive, meet), None

    n = num_episodes
    init = (state, jnp.ones((n,), bool), jnp.zeros((n,)), jnp.zeros((n,)), jnp.zeros((n,)))
    (_, _, ret, length, meet), _ = jax.lax.scan(step, init,
                                                jax.random.split(keys[0], env.max_steps))
    return {"meetings": meet.mean(), "length": length.mean(), "return": ret.mean()}


def baselines(args) -> dict:
    import jax

    import jaxja_envs
    from jaxja_envs.overrides import parse_overrides

    env = jaxja_envs.make(args.env, **parse_overrides(args.env_arg))
    out = {"env": args.env, "env_args": args.env_arg, "episodes": args.episodes}
    jitted = jit(image_blind_stats, static_argnums=(0, 3))

    def run(*a):
        return {k: round(float(v), 4) for k, v in jitted(*a).items()}

    out["random"] = run(env, jax.random.PRNGKey(0), tuple([1 / 7] * 7), args.episodes)
    best = None
    for fwd in (0.5, 0.7, 0.8, 0.9, 0.95):  # forward-biased walks: left = right = (1-fwd)/2
        p = ((1 - fwd) / 2, (1 - fwd) / 2, fwd, 0, 0, 0, 0)
        r = run(env, jax.random.PRNGKey(1), p, args.episodes)
        out[f"blind_forward_{fwd}"] = r
        if best is None or r["meetings"] > best[1]["meetings"]:
            best = (fwd, r)
    out["best_image_blind"] = {"forward": best[0], **best[1]}
    return out


def read_run(path: pathlib.Path) -> dict:
    rows = list(csv.DictReader(open(path / "metrics.csv")))
    by = collections.defaultdict(dict)
    for r in rows:
        by[int(r["env_steps"])][int(r["seed"])] = r
    return by


def summarise(path: pathlib.Path, last: int = 3) -> dict:
    """Mean and std over seeds of each key averaged over the `last` evaluation points; steps at
    which the seed-mean greedy meeting rate first reached 0.5; the config's settings."""
    by = read_run(path)
    steps = sorted(by)
    tail = steps[-last:]
    seeds = sorted(by[steps[-1]])
    out = {"run": path.name, "env_steps": steps[-1], "seeds": len(seeds), "last_points": last}
    for k in KEYS:
        if k not in by[steps[-1]][seeds[0]]:
            continue
        per_seed = [np.mean([float(by[s][seed][k]) for s in tail]) for seed in seeds]
        out[k] = {"mean": float(np.mean(per_seed)), "std": float(np.std(per_seed)),
                  "per_seed": [round(float(v), 4) for v in per_seed]}
    curve = [(s, float(np.mean([float(by[s][seed]["eval_meetings"]) for seed in by[s]])))
             for s in steps]
    out["first_step_greedy_meetings_ge_0.5"] = next((s for s, m in curve if m >= 0.5), None)
    out["curve_greedy_meetings"] = curve
    if "eval_stoch_meetings" in by[steps[-1]][seeds[0]]:
        out["curve_stoch_meetings"] = [
            (s, float(np.mean([float(by[s][seed]["eval_stoch_meetings"]) for seed in by[s]])))
            for s in steps]
    sps = [float(r["steps_per_s"]) for s in steps for r in by[s].values()]
    out["steps_per_s_median"] = float(np.median(sps))
    cfg = json.loads((path / "config.json").read_text())
    out["config"] = {k: cfg[k] for k in ("env", "env_overrides", "method", "total_steps",
                                         "num_envs", "rollout_len", "num_minibatches", "lr",
                                         "ent_coef", "gae_lambda")}
    out["config"]["net"] = cfg["net"]
    log = path.parent / f"{path.name}.log"
    if log.exists():
        for line in log.read_text().splitlines():
            if line.startswith("WALL"):
                out["wall_s"] = float(line.split()[1])
    return out


def main() -> None:
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("baselines")
    b.add_argument("--env", default="Meetup")
    b.add_argument("--env-arg", action="append", default=[])
    b.add_argument("--episodes", type=int, default=1024)
    b.add_argument("--json", default=None)
    s = sub.add_parser("summary")
    s.add_argument("runs", nargs="+")
    s.add_argument("--last", type=int, default=3)
    s.add_argument("--json", default=None)
    args = p.parse_args()
    if args.cmd == "baselines":
        out = baselines(args)
    else:
        out = [summarise(pathlib.Path(r), args.last) for r in args.runs]
    text = json.dumps(out, indent=1)
    if args.json:
        pathlib.Path(args.json).write_text(text)
    print(text if args.cmd == "baselines" else "\n".join(
        f"{o['run']}: steps {o['env_steps']} greedy meet {o['eval_meetings']['mean']:.2f}"
        f"+-{o['eval_meetings']['std']:.2f} stoch meet "
        f"{o.get('eval_stoch_meetings', {}).get('mean', float('nan')):.2f} len "
        f"{o['eval_length']['mean']:.0f} train_ret {o['train_return']['mean']:.2f} "
        f"first>=0.5 {o['first_step_greedy_meetings_ge_0.5']} sps {o['steps_per_s_median']:.0f}"
        for o in out))


if __name__ == "__main__":
    main()
