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


def shared_image(obs: Observation) -> Observation:
    """Env-major [N, A, ...] -> agent-major with the image once: image [N, H, W, 3] (every
    agent sees the same image, the environment contract), the other fields [A, N, ...]."""
    return agent_major(obs._replace(image=None))._replace(image=obs.image[:, 0])


def has_agent_axis(obs: Observation) -> bool:
    """Whether an agent-major observation's image has its agent axis (else it is held once:
    `shared_image`)."""
    return obs.image.ndim == obs.direction.ndim + 3


def add_time(tree: Any) -> Any:
    """[A, N, ...] -> [A, 1, N, ...]: one step of a sequence."""
    return jax.tree.map(lambda x: x[:, None], tree)
