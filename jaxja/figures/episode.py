"""Pictures of where agents attend: an evaluation episode with each agent's attention map drawn
over the grid (the paper's Figure 4), mutually attended cells outlined."""

from __future__ import annotations

import pathlib
from typing import Any

import jax
import numpy as np

from jaxja.agents.io import agent_major
from jaxja.config.compiler import jit
from jaxja.figures.attention import attention_figure
from jaxja_envs.render import overlay_heatmaps, render_image, write_gif
from jaxja_envs.rollout import rollout


def greedy_episode(env: Any, agents: Any, params: Any, key: jax.Array, steps: int | None = None):
    """Images uint8[T, H, W, 3], maps float[T, A, H, W] and alive bool[T] of one greedy
    episode (one env), T = steps or the env's max_steps."""
    steps = steps or env.max_steps

    def policy(carry, obs, first, key):
        carry, actions, maps = agents.act_greedy(params, carry, agent_major(obs), first)
        return carry, actions.T, (obs.image[0, 0], maps[:, 0])

    @jit
    def run(key):
        _, traj = rollout(env, policy, key, steps, 1, agents.initial_carry(1))
        images, maps = traj.out  # [T, H, W, 3], [T, A, H, W] of the one env
        return images, maps, traj.alive[:, 0]

    images, maps, alive = jax.device_get(run(key))
    return np.asarray(images), np.asarray(maps), np.asarray(alive)


def attention_frames(images: np.ndarray, maps: np.ndarray, alive: np.ndarray,
                     tile: int = 24) -> list[np.ndarray]:
    frames = []
    for img, m, a in zip(images, maps, alive, strict=True):
        if not a:
            break
        frames.append(overlay_heatmaps(render_image(img, tile), m, mutual=True))
    return frames


def write_attention(env: Any, agents: Any, params: Any, key: jax.Array, out: pathlib.Path,
                    tile: int = 24, steps: int | None = None, overwrite: bool = False,
                    title: str = "") -> pathlib.Path:
    """A GIF (out ends with .gif) of a greedy episode, or (.png) a figure of a few of its
    steps with one panel per agent (`jaxja.figures.attention`)."""
    if not agents.has_attention:
        raise ValueError("this run's agents have no attention (method ippo or maddpg); "
                         "train with --method attention or ja")
    out = pathlib.Path(out)
    if out.suffix.lower() not in (".gif", ".png"):
        raise ValueError(f"{out}: the picture must end with .gif or .png")
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out} exists; pass overwrite=True (--overwrite) to replace it")
    images, maps, alive = greedy_episode(env, agents, params, key, steps)
    if out.suffix.lower() == ".gif":
        return write_gif(attention_frames(images, maps, alive, tile), out, fps=4,
                         overwrite=overwrite)
    return attention_figure(images, maps, alive, out, title, tile=max(tile // 2, 8))
