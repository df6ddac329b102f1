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
from jaxja_envs.rules import direction_vector

NUM_STATES = 4  # door: open 0, closed 1, locked 2; agent: its direction 0-3


def _needs_agent(cfg: Any) -> bool:
    return cfg.own_cell_channel or cfg.relative_coords


def shared_channels(cfg: Any, image: jax.Array) -> jax.Array:
    """The channels that are the same for every agent: uint8 [..., H, W, 3] -> float32
    [..., H, W, 3 (raw) or 21 (onehot)]."""
    image = jnp.asarray(image)
    if cfg.image_encoding == "raw":
        return image.astype(jnp.float32) / 10.0
    return jnp.concatenate([jax.nn.one_hot(image[..., 0], C.NUM_TYPES, dtype=jnp.float32),
                            jax.nn.one_hot(image[..., 1], C.NUM_COLORS, dtype=jnp.float32),
                            jax.nn.one_hot(image[..., 2], NUM_STATES, dtype=jnp.float32)],
                           axis=-1)


def agent_patches(cfg: Any, grid: tuple[int, int], position: jax.Array | None,
                  direction: jax.Array | None) -> jax.Array | None:
    """The channels that depend on the agent (own cell, relative coordinates) as their 3x3
    patches, the layout `patches3x3` gives: [..., H, W, 9 * k], or None when the config asks
    for none. Made in
    one elementwise pass (no padded copies): the agent's channels at each cell's 9
    neighbours, zero outside the grid."""
    offsets = jnp.array([-1, 0, 1], jnp.int32)
    return _agent_features(cfg, grid, position, direction, jnp.repeat(offsets, 3),
                           jnp.tile(offsets, 3))


def all_agent_patches(cfg: Any, grid: tuple[int, int], positions: jax.Array | None,
                      directions: jax.Array | None) -> jax.Array | None:
    """`agent_patches` of every agent, positions [..., A, 2], directions [..., A] ->
    [..., H, W, 9 * A * k]: offset-major, then agent, then channel (the patches of the
    agent-major concatenation of their channels)."""
    p = agent_patches(cfg, grid, positions, directions)  # [..., A, H, W, 9 * k]
    if p is None:
        return None
    p = jnp.moveaxis(p.reshape(p.shape[:-1] + (9, -1)), -5, -2)  # [..., H, W, 9, A, k]
    return p.reshape(p.shape[:-3] + (-1,))


def _agent_features(cfg: Any, grid: tuple[int, int], position: jax.Array | None,
                    direction: jax.Array | None, off_y: jax.Array,
                    off_x: jax.Array) -> jax.Array | None:
    """The agent's channels read at cell + (off_y, off_x) for each of the O offsets:
    [..., H, W, O * k] (offset-major), zero where the neighbour is outside the grid."""
    if not _needs_agent(cfg):
        return None
    if position is None or direction is None:
        raise ValueError("own_cell_channel and relative_coords need the observation's "
                         "position and direction")
    hgt, wid = grid
    pos = jnp.asarray(position, jnp.int32)
    ax = pos[..., 0][..., None, None, None]  # [..., 1, 1, 1]
    ay = pos[..., 1][..., None, None, None]
    qx = jnp.arange(wid, dtype=jnp.int32)[None, :, None] + off_x  # [1, W, O]
    qy = jnp.arange(hgt, dtype=jnp.int32)[:, None, None] + off_y  # [H, 1, O]
    inside = ((qx >= 0) & (qx < wid) & (qy >= 0) & (qy < hgt)).astype(jnp.float32)
    rx, ry = qx - ax, qy - ay  # [..., H, W, O]
    parts = []
    if cfg.own_cell_channel:
        parts.append(((rx == 0) & (ry == 0)).astype(jnp.float32))
    if cfg.relative_coords:
        d = jnp.asarray(direction, jnp.int32)[..., None, None, None]
        vec = direction_vector(d)
        dx, dy = vec[..., 0], vec[..., 1]
        scale = inside / max(hgt, wid)
        parts.append((rx * dx + ry * dy) * scale)  # ahead
        parts.append((-rx * dy + ry * dx) * scale)  # right: turning right from (dx, dy)
    x = jnp.stack(parts, axis=-1)  # [..., H, W, O, k]
    return x.reshape(x.shape[:-2] + (-1,))


def front_cell(cfg: Any, image: jax.Array, position: jax.Array,
               direction: jax.Array) -> jax.Array:
    """The cell in front of each agent in `shared_channels`' encoding: image uint8 [..., H, W,
    3] (or [B, H, W, 3] shared by the agents of position [B, A, 2] as (x, y) and direction
    [B, A]) -> float32 [..., 3 or 21]; a front outside the grid reads as the nearest cell."""
    image = jnp.asarray(image)
    hgt, wid = image.shape[-3:-1]
    pos, d = jnp.asarray(position, jnp.int32), jnp.asarray(direction, jnp.int32)
    ahead = pos + direction_vector(d)
    fx, fy = jnp.clip(ahead[..., 0], 0, wid - 1), jnp.clip(ahead[..., 1], 0, hgt - 1)
    flat = image.reshape(image.shape[:-3] + (hgt * wid, 3))
    if flat.ndim - 2 == fx.ndim - 1:  # one image for all agents: the agent axis is last
        flat = flat[..., None, :, :]
    flat = jnp.broadcast_to(flat, fx.shape + flat.shape[-2:])
    cell = jnp.take_along_axis(flat, (fy * wid + fx)[..., None, None], axis=-2)[..., 0, :]
    return shared_channels(cfg, cell)


def position_scale(cfg: Any, grid_size: int) -> float:
    """The factor the scalar position is multiplied by."""
    return 0.1 if cfg.position_scale == "ten" else 1.0 / max(grid_size - 1, 1)
