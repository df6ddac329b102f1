"""Moving observations between the environment's layout and the agents'.

Environments return per-env arrays with the agent axis second ([N, A, ...]); agents are
vmapped over a leading agent axis ([A, ...]) because each has its own parameters.
"""

from typing import Any

import jax

from jaxja_envs import Observation


def agent_major(obs: Observation) -> Observation:
    """[N, A, ...] -> [A, N, ...] for every field."""
    return jax.tree.map(lambda x: x.swapaxes(0, 1), obs)


def add_time(tree: Any) -> Any:
    """[A, N, ...] -> [A, 1, N, ...]: one step of a sequence."""
    return jax.tree.map(lambda x: x[:, None], tree)
