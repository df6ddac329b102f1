"""Every agent's network, vmapped over stacked per-agent parameters: the recurrent
actor-critics of PPO (`Agents`) and MADDPG's feed-forward actors (`FeedForwardAgents`)."""

from __future__ import annotations

from typing import Any, Protocol

import distrax
import jax
import jax.numpy as jnp

from jaxja.agents import AttentionActorCritic, ConvLSTMActorCritic, mean_attention
from jaxja.agents.feedforward import Actor
from jaxja.agents.io import add_time, has_agent_axis
from jaxja.agents.networks import scalar_inputs


def agents_in_axes(obs: Any) -> tuple[Any, Any]:
    """(obs with one image, its vmap in_axes): every agent sees the same image (the
    environment contract, `jaxja_envs.Observation`), so the agents' vmap leaves it unbatched
    and the networks' first layer reads it once for all agents. An image already held once
    (`jaxja.agents.io.shared_image`) is used as it is."""
    if not hasattr(obs, "_replace") or getattr(obs, "image", None) is None:
        return obs, 0
    axes = obs._replace(**{name: 0 for name in obs._fields})._replace(image=None)
    return obs._replace(image=obs.image[0] if has_agent_axis(obs) else obs.image), axes


class AgentsLike(Protocol):
    """What evaluation, pictures and rollouts use of any learner's agents: one step of every
    agent from an agent-major observation [A, N, ...]."""

    num_agents: int
    has_attention: bool

    def initial_carry(self, batch: int) -> Any: ...

    def step(self, params: Any, carry: Any, obs_a: Any, starts: jax.Array) -> tuple:
        """(carry, logits [A, N, n_actions], maps [A, N, H, W] or None)."""

    def act_greedy(self, params: Any, carry: Any, obs_a: Any, starts: jax.Array) -> tuple:
        """(carry, actions int32 [A, N], maps [A, N, H, W] or None)."""


def greedy(logits: jax.Array) -> jax.Array:
    return jnp.argmax(logits, -1).astype(jnp.int32)


class Agents:
    """A agents, each with its own parameters, applied as one batched call: attention
    actor-critics, or (attention=False, independent PPO) conv-LSTM ones."""

    def __init__(self, net_cfg: Any, num_agents: int, attention: bool = True):
        self.model = (AttentionActorCritic if attention else ConvLSTMActorCritic)(net_cfg)
        self.cfg = net_cfg
        self.num_agents = num_agents
        self.has_attention = attention

    def init(self, key: jax.Array, obs_a: Any) -> Any:
        """Stacked parameters from an agent-major observation [A, N, ...]."""
        keys = jax.random.split(key, self.num_agents)
        n = obs_a.direction.shape[1]
        carry = self.initial_carry(n)
        starts = jnp.ones((1, n), bool)
        return jax.vmap(self.model.init, in_axes=(0, 0, 0, None))(
            keys, carry, add_time(obs_a), starts)

    def initial_carry(self, batch: int) -> Any:
        return self.model.initial_carry(self.cfg, batch, num_agents=self.num_agents)

    def apply(self, params: Any, carry: Any, obs_seq: Any, starts: jax.Array):
        """obs_seq fields [A, T, N, ...], starts [T, N] (shared by all agents).
        Returns carry, logits [A, T, N, n_actions], values [A, T, N], maps [A, T, N, H, W]
        (head-mean attention) or None."""
        obs_seq, obs_axes = agents_in_axes(obs_seq)
        carry, (logits, values, att) = jax.vmap(
            self.model.apply, in_axes=(0, 0, obs_axes, None))(params, carry, obs_seq, starts)
        maps = None if att is None else mean_attention(att)
        return carry, logits, values, maps

    def value(self, params: Any, carry: Any, obs_seq: Any, starts: jax.Array) -> jax.Array:
        obs_seq, obs_axes = agents_in_axes(obs_seq)
        return jax.vmap(
            lambda p, c, o, s: self.model.apply(p, c, o, s, method=self.model.value),
            in_axes=(0, 0, obs_axes, None))(params, carry, obs_seq, starts)

    @staticmethod
    def sample(key: jax.Array, logits: jax.Array) -> tuple[jax.Array, jax.Array]:
        dist = distrax.Categorical(logits=logits)
        actions = dist.sample(seed=key)
        return actions, dist.log_prob(actions)

    def step(self, params: Any, carry: Any, obs_a: Any, starts: jax.Array):
        """One step: (carry, logits [A, N, n_actions], maps [A, N, H, W] or None)."""
        carry, logits, _, maps = self.apply(params, carry, add_time(obs_a), starts[None])
        return carry, logits[:, 0], None if maps is None else maps[:, 0]

    def act_greedy(self, params: Any, carry: Any, obs_a: Any, starts: jax.Array):
        """One greedy step: (carry, actions int32[A, N], maps [A, N, H, W] or None)."""
        carry, logits, maps = self.step(params, carry, obs_a, starts)
        return carry, greedy(logits), maps


class FeedForwardAgents:
    """A actors with stacked parameters, applied as one batched call; the evaluation interface."""

    has_attention = False

    def __init__(self, net_cfg: Any, num_agents: int):
        self.cfg = net_cfg.validate()
        self.model = Actor(net_cfg)
        self.num_agents = num_agents

    def init(self, key: jax.Array, image: jax.Array, scalars: jax.Array,
             position: jax.Array | None = None, direction: jax.Array | None = None) -> Any:
        """image [B, H, W, 3], scalars [A, B, F] (position [A, B, 2], direction [A, B]) ->
        parameters stacked over agents."""
        keys = jax.random.split(key, self.num_agents)
        return jax.vmap(self.model.init, in_axes=(0, None, 0, 0, 0))(
            keys, image, scalars, position, direction)

    def logits(self, params: Any, image: jax.Array, scalars: jax.Array,
               position: jax.Array | None = None,
               direction: jax.Array | None = None) -> jax.Array:
        """image [B, H, W, 3] (shared), scalars [A, B, F] (position [A, B, 2], direction
        [A, B]: read for NetConfig's per-agent channels) -> logits [A, B, n_actions]."""
        return jax.vmap(self.model.apply, in_axes=(0, None, 0, 0, 0))(
            params, image, scalars, position, direction)

    def logits_of(self, params: Any, obs_a: Any) -> jax.Array:
        """Agent-major observations [A, N, ...] -> logits [A, N, n_actions]."""
        return self.logits(params, obs_a.image[0], scalar_inputs(obs_a, self.cfg),
                           obs_a.position, obs_a.direction)

    def initial_carry(self, batch: int) -> tuple:
        return ()

    def step(self, params: Any, carry: Any, obs_a: Any, starts: jax.Array):
        """obs_a agent-major [A, N, ...] -> ((), logits [A, N, n_actions], None)."""
        return carry, self.logits_of(params, obs_a), None

    def act_greedy(self, params: Any, carry: Any, obs_a: Any, starts: jax.Array):
        """obs_a agent-major [A, N, ...] -> ((), actions int32[A, N], None)."""
        return carry, greedy(self.logits_of(params, obs_a)), None
