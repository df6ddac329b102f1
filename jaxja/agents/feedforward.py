"""Feed-forward networks of ONE agent for MADDPG: the IPPO torso without its LSTM.

Torso (as `_ConvLSTMTower`): 3x3 conv (patches formulation, fast inside scans on XLA:CPU),
ReLU, flatten, Dense(num_heads * head_dim) + ReLU, concatenated with Dense(scalar_fc) of the
scalar inputs; then the fc_sizes layers (ReLU) and a linear output. Inputs have any leading
batch dims: `image` uint8 [..., H, W, 3] (raw MiniGrid codes, scaled by 1/10 as elsewhere),
`scalars` float32 [..., F] from `scalar_inputs`.

* `Actor`: logits [..., num_actions] from the shared image and the agent's own scalars (and,
  for NetConfig's per-agent channels, its position and direction).
* `CentralCritic`: Q [...] from the shared image, every agent's scalars [..., A, F] and every
  agent's action vector [..., A, num_actions] (one-hot or relaxed); with NetConfig's per-agent
  channels, every agent's channels too (MADDPG's critic reads all the agents' observations).
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

from jaxja.agents.conv import Conv3x3
from jaxja.agents.inputs import agent_patches, all_agent_patches, shared_channels
from jaxja.agents.networks import _HIDDEN_INIT, _POLICY_INIT, _VALUE_INIT, _Head
from jaxja.config.net import NetConfig


class _ImageTorso(nn.Module):
    """conv 3x3, ReLU, flatten, Dense + ReLU: [..., H, W, 3] -> [..., num_heads * head_dim].

    `own`: the 3x3 patches of more input channels (one agent's, or every agent's, per-agent
    channels of NetConfig), added to the shared image's."""

    cfg: NetConfig

    @nn.compact
    def __call__(self, image: jax.Array, own: jax.Array | None = None) -> jax.Array:
        cfg = self.cfg
        # raw codes / 10 (default) or one-hot cells (NetConfig.image_encoding)
        x = shared_channels(cfg, image)
        lead = x.shape[:-3]
        feats = nn.relu(Conv3x3(cfg.conv_filters, name="conv")(x, own))
        feats = feats.reshape(lead + (-1,))
        return nn.relu(nn.Dense(cfg.attention_dim, kernel_init=_HIDDEN_INIT, name="embed")(feats))


class Actor(nn.Module):
    cfg: NetConfig

    @nn.compact
    def __call__(self, image: jax.Array, scalars: jax.Array, position: jax.Array | None = None,
                 direction: jax.Array | None = None) -> jax.Array:
        cfg = self.cfg
        own = None if position is None else agent_patches(cfg, image.shape[-3:-1], position,
                                                          direction)
        emb = _ImageTorso(cfg, name="torso")(image, own)
        s = nn.Dense(cfg.scalar_fc, name="scalar_fc")(scalars)
        return _Head(cfg, cfg.num_actions, _POLICY_INIT, name="head")(
            jnp.concatenate([emb, s], axis=-1))


class CentralCritic(nn.Module):
    """The scalars of all A agents go through one Dense(A * scalar_fc); the actions enter the
    fc layers directly, next to the image and scalar embeddings. With every agent's position
    [..., A, 2] and direction [..., A], the conv reads every agent's per-agent channels beside
    the shared image (without them, the critic could relate an agent to the landmarks only
    through the flattened image)."""

    cfg: NetConfig

    @nn.compact
    def __call__(self, image: jax.Array, scalars: jax.Array, actions: jax.Array,
                 positions: jax.Array | None = None,
                 directions: jax.Array | None = None) -> jax.Array:
        """Q [...]: every agent's actions [..., A, n] in, one value out (one critic per agent:
        its parameters say whose)."""
        cfg = self.cfg
        lead = scalars.shape[:-2]
        num_agents = scalars.shape[-2]
        own = None if positions is None else all_agent_patches(cfg, image.shape[-3:-1],
                                                               positions, directions)
        emb = _ImageTorso(cfg, name="torso")(image, own)
        s = nn.Dense(num_agents * cfg.scalar_fc, name="scalar_fc")(
            scalars.reshape(lead + (-1,)))
        actions = actions.astype(jnp.float32)
        x = jnp.concatenate([emb, s, actions.reshape(lead + (-1,))], axis=-1)
        return _Head(cfg, 1, _VALUE_INIT, name="head")(x)[..., 0]
