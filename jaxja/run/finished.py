"""Loading a trained run and evaluating it greedily on any registered env (generalisation)."""

from __future__ import annotations

import pathlib
import warnings
from typing import Any, NamedTuple

import jax
import numpy as np

import jaxja_envs
from jaxja.algos.evaluation import make_evaluate
from jaxja.algos.learner import Learner
from jaxja.config import TrainConfig
from jaxja.config.compiler import jit
from jaxja.run import rundir
from jaxja.run.checkpoints import Checkpoints
from jaxja.run.devices import seed_devices, seed_sharding
from jaxja.run.programs import programs


class FinishedRun(NamedTuple):
    """A run directory as read for evaluation, pictures and experts: its settings, its learner
    (built, not compiled) and its checkpoints."""

    out: pathlib.Path
    config: TrainConfig
    num_seeds: int
    seed: int
    rows: list[dict[str, Any]]
    learner: Learner
    checkpoints: Checkpoints
    sharding: Any  # the seed axis over the local devices, as the run trained it


def open_run(run_dir: str | pathlib.Path) -> FinishedRun:
    """Read a run directory's settings and build its learner; nothing is locked or written.
    The learner has no experts: evaluation needs only the checkpoint's parameters."""
    run = rundir.RunDir(run_dir)
    run.prepare(resume=True, overwrite=False)  # a clear error where there is no run
    out, (config, _, seed), rows = run.path, run.config(), run.rows()
    sharding = seed_sharding(seed_devices(len(rows), None, 1), 1)
    return FinishedRun(out, config, len(rows), seed, rows, programs(config, sharding).learner,
                       Checkpoints(out), sharding)


def load_run(run_dir: str | pathlib.Path) -> tuple[FinishedRun, Any]:
    """(the run, its state at the latest good checkpoint); a damaged newer checkpoint is set
    aside with a warning, as a resume does."""
    run = open_run(run_dir)
    if run.checkpoints.latest() is None:
        raise FileNotFoundError(f"{run_dir} has no checkpoint yet")
    keys = jax.vmap(jax.random.PRNGKey)(np.array([row["seed"] for row in run.rows]))
    like = jax.eval_shape(programs(run.config, run.sharding).init, keys)
    state, _ = run.checkpoints.restore_latest_good(like)
    return run, state


def seed_params(run: Any, state: Any, seed_index: int) -> Any:
    params = run.learner.policy_params(state)
    return jax.tree.map(lambda x: x[seed_index], params)


def evaluate_run(run_dir: str | pathlib.Path, env_name: str | None = None, episodes: int = 30,
                 env_overrides: dict[str, Any] | None = None,
                 epsilon: float = 0.0) -> dict[str, Any]:
    """Greedy and stochastic evaluation of every seed of a run on `env_name` (default: the
    run's env), and with `epsilon` > 0 epsilon-greedy evaluation beside them."""
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon={epsilon}: must be in [0, 1] (0: no epsilon-greedy pass)")
    run, state = load_run(run_dir)
    cfg = run.config
    if env_name is None:
        env = cfg.make_env() if not env_overrides else jaxja_envs.make(
            cfg.env, **{**dict(cfg.env_overrides), **env_overrides})
        env_name = cfg.env
    else:
        env = jaxja_envs.make(env_name, **(env_overrides or {}))
    trained = run.learner.env
    if env.num_agents != trained.num_agents:
        raise ValueError(f"{env_name} has {env.num_agents} agents; the run trained "
                         f"{trained.num_agents}")
    if env.extra_dim != trained.extra_dim:
        raise ValueError(f"{env_name}'s observations carry {env.extra_dim} extra inputs; the "
                         f"run's agents take {trained.extra_dim}")
    if cfg.method in ("ippo", "maddpg") and (env.height, env.width) != (
            trained.height, trained.width):
        raise ValueError(f"{cfg.method}'s network is tied to the {trained.height}x"
                         f"{trained.width} grid it trained on; {env_name} is {env.height}x"
                         f"{env.width} (attention agents work on any size)")
    if episodes < 1:
        raise ValueError(f"episodes={episodes}: must be >= 1")
    evaluate = make_evaluate(env, run.learner.agents, episodes, cfg.divergence,
                             cfg.aggregation, cfg.clip_threshold, epsilon=epsilon)
    params = run.learner.policy_params(state)
    keys = jax.vmap(jax.random.PRNGKey)(10_000 + np.arange(run.num_seeds))
    out = jax.device_get(jit(jax.vmap(evaluate))(params, keys))
    per_seed = {k: np.asarray(v).tolist() for k, v in out.items()}
    with warnings.catch_warnings():  # all-NaN metrics (no attention) stay NaN, quietly
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = {k: float(np.nanmean(v)) for k, v in out.items()}
        std = {k: float(np.nanstd(v)) for k, v in out.items()}
    # which checkpoint was read: the run may have gone on since (every seed is at one step)
    env_steps = int(np.asarray(jax.device_get(state.env_steps)).reshape(-1)[0])
    return {"run": str(run_dir), "env": env_name, "episodes": episodes, "env_steps": env_steps,
            "epsilon": epsilon,
            "method": cfg.method, "per_seed": per_seed, "mean": mean, "std": std}
