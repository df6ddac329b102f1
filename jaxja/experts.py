"""Frozen expert agents (the paper's section 5.3, the original's `reinit_checkpoint_dir`).

`TrainConfig.experts` names a finished run. Its final checkpoint gives the parameters of the
agents at `TrainConfig.expert_positions(A)`: the expert run's agents at the same positions,
or its single agent in every expert position when it trained alone. Experts act with their
policy and emit attention maps like any agent, but their parameters and optimiser state are
put back after every update, so they end bitwise equal to what was loaded.
"""

from __future__ import annotations

import pathlib
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxja.config import TrainConfig


class Experts(NamedTuple):
    frozen: np.ndarray  # bool[A]: the agent is an expert
    params: Any  # stacked [A, ...]: the experts' rows (novices' rows are never used)


def load_experts(config: TrainConfig, num_agents: int, like: Any) -> Experts | None:
    """The experts of `config` (None without), checked against `like`, the stacked [A, ...]
    parameters the learner would initialise."""
    if not config.experts:
        return None
    from jaxja.evaluate_run import load_run

    run_dir = pathlib.Path(config.experts)
    expert_run, state = load_run(run_dir)
    expert_cfg = expert_run.config
    _check_compatible(config, expert_cfg, expert_run.num_seeds, run_dir)
    if expert_run.checkpoints.latest() != expert_cfg.num_chunks:
        raise ValueError(f"experts: {run_dir} has not finished (checkpoint "
                         f"{expert_run.checkpoints.latest()} of {expert_cfg.num_chunks}); "
                         "finish it with jaxja train --resume --out " + str(run_dir))
    params = jax.tree.map(lambda x: np.asarray(x[config.expert_seed]),
                          expert_run.learner.policy_params(state))
    positions = config.expert_positions(num_agents)
    trained = expert_run.learner.env.num_agents
    if trained not in (1, num_agents):
        raise ValueError(f"experts: {run_dir} trained {trained} agents; an expert run needs "
                         f"1 agent (fills any position) or {num_agents} (same positions)")
    source = [0 if trained == 1 else i for i in range(num_agents)]
    frozen = np.isin(np.arange(num_agents), positions)
    rows = [source[i] if frozen[i] else source[positions[0]] for i in range(num_agents)]
    stacked = jax.tree.map(lambda x: x[np.asarray(rows)], params)
    _check_shapes(stacked, like, run_dir)
    return Experts(frozen=frozen, params=stacked)


def _check_compatible(config: TrainConfig, expert: TrainConfig, seeds: int,
                      run_dir: pathlib.Path) -> None:
    family = lambda m: "ippo" if m == "ippo" else "attention"  # noqa: E731
    if expert.method == "maddpg" or family(expert.method) != family(config.method):
        raise ValueError(f"experts: {run_dir} trained method {expert.method!r}, whose agents "
                         f"cannot act in a {config.method!r} run; ippo experts go with ippo, "
                         "attention or ja experts with attention or ja")
    if expert.net != config.net:
        diff = [k for k in type(config.net).__dataclass_fields__
                if getattr(expert.net, k) != getattr(config.net, k)]
        raise ValueError(f"experts: {run_dir}'s network differs from this run's in {diff}; "
                         "train the novices with the expert's network settings")
    if not 0 <= config.expert_seed < seeds:
        raise ValueError(f"expert_seed={config.expert_seed}: {run_dir} has seeds "
                         f"0..{seeds - 1}")


def _check_shapes(params: Any, like: Any, run_dir: pathlib.Path) -> None:
    got = jax.tree.map(lambda x: x.shape, params)
    want = jax.tree.map(lambda x: x.shape, like)
    if got != want:
        raise ValueError(f"experts: {run_dir}'s parameters do not fit this run's agents (a "
                         "grid of another size for ippo, or other observation inputs)")


def put_experts(experts: Experts | None, params: Any) -> Any:
    """`params` [A, ...] with the experts' rows."""
    if experts is None:
        return params
    return keep_frozen(experts.frozen, params, experts.params)


def keep_frozen(frozen: np.ndarray, new: Any, old: Any) -> Any:
    """`new` [A, ...] with the rows of frozen agents taken from `old` (a tree of the same
    structure; optimiser states included)."""
    def select(n, o):
        if jnp.ndim(n) == 0:  # a shared scalar, such as a step count: never per agent
            return n
        mask = jnp.asarray(frozen).reshape((-1,) + (1,) * (jnp.ndim(n) - 1))
        return jnp.where(mask, jnp.asarray(o, n.dtype), n)

    return jax.tree.map(select, new, old)
