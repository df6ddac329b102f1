"""The unpatched forms of the networks' inputs, the references that the tests compare the
product's fused forms (jaxja.agents.inputs.agent_patches, Conv3x3's two-part call) against."""

from typing import Any

import jax
import jax.numpy as jnp

from jaxja.agents import inputs
from jaxja.agents.inputs import NUM_STATES, shared_channels
from jaxja_envs import constants as C


def image_channels(cfg: Any) -> int:
    """How many channels `encode_image` returns."""
    n = 3 if cfg.image_encoding == "raw" else C.NUM_TYPES + C.NUM_COLORS + NUM_STATES
    return n + int(cfg.own_cell_channel) + 2 * int(cfg.relative_coords)


def encode_image(cfg: Any, image: jax.Array, position: jax.Array | None = None,
                 direction: jax.Array | None = None) -> jax.Array:
    """uint8 [..., H, W, 3] (+ position int [..., 2] as (x, y), direction int [...]) ->
    float32 [..., H, W, image_channels(cfg)]: `shared_channels` then `agent_channels`."""
    shared = shared_channels(cfg, image)
    own = agent_channels(cfg, image.shape[-3:-1], position, direction)
    return shared if own is None else jnp.concatenate(
        [shared, jnp.broadcast_to(own, shared.shape[:-1] + own.shape[-1:])], axis=-1)


def agent_channels(cfg: Any, grid: tuple[int, int], position: jax.Array | None,
                   direction: jax.Array | None) -> jax.Array | None:
    """The channels that depend on the agent (own cell, relative coordinates) for a grid
    (H, W): float32 [..., H, W, k], or None when the config asks for none."""
    zero = jnp.zeros((1,), jnp.int32)  # one offset: the cell itself
    return inputs._agent_features(cfg, grid, position, direction, zero, zero)
