"""Input encodings of the observation for the networks (options in NetConfig).

The paper's networks read the raw MiniGrid codes scaled by 1/10 and the position scaled by
1/10 (`image_encoding="raw"`, `position_scale="ten"`, no extra channels: the original's
behaviour). The options below make the image easier to relate to the agent itself:

* `image_encoding="onehot"`: one-hot object type (11), colour (6) and state (4: door states
  0-2 and agent directions 0-3) per cell, 21 channels, instead of 3 scaled codes.
* `own_cell_channel=True`: one more channel, 1 on the agent's own cell (every agent sees the
  same image; without it, the agent is told apart from the others only by its colour code).
* `relative_coords=True`: two more channels, the cell's offset from the agent in the agent's
  own frame (ahead, right), divided by the grid size: with attention, the attended value of a
  landmark then carries where it is relative to the agent.
* `position_scale="grid"`: the scalar position divided by (grid size - 1), in [0, 1], instead
  of by 10.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from jaxja_envs import constants as C

IMAGE_ENCODINGS = ("raw", "onehot")
POSITION_SCALES = ("ten", "grid")
NUM_STATES = 4  # door: open 0, closed 1, locked 2; agent: its direction 0-3


def image_channels(cfg: Any) -> int:
    """How many channels `encode_image` returns."""
    n = 3 if cfg.image_encoding == "raw" else C.NUM_TYPES + C.NUM_COLORS + NUM_STATES
    return n + int(cfg.own_cell_channel) + 2 * int(cfg.relative_coords)


def _needs_agent(cfg: Any) -> bool:
    return cfg.own_cell_channel or cfg.relative_coords


def encode_image(cfg: Any, image: jax.Array, position: jax.Array | None = None,
                 direction: jax.Array | None = None) -> jax.Array:
    """uint8 [..., H, W, 3] (+ position int [..., 2] as (x, y), direction int [...]) ->
    float32 [..., H, W, image_channels(cfg)]."""
    image = jnp.asarray(image)
    if cfg.image_encoding == "raw":
        parts = [image.astype(jnp.float32) / 10.0]
    else:
        parts = [jax.nn.one_hot(image[..., 0], C.NUM_TYPES, dtype=jnp.float32),
                 jax.nn.one_hot(image[..., 1], C.NUM_COLORS, dtype=jnp.float32),
                 jax.nn.one_hot(image[..., 2], NUM_STATES, dtype=jnp.float32)]
    if _needs_agent(cfg):
        if position is None or direction is None:
            raise ValueError("own_cell_channel and relative_coords need the observation's "
                             "position and direction")
        hgt, wid = image.shape[-3], image.shape[-2]
        pos = jnp.asarray(position, jnp.int32)
        ax = pos[..., 0][..., None, None]  # [..., 1, 1]
        ay = pos[..., 1][..., None, None]
        xs = jnp.arange(wid, dtype=jnp.int32)[None, :]
        ys = jnp.arange(hgt, dtype=jnp.int32)[:, None]
        rx, ry = xs - ax, ys - ay  # [..., H, W]
        if cfg.own_cell_channel:
            parts.append(((rx == 0) & (ry == 0)).astype(jnp.float32)[..., None])
        if cfg.relative_coords:
            d = jnp.asarray(direction, jnp.int32)[..., None, None]
            dx = jnp.where(d == 0, 1, jnp.where(d == 2, -1, 0))
            dy = jnp.where(d == 1, 1, jnp.where(d == 3, -1, 0))
            ahead = rx * dx + ry * dy
            right = -rx * dy + ry * dx  # turning right from (dx, dy) faces (-dy, dx)
            scale = 1.0 / max(hgt, wid)
            parts.append(jnp.stack([ahead, right], -1).astype(jnp.float32) * scale)
    return jnp.concatenate(parts, axis=-1) if len(parts) > 1 else parts[0]


def position_scale(cfg: Any, grid_size: int) -> float:
    """The factor the scalar position is multiplied by."""
    return 0.1 if cfg.position_scale == "ten" else 1.0 / max(grid_size - 1, 1)
