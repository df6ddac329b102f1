"""A readable picture of where agents attend, as the paper's Figure 4: a few steps of one greedy
episode (rows); the scene, then one panel per agent (its colour in the title) with its
attention weights over the cells; cells every agent attends to are outlined."""

from __future__ import annotations

import pathlib
from typing import Any

import matplotlib.cm
import matplotlib.colors as mcolors
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from jaxja_envs.render import agent_color, render_image

TOP = 3  # a cell is mutually attended when it is among every agent's TOP most attended


def pick_steps(alive: np.ndarray, count: int = 4) -> np.ndarray:
    """`count` steps spread over the episode's first 40 live steps (history a reader can
    follow), fewer when the episode is shorter."""
    live = int(alive.sum())
    return np.unique(np.linspace(0, max(min(live, 40) - 1, 0), count).round().astype(int))


def mutual_cells(maps: np.ndarray, top: int = TOP) -> np.ndarray:
    """bool[H, W]: cells among the `top` most attended of every agent (maps [A, H, W])."""
    flat = maps.reshape(maps.shape[0], -1)
    ranks = np.argsort(-flat, axis=1)[:, :top]
    hit = np.zeros_like(flat, bool)
    np.put_along_axis(hit, ranks, True, axis=1)
    return hit.all(0).reshape(maps.shape[1:])


def _cmap(agent: int) -> mcolors.Colormap:
    rgb = agent_color(agent) / 255.0
    return mcolors.LinearSegmentedColormap.from_list(f"agent{agent}", [(1, 1, 1, 0), (*rgb, 1)])


def _outline(ax: Any, mask: np.ndarray) -> None:
    for y, x in zip(*np.nonzero(mask), strict=True):
        ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, fill=False, ec="black", lw=2.5))
        ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, fill=False, ec="white", lw=1.2))


def attention_figure(images: np.ndarray, maps: np.ndarray, alive: np.ndarray,
                     out: pathlib.Path, title: str = "", tile: int = 16,
                     count: int = 4) -> pathlib.Path:
    """images uint8[T, H, W, 3] (cell codes), maps float[T, A, H, W], alive bool[T] -> PNG."""
    steps = pick_steps(alive, count)
    num_agents, height, width = maps.shape[1:]
    # One scale for every panel, so strengths compare; white is the uniform weight or less.
    uniform = 1.0 / (height * width)
    vmax = max(float(maps[steps].max()), 2 * uniform)
    fig = Figure(figsize=(2.3 * (num_agents + 1) + 0.6, 2.3 * len(steps)))
    axes = fig.subplots(len(steps), num_agents + 1, squeeze=False)
    extent = (-0.5, width - 0.5, height - 0.5, -0.5)
    for row, t in zip(axes, steps, strict=True):
        scene = render_image(images[t], tile)
        row[0].imshow(scene, extent=extent)
        row[0].set_ylabel(f"step {t}", fontsize=11)
        mutual = mutual_cells(maps[t])
        for a in range(num_agents):
            ax = row[a + 1]
            ax.imshow(maps[t, a], cmap=_cmap(a), vmin=uniform, vmax=vmax, extent=extent)
            ax.imshow(scene, extent=extent, alpha=0.3)  # the objects stay visible
            _outline(ax, mutual)
            if t == steps[0]:
                ax.set_title(f"agent {a}", color=agent_color(a) / 255.0, fontsize=12,
                             fontweight="bold")
        if t == steps[0]:
            row[0].set_title("scene", fontsize=12)
    for ax in axes.flat:
        ax.set_xticks([])
        ax.set_yticks([])
    strength = matplotlib.cm.ScalarMappable(mcolors.Normalize(uniform, vmax), "Greys")
    fig.colorbar(strength, ax=axes, shrink=0.6, label="attention weight, head mean (white: "
                 f"uniform 1/{height * width} or less; each agent in its colour)")
    fig.suptitle((title + "\n" if title else "") + f"outlined: among every agent's top {TOP} "
                 "cells", fontsize=10)
    out = pathlib.Path(out)
    fig.savefig(out, dpi=72)
    return out
