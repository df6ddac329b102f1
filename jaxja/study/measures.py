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
from jaxja.agents import bonus
from jaxja.agents.io import agent_major
from jaxja.config import TrainConfig
from jaxja.config.compiler import jit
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
    from jaxja.run.finished import evaluate_run
    from jaxja.run.rundir import RunDir

    config, _, _ = RunDir(run_path).config()
    try:
        out = evaluate_run(run_path, variant, episodes, dict(config.env_overrides))
    except ValueError as err:  # a variant this run's agents cannot play (say so, go on)
        return {"env": variant, "error": str(err)}
    return {"env": variant, "eval_return": out["per_seed"]["eval_return"]}


def random_return(config: TrainConfig, episodes: int = 64) -> float:
    """Mean greedy-evaluation-style return of uniformly random actions on the run's env."""
    from jaxja.algos.evaluation import random_return as env_random_return

    return env_random_return(config.make_env(), seed=123, num_episodes=episodes)


def mutual_attention(run_path: pathlib.Path, episodes: int) -> dict[str, list[float]]:
    """Per seed, over greedy episodes: the fraction of steps where every agent's most
    attended cell is the same cell, and the mean pairwise JSD of the agents' maps."""
    from jaxja.run.finished import load_run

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
    shared, jsd = jax.device_get(jit(jax.vmap(measure))(params, keys))
    return {"shared_top_cell": np.asarray(shared).tolist(), "jsd": np.asarray(jsd).tolist()}


def update_costs(configs: dict[str, TrainConfig], repeats: int) -> dict[str, dict[str, float]]:
    """FLOPs (XLA's estimate) and median wall time of one training update of one seed, for
    each config; the updates are timed in turn (one of each per round), so that a change of
    the machine's load hits every config alike."""
    from jaxja.algos.methods import make_learner

    programs, states, flops, agents = {}, {}, {}, {}
    times: dict[str, list[float]] = {name: [] for name in configs}
    for name, config in configs.items():
        learner = make_learner(config)
        update = jit(lambda s, lr=learner: lr.update(s)[0])
        states[name] = jit(learner.init)(jax.random.PRNGKey(0))
        programs[name] = update.lower(states[name]).compile()
        cost = programs[name].cost_analysis()
        flops[name] = float((cost[0] if isinstance(cost, list) else cost).get("flops", np.nan))
        agents[name] = learner.env.num_agents
        states[name] = jax.block_until_ready(programs[name](states[name]))  # warm-up
    for _ in range(repeats):
        for name in configs:
            t0 = time.perf_counter()
            states[name] = jax.block_until_ready(programs[name](states[name]))
            times[name].append(time.perf_counter() - t0)
    return {name: {"flops": flops[name], "seconds": float(np.median(times[name])),
                   "agent_steps_per_s": config.steps_per_update * agents[name]
                   / float(np.median(times[name]))}
            for name, config in configs.items()}
