"""Tiles and grids: MiniGrid-style RGB renderings of cells, images and states (NumPy, on the
host). The bottom of the picture modules: heat maps and animations draw on these."""


import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from jaxja_envs import constants as C

# MiniGrid's palette, indexed by colour code (red, green, blue, purple, yellow, grey).
COLORS = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [112, 39, 195], [255, 255, 0],
                   [100, 100, 100]], dtype=np.uint8)
# Agent k is drawn in AGENT_COLORS[k % 5]: blue, red, purple, green, yellow.
AGENT_COLORS = COLORS[[C.BLUE, C.RED, C.PURPLE, C.GREEN, C.YELLOW]]
GRID_LINE = (100, 100, 100)
LAVA_COLOR = (255, 128, 0)
UNSEEN_COLOR = (40, 40, 40)
HIGHLIGHT_COLOR = (255, 255, 255)
_SUBDIVS = 3  # supersampling factor of a tile (MiniGrid's)


def agent_color(index: int) -> np.ndarray:
    """uint8[3]: the colour agent `index` is drawn in."""
    return AGENT_COLORS[int(index) % len(AGENT_COLORS)]


# ----- tiles --------------------------------------------------------------------------------------
def _rect(x, y, xmin, xmax, ymin, ymax):
    return (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)


def _circle(x, y, cx, cy, r):
    return (x - cx) ** 2 + (y - cy) ** 2 <= r * r


def _line(x, y, x0, y0, x1, y1, r):
    p0, d = np.array([x0, y0]), np.array([x1 - x0, y1 - y0])
    t = np.clip(((x - x0) * d[0] + (y - y0) * d[1]) / (d @ d), 0.0, 1.0)
    return (x - (p0[0] + t * d[0])) ** 2 + (y - (p0[1] + t * d[1])) ** 2 <= r * r


def _triangle(x, y, a, b, c):
    """Points inside triangle abc (barycentric test, as MiniGrid's point_in_triangle)."""
    a, b, c = (np.asarray(p, float) for p in (a, b, c))
    v0, v1 = c - a, b - a
    v2x, v2y = x - a[0], y - a[1]
    dot00, dot01, dot11 = v0 @ v0, v0 @ v1, v1 @ v1
    dot02, dot12 = v0[0] * v2x + v0[1] * v2y, v1[0] * v2x + v1[1] * v2y
    inv = 1.0 / (dot00 * dot11 - dot01 * dot01)
    u = (dot11 * dot02 - dot01 * dot12) * inv
    v = (dot00 * dot12 - dot01 * dot02) * inv
    return (u >= 0) & (v >= 0) & (u + v < 1)


def _describe(code: tuple[int, int, int]) -> str:
    t, c, s = code
    name = C.OBJECT_NAMES[t] if t < C.NUM_TYPES else "?"
    return f"code ({t}, {c}, {s}) [{name}]"


@functools.lru_cache(maxsize=4096)
def render_tile(obj_type: int, color: int, state: int, tile: int = 32) -> np.ndarray:
    """uint8[tile, tile, 3] of one cell code (read-only, cached). Agents: (10, index, dir)."""
    _check_code(obj_type, color, state)
    n = tile * _SUBDIVS
    img = np.zeros((n, n, 3), np.float64)
    y, x = (np.mgrid[0:n, 0:n] + 0.5) / n  # cell-relative coordinates in (0, 1), y down

    def fill(mask, rgb):
        img[mask] = rgb

    if obj_type != C.UNSEEN:  # MiniGrid's 0.031 of a tile, at least one whole pixel
        line = max(0.031, 1.0 / tile)
        fill(_rect(x, y, 0, line, 0, 1), GRID_LINE)
        fill(_rect(x, y, 0, 1, 0, line), GRID_LINE)
    _draw_object(fill, x, y, obj_type, color, state)
    out = img.reshape(tile, _SUBDIVS, tile, _SUBDIVS, 3).mean((1, 3))
    out = np.rint(out).astype(np.uint8)
    out.setflags(write=False)
    return out


def _check_code(obj_type: int, color: int, state: int) -> None:
    code = (obj_type, color, state)
    if obj_type >= C.NUM_TYPES:
        raise ValueError(f"{_describe(code)}: object type must be in 0..{C.NUM_TYPES - 1}")
    colored = obj_type in (C.FLOOR, C.WALL, C.DOOR, C.KEY, C.BALL, C.BOX, C.GOAL)
    if colored and color >= C.NUM_COLORS:
        raise ValueError(f"{_describe(code)}: colour must be in 0..{C.NUM_COLORS - 1} "
                         f"({', '.join(C.COLOR_NAMES)})")
    if obj_type == C.DOOR and state > C.DOOR_LOCKED:
        raise ValueError(f"{_describe(code)}: door state must be 0 open, 1 closed, 2 locked")
    if obj_type == C.AGENT and state > 3:
        raise ValueError(f"{_describe(code)}: agent direction must be in 0..3")


def _draw_object(fill: Callable, x: np.ndarray, y: np.ndarray, obj_type: int, color: int,
                 state: int) -> None:
    """MiniGrid's drawing of one object on cell-relative coordinates (x, y) in (0, 1)."""
    c = COLORS[color].astype(np.float64) if color < C.NUM_COLORS else np.zeros(3)
    black = (0, 0, 0)
    if obj_type == C.UNSEEN:
        fill(_rect(x, y, 0, 1, 0, 1), UNSEEN_COLOR)
    elif obj_type == C.WALL:
        fill(_rect(x, y, 0, 1, 0, 1), c)
    elif obj_type == C.FLOOR:
        fill(_rect(x, y, 0.031, 1, 0.031, 1), c / 2)
    elif obj_type == C.GOAL:
        fill(_rect(x, y, 0, 1, 0, 1), c)
    elif obj_type == C.LAVA:
        fill(_rect(x, y, 0, 1, 0, 1), LAVA_COLOR)
        for i in range(3):
            lo, hi = 0.3 + 0.2 * i, 0.4 + 0.2 * i
            for x0, y0, x1, y1 in ((0.1, lo, 0.3, hi), (0.3, hi, 0.5, lo),
                                   (0.5, lo, 0.7, hi), (0.7, hi, 0.9, lo)):
                fill(_line(x, y, x0, y0, x1, y1, 0.03), black)
    elif obj_type == C.DOOR:
        if state == C.DOOR_OPEN:  # the door swung open: a thin leaf along the right edge
            fill(_rect(x, y, 0.88, 1.00, 0.00, 1.00), c)
            fill(_rect(x, y, 0.92, 0.96, 0.04, 0.96), black)
        elif state == C.DOOR_LOCKED:  # solid, darker panel, key slot
            fill(_rect(x, y, 0.00, 1.00, 0.00, 1.00), c)
            fill(_rect(x, y, 0.06, 0.94, 0.06, 0.94), 0.45 * c)
            fill(_rect(x, y, 0.52, 0.75, 0.50, 0.56), c)
        else:  # closed: frame, panel outline and a round handle
            fill(_rect(x, y, 0.00, 1.00, 0.00, 1.00), c)
            fill(_rect(x, y, 0.04, 0.96, 0.04, 0.96), black)
            fill(_rect(x, y, 0.08, 0.92, 0.08, 0.92), c)
            fill(_rect(x, y, 0.12, 0.88, 0.12, 0.88), black)
            fill(_circle(x, y, 0.75, 0.50, 0.08), c)
    elif obj_type == C.KEY:
        fill(_rect(x, y, 0.50, 0.63, 0.31, 0.88), c)  # shaft
        fill(_rect(x, y, 0.38, 0.50, 0.59, 0.66), c)  # teeth
        fill(_rect(x, y, 0.38, 0.50, 0.81, 0.88), c)
        fill(_circle(x, y, 0.56, 0.28, 0.190), c)  # ring
        fill(_circle(x, y, 0.56, 0.28, 0.064), black)
    elif obj_type == C.BALL:
        fill(_circle(x, y, 0.5, 0.5, 0.31), c)
    elif obj_type == C.BOX:
        fill(_rect(x, y, 0.12, 0.88, 0.12, 0.88), c)
        fill(_rect(x, y, 0.18, 0.82, 0.18, 0.82), black)
        fill(_rect(x, y, 0.16, 0.84, 0.47, 0.53), c)  # lid slit
    elif obj_type == C.AGENT:
        # MiniGrid's triangle points right (+x); direction d turns it by d quarter turns
        # clockwise on screen (y points down): sample the unrotated shape at rotated points.
        theta = -0.5 * np.pi * state
        xr = 0.5 + (x - 0.5) * np.cos(theta) - (y - 0.5) * np.sin(theta)
        yr = 0.5 + (y - 0.5) * np.cos(theta) + (x - 0.5) * np.sin(theta)
        fill(_triangle(xr, yr, (0.12, 0.19), (0.87, 0.50), (0.12, 0.81)), agent_color(color))
    # EMPTY: black with grid lines.


# ----- whole grids --------------------------------------------------------------------------------
def _check_tile(tile: int) -> int:
    if not isinstance(tile, int | np.integer) or isinstance(tile, bool) or tile < 3:
        raise ValueError(f"tile must be an int >= 3 (pixels per cell), got {tile!r}")
    return int(tile)


def render_image(image: Any, tile: int = 32, highlight: Any = None) -> np.ndarray:
    """uint8[H * tile, W * tile, 3] RGB of one grid of codes.

    image: uint8[H, W, 3] MiniGrid codes, row = y, column = x (one agent's `obs.image[a]`;
        for a batch of agents pass `obs.image[0]`: every agent sees the same full grid).
    highlight: optional bool[H, W]; those cells are lightened (MiniGrid's highlight, 30% white).
    """
    tile = _check_tile(tile)
    codes = np.asarray(image)
    if codes.ndim != 3 or codes.shape[-1] != 3:
        hint = " (pass obs.image[0], not the per-agent stack)" if codes.ndim == 4 else ""
        raise ValueError(f"render_image expects codes of shape [H, W, 3], got {codes.shape}"
                         f"{hint}")
    if not np.issubdtype(codes.dtype, np.integer):
        raise ValueError(f"render_image expects integer codes, got dtype {codes.dtype}")
    if codes.size and (codes.min() < 0 or codes.max() > 255):
        raise ValueError("codes must lie in 0..255 (uint8)")
    H, W, _ = codes.shape
    flat = codes.reshape(-1, 3).astype(np.int64)
    keys = (flat[:, 0] << 16) | (flat[:, 1] << 8) | flat[:, 2]
    uniq, inverse = np.unique(keys, return_inverse=True)
    tiles = np.stack([render_tile(int(k >> 16), int((k >> 8) & 255), int(k & 255), tile)
                      for k in uniq]) if uniq.size else np.zeros((1, tile, tile, 3), np.uint8)
    out = tiles[inverse.reshape(H, W)]  # [H, W, tile, tile, 3]
    out = out.transpose(0, 2, 1, 3, 4).reshape(H * tile, W * tile, 3)
    if highlight is not None:
        mask = np.asarray(highlight, bool)
        if mask.shape != (H, W):
            raise ValueError(f"highlight must be bool[{H}, {W}], got shape {mask.shape}")
        big = np.repeat(np.repeat(mask, tile, 0), tile, 1)
        lit = out[big].astype(np.float64)
        out[big] = np.rint(lit + 0.3 * (np.array(HIGHLIGHT_COLOR) - lit)).astype(np.uint8)
    return out


def render_state(env: Any, state: Any, tile: int = 32, highlight: Any = None) -> np.ndarray:
    """uint8 RGB of one (unbatched) state: `render_image(env.get_obs(state).image[0])`."""
    image = np.asarray(env.get_obs(state).image)
    if image.ndim != 4:
        raise ValueError(f"render_state expects one environment's state; its observation "
                         f"image has shape {image.shape} (index a batched state first)")
    return render_image(image[0], tile, highlight)

__all__ = ["AGENT_COLORS", "COLORS", "agent_color", "render_image", "render_state", "render_tile"]
