"""Why greedy evaluation fails where the stochastic policy scores (docs/meetup-learning.md).

Trains a short run (the `small` preset on StagHunt 6x6 by default, as tests/jaxja/test_learning.py),
then plays the trained agents greedily and stochastically on the same layouts and counts what the
greedy agents do: turning steps, steps without moving, the longest repeat of one action, loops
(the agent's (position, direction) seen within the last 4 steps again while the env's
objects are unchanged), and the return.

    python experiments/greedy_diagnosis.py --env StagHunt --method ja --steps 65536 --json out.json
"""

from __future__ import annotations

import argparse
import json

import jax
import jax.numpy as jnp
import numpy as np

from jaxja.agents.io import add_time, agent_major
from jaxja.algos.ppo import make_ppo
from jaxja.config import preset
from jaxja.config.compiler import jit
from jaxja_envs import constants as C


def play(learner, params, key, episodes, mode):
    """Trajectories [T, N, A] of actions, positions, directions, rewards, alive, for
    mode "greedy", "stochastic" or "greedy_reset" (greedy with the LSTM state zeroed every
    step: tells a loop through the recurrent state from one through the observation)."""
    env, agents = learner.env, learner.agents
    keys = jax.random.split(key, episodes + 1)
    obs, state = jax.vmap(env.reset)(keys[1:])
    carry = agents.initial_carry(episodes)

    def step(c, k):
        state, obs, carry, alive, starts = c
        ka, ke = jax.random.split(k)
        obs_a = agent_major(obs)
        st = jnp.ones_like(starts) if mode == "greedy_reset" else starts
        carry, logits, _, _ = agents.apply(params, carry, add_time(obs_a), st[None])
        logits = logits[:, 0]
        if mode == "stochastic":
            actions = jax.random.categorical(ka, logits, -1).astype(jnp.int32)
        else:
            actions = jnp.argmax(logits, -1).astype(jnp.int32)
        probs = jax.nn.softmax(logits, -1).max(-1)  # [A, N] the argmax's probability
        obs2, state, reward, done, _ = jax.vmap(env.step)(jax.random.split(ke, episodes),
                                                         state, actions.T)
        ended = jnp.broadcast_to((done & alive)[:, None], reward.shape)
        rec = dict(action=actions.T, pos=obs.position, dir=obs.direction, reward=reward,
                   alive=jnp.broadcast_to(alive[:, None], reward.shape), top_prob=probs.T,
                   ended=ended)
        return (state, obs2, carry, alive & ~done, jnp.zeros_like(starts)), rec

    init = (state, obs, carry, jnp.ones((episodes,), bool), jnp.ones((episodes,), bool))
    _, rec = jax.lax.scan(step, init, jax.random.split(keys[0], env.max_steps))
    return jax.tree.map(np.asarray, rec)


def stats(rec) -> dict:
    alive = rec["alive"].astype(bool)  # [T, N, A]
    a = rec["action"]
    n = max(alive.sum(), 1)
    turning = np.isin(a, (C.LEFT, C.RIGHT))
    noop = np.isin(a, (C.PICKUP, C.DROP, C.TOGGLE, C.DONE))
    moved = np.zeros_like(alive)
    moved[:-1] = (rec["pos"][1:] != rec["pos"][:-1]).any(-1)
    # loops: the same (pos, dir) as 2 or 4 steps before (turning back and forth, spinning)
    pose = rec["pos"][..., 0] * 1000 + rec["pos"][..., 1] * 10 + rec["dir"]
    loop = np.zeros_like(alive)
    loop[4:] = (pose[4:] == pose[:-4]) & (pose[4:] == pose[2:-2])
    run = np.zeros(a.shape[1:], int)
    best = np.zeros(a.shape[1:], int)
    for t in range(1, a.shape[0]):
        same = (a[t] == a[t - 1]) & alive[t]
        run = np.where(same, run + 1, 0)
        best = np.maximum(best, run)
    ret = (rec["reward"] * alive).sum(0).sum(-1)  # per episode, summed over agents
    terminated = rec["ended"][:-1, :, 0].any(0)  # ended before the time limit (Meetup: met)
    return {"return": float(ret.mean()), "ended_early_frac": float(terminated.mean()),
            "length": float(alive[:, :, 0].sum(0).mean()),
            "turn_frac": float((turning & alive).sum() / n),
            "forward_frac": float(((a == C.FORWARD) & alive).sum() / n),
            "noop_frac": float((noop & alive).sum() / n),
            "no_move_frac": float((~moved & alive).sum() / n),
            "in_loop_frac": float((loop & alive).sum() / n),
            "longest_same_action_mean": float(best.mean() + 1),
            "top_prob_mean": float((rec["top_prob"] * alive).sum() / n)}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--env", default="StagHunt")
    p.add_argument("--method", default="ja")
    p.add_argument("--steps", type=int, default=65_536)
    p.add_argument("--episodes", type=int, default=64)
    p.add_argument("--json", default=None)
    p.add_argument("--run", default=None, help="diagnose a trained run directory instead")
    args = p.parse_args()
    if args.run:
        from jaxja.run.finished import load_run, seed_params

        run, state = load_run(args.run)
        out = {"run": args.run, "env": run.config.env}
        for seed in range(run.num_seeds):
            params = seed_params(run, state, seed)
            for mode in ("greedy", "greedy_reset", "stochastic"):
                out[f"seed{seed}_{mode}"] = stats(play(run.learner, params,
                                                       jax.random.PRNGKey(3), args.episodes,
                                                       mode))
                print(seed, mode, out[f"seed{seed}_{mode}"], flush=True)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(out, f, indent=1)
        return
    cfg = preset("small", env=args.env, method=args.method, total_steps=args.steps,
                 num_envs=32, rollout_len=32, num_minibatches=2, eval_every=16_384, lr=1e-3)
    learner = make_ppo(cfg)
    state = jit(learner.init)(jax.random.PRNGKey(0))
    chunk = jit(learner.chunk)
    curve = []
    for _ in range(cfg.num_chunks):
        state, m = chunk(state)
        curve.append({k: round(float(m[k]), 3) for k in ("env_steps", "train_return",
                      "eval_return", "eval_stoch_return", "entropy")})
        print(curve[-1], flush=True)
    out = {"env": args.env, "method": args.method, "steps": args.steps, "curve": curve}
    for mode in ("greedy", "greedy_reset", "stochastic"):
        out[mode] = stats(play(learner, state.params, jax.random.PRNGKey(3), args.episodes, mode))
        print(mode, out[mode], flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
