"""What a study measures beyond the runs' own metrics: zero-shot evaluation on the variants,
how much agents attend to the same cells, random baselines and the cost of an update.
Results of evaluations are cached as JSON under DIR/evals, so a resumed study skips them."""

from __future__ import annotations

import json
import pathlib
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import jaxja_envs
from jaxja import bonus
from jaxja.agents_io import agent_major
from jaxja.config import TrainConfig
from jaxja_envs.rollout import rollout


def cached(path: pathlib.Path, compute: Any) -> Any:
    """compute() once; its JSON result is kept at `path`."""
    if path.exists():
        return json.loads(path.read_text())
    result = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    tmp.replace(path)
    return result


def variants(base_env: str) -> tuple[str, ...]:
    """The registered generalisation variants of a base env (e.g. Meetup-Cluttered)."""
    return tuple(n for n in jaxja_envs.registered() if n.startswith(base_env + "-"))


def generalisation(run_path: pathlib.Path, variant: str, episodes: int) -> dict[str, Any]:
    """Greedy evaluation of every seed of a run on `variant`, with the run's own env settings
    (grid size, reward) on top of the variant's."""
    from jaxja.evaluate_run import evaluate_run
    from jaxja.rundir import read_config

    config, _, _ = read_config(run_path)
    try:
        out = evaluate_run(run_path, variant, episodes, dict(config.env_overrides))
    except ValueError as err:  # a variant this run's agents cannot play (say so, go on)
        return {"env": variant, "error": str(err)}
    return {"env": variant, "eval_return": out["per_seed"]["eval_return"]}


def random_return(config: TrainConfig, episodes: int = 64) -> float:
    """Mean greedy-evaluation-style return of uniformly random actions on the run's env."""
    from jaxja.evaluation import random_policy_return

    env = config.make_env()
    return float(jax.jit(lambda k: random_policy_return(env, k, episodes))(
        jax.random.PRNGKey(123)))


def mutual_attention(run_path: pathlib.Path, episodes: int) -> dict[str, list[float]]:
    """Per seed, over greedy episodes: the fraction of steps where every agent's most
    attended cell is the same cell, and the mean pairwise JSD of the agents' maps."""
    from jaxja.evaluate_run import load_run

    run, state = load_run(run_path)
    env, agents = run.learner.env, run.learner.agents
    params = run.learner.policy_params(state)

    def policy(p):
        def act(carry, obs, first, key):
            carry, actions, maps = agents.act_greedy(p, carry, agent_major(obs), first)
            return carry, actions.T, maps.swapaxes(0, 1)  # [N, A, H, W]
        return act

    def measure(p, key):
        _, traj = rollout(env, policy(p), key, env.max_steps, episodes,
                          agents.initial_carry(episodes))
        maps, alive = traj.out, traj.alive  # [T, N, A, H, W], [T, N]
        top = maps.reshape(maps.shape[:3] + (-1,)).argmax(-1)  # [T, N, A]
        shared = (top == top[..., :1]).all(-1)
        jsd = bonus.mean_pairwise_divergence(maps, "jsd")
        steps = jnp.maximum(alive.sum(), 1)
        return (shared * alive).sum() / steps, (jsd * alive).sum() / steps

    keys = jax.vmap(jax.random.PRNGKey)(20_000 + np.arange(run.num_seeds))
    shared, jsd = jax.device_get(jax.jit(jax.vmap(measure))(params, keys))
    return {"shared_top_cell": np.asarray(shared).tolist(), "jsd": np.asarray(jsd).tolist()}


def update_cost(config: TrainConfig, repeats: int) -> dict[str, float]:
    """FLOPs (XLA's estimate) and median wall time of one training update of one seed."""
    from jaxja.learner import make_learner, training_env
    from jaxja.ppo import ppo_optimizer, ppo_update

    learner = make_learner(config)
    env = training_env(learner.env)
    update = jax.jit(lambda s: ppo_update(env, learner.agents, ppo_optimizer(config),
                                          config, s)[0])
    state = jax.jit(learner.init)(jax.random.PRNGKey(0))
    compiled = update.lower(state).compile()
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    jax.block_until_ready(compiled(state))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        state = jax.block_until_ready(compiled(state))
        times.append(time.perf_counter() - t0)
    return {"flops": float(cost.get("flops", float("nan"))),
            "seconds": float(np.median(times)),
            "agent_steps_per_s": config.steps_per_update * learner.env.num_agents
            / float(np.median(times))}
