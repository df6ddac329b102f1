"""Frozen expert agents (the paper's section 5.3, the original's `reinit_checkpoint_dir`), as
data for the learner: which agents are experts and their parameters. Experts act with their
policy and emit attention maps like any agent, but their optimiser (`per_agent`) gives them
zero updates and keeps their state, so they end equal to what was loaded. Loading them from a
finished run is `jaxja.run.expert_runs.load_experts`; no algorithm reads a directory.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax


class Experts(NamedTuple):
    frozen: np.ndarray  # bool[A]: the agent is an expert
    params: Any  # stacked [A, ...]: the experts' rows (novices' rows are never used)
    source: str = "the expert run"  # where they came from, for error messages


def check_fits(experts: Experts, like: Any) -> None:
    """Raise ValueError unless the experts' parameters have the shapes of `like` (the stacked
    [A, ...] parameters the learner initialises)."""
    got = jax.tree.map(lambda x: x.shape, experts.params)
    want = jax.tree.map(lambda x: x.shape, like)
    if got != want:
        raise ValueError(f"experts: {experts.source}'s parameters do not fit this run's agents (a "
                         "grid of another size for ippo, or other observation inputs)")


def put_experts(experts: Experts | None, params: Any) -> Any:
    """`params` [A, ...] with the experts' rows."""
    if experts is None:
        return params
    return keep_frozen(experts.frozen, params, experts.params)


def per_agent(tx: optax.GradientTransformation,
              frozen: np.ndarray | None = None) -> optax.GradientTransformation:
    """`tx` on every agent's row of stacked [A, ...] parameters (agents share nothing, so it
    is vmapped); the rows of `frozen` agents (bool [A]) get zero updates and keep their
    optimiser state."""
    def update(grads: Any, state: Any, params: Any = None) -> tuple[Any, Any]:
        updates, new_state = jax.vmap(tx.update)(grads, state, params)
        if frozen is None:
            return updates, new_state
        zeros = jax.tree.map(jnp.zeros_like, updates)
        return keep_frozen(frozen, updates, zeros), keep_frozen(frozen, new_state, state)

    return optax.GradientTransformation(jax.vmap(tx.init), update)


def keep_frozen(frozen: np.ndarray, new: Any, old: Any) -> Any:
    """`new` [A, ...] with the rows of frozen agents taken from `old` (a tree of the same
    structure; optimiser states included)."""
    def select(n, o):
        if jnp.ndim(n) == 0:  # a shared scalar, such as a step count: never per agent
            return n
        mask = jnp.asarray(frozen).reshape((-1,) + (1,) * (jnp.ndim(n) - 1))
        return jnp.where(mask, jnp.asarray(o, n.dtype), n)

    return jax.tree.map(select, new, old)
