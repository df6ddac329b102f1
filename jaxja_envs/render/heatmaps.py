"""Per-agent heat maps (attention weights over cells) drawn over a rendering."""

from collections.abc import Sequence
from typing import Any

import numpy as np

from jaxja_envs.render.tiles import agent_color


def _normalise(maps: np.ndarray) -> np.ndarray:
    """Each map clipped at 0 and divided by its maximum (an all-zero map stays zero)."""
    maps = np.clip(maps, 0.0, None)
    peak = maps.max(axis=(-2, -1), keepdims=True)
    return np.where(peak > 0, maps / np.where(peak > 0, peak, 1.0), 0.0)


def _outline(img: np.ndarray, mask: np.ndarray, tile: int, rgb, width: int) -> None:
    for y, x in zip(*np.nonzero(mask), strict=True):
        y0, x0 = y * tile, x * tile
        img[y0:y0 + width, x0:x0 + tile] = rgb
        img[y0 + tile - width:y0 + tile, x0:x0 + tile] = rgb
        img[y0:y0 + tile, x0:x0 + width] = rgb
        img[y0:y0 + tile, x0 + tile - width:x0 + tile] = rgb


def overlay_heatmaps(rgb: Any, maps: Any, colors: Sequence[Any] | None = None,
                     alpha: float = 0.6, mutual: Any = None, threshold: float = 0.5,
                     panels: bool = True) -> np.ndarray:
    """Per-agent heat maps (e.g. attention weights over cells) over a rendering.

    rgb: uint8[H * tile, W * tile, 3] from `render_image`. maps: float[A, H, W], one map per
    agent, each clipped at 0 and divided by its own maximum. A cell with normalised weight m is
    drawn as `(1 - alpha) * rgb + alpha * (m * tint + (1 - m) * rgb / 2)`, the tint a light
    version of the agent's colour (`colors[a]`, default the agent colours): unattended cells are
    dimmed (to 70% at alpha 0.6), attended cells lit in the agent's colour.

    panels=True (default): one panel per agent side by side, each under a strip of the agent's
    colour, separated by white gaps; result uint8[strip + H * tile, P * W * tile + (P - 1) * gap,
    3] with strip = max(3, tile // 4), gap = max(2, tile // 8) and P = A (+ 1 with `mutual`).
    panels=False: one image of shape rgb.shape with the agents' tints added together.

    mutual: None (nothing), True (cells where the elementwise minimum of the normalised maps is at
    least `threshold`) or a bool[H, W] mask: the mutually attended cells. With panels, an extra
    panel (white strip) shows the elementwise minimum in light grey and outlines those cells in
    white; without panels, they are outlined on the single image.
    """
    rgb, maps, tile = _check_overlay(rgb, maps, alpha)
    A = maps.shape[0]
    if colors is None:
        colors = [agent_color(a) for a in range(A)]
    if len(colors) < A:
        raise ValueError(f"{A} maps but only {len(colors)} colours")
    norm = _normalise(maps)
    mask = _mutual_mask(norm, mutual, threshold)
    rgbf = rgb.astype(np.float64)
    width, white = max(1, tile // 10), (255, 255, 255)
    if not panels:
        out = (1.0 - alpha + 0.5 * alpha) * rgbf + sum(
            alpha * _up(norm[a], tile) * (_tint(colors[a]) - 0.5 * rgbf) for a in range(A))
        out = np.clip(np.rint(out), 0, 255).astype(np.uint8)
        if mask is not None:
            _outline(out, mask, tile, white, width)
        return out

    def lit(m, color):  # m: float[H, W] in [0, 1]
        m = _up(m, tile)
        return (1.0 - alpha) * rgbf + alpha * (m * _tint(color) + (1.0 - m) * 0.5 * rgbf)

    layers = [(lit(norm[a], colors[a]), colors[a]) for a in range(A)]
    if mask is not None:
        layers.append((lit(norm.min(0), (180, 180, 180)), white))
    out = _side_by_side(layers, tile)
    if mask is not None:
        strip, x0 = max(3, tile // 4), (len(layers) - 1) * (rgb.shape[1] + max(2, tile // 8))
        _outline(out[strip:, x0:x0 + rgb.shape[1]], mask, tile, white, width)
    return out


def _check_overlay(rgb: Any, maps: Any, alpha: float) -> tuple[np.ndarray, np.ndarray, int]:
    """(rgb, maps float[A, H, W], tile) of valid inputs, else a ValueError saying what is
    wrong."""
    rgb = np.asarray(rgb)
    maps = np.asarray(maps, np.float64)
    if rgb.ndim != 3 or rgb.shape[-1] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be a uint8[H * tile, W * tile, 3] rendering, got "
                         f"{rgb.dtype}{list(rgb.shape)}")
    if maps.ndim == 2:
        maps = maps[None]
    if maps.ndim != 3:
        raise ValueError(f"maps must be float[A, H, W], got shape {maps.shape}")
    if not np.all(np.isfinite(maps)):
        raise ValueError("maps must be finite")
    _, H, W = maps.shape
    tile = rgb.shape[0] // H if H else 0
    if tile < 1 or rgb.shape[:2] != (H * tile, W * tile):
        raise ValueError(f"rgb of shape {rgb.shape[:2]} is not a rendering of the {H}x{W} grid "
                         f"of maps {maps.shape}")
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must be in [0, 1], got {alpha}")
    return rgb, maps, tile


def _mutual_mask(norm: np.ndarray, mutual: Any, threshold: float) -> np.ndarray | None:
    if mutual is None or mutual is False:
        return None
    if mutual is True:
        return norm.min(0) >= threshold
    mask = np.asarray(mutual, bool)
    if mask.shape != norm.shape[1:]:
        raise ValueError(f"mutual must be True or bool[{norm.shape[1]}, {norm.shape[2]}], got "
                         f"shape {mask.shape}")
    return mask


def _up(m: np.ndarray, tile: int) -> np.ndarray:  # cell values -> pixels
    return np.repeat(np.repeat(m, tile, 0), tile, 1)[..., None]


def _tint(color: Any) -> np.ndarray:
    return 0.7 * np.asarray(color, np.float64)[:3] + 0.3 * 255.0


def _side_by_side(layers: list[tuple[np.ndarray, Any]], tile: int) -> np.ndarray:
    """Panels in a row, each under a strip of its colour, white gaps between them."""
    strip, gap = max(3, tile // 4), max(2, tile // 8)
    Ht, Wt = layers[0][0].shape[:2]
    out = np.full((strip + Ht, len(layers) * Wt + (len(layers) - 1) * gap, 3), 255, np.uint8)
    for i, (layer, color) in enumerate(layers):
        x0 = i * (Wt + gap)
        out[:strip, x0:x0 + Wt] = np.asarray(color, np.uint8)[:3]
        out[strip:, x0:x0 + Wt] = np.clip(np.rint(layer), 0, 255).astype(np.uint8)
    return out
