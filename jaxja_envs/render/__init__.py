"""Pictures of the worlds: MiniGrid-style RGB renderings, attention heat maps and GIFs.

Everything here runs on the host, outside `jit`, on NumPy arrays (JAX arrays are converted):

    from jaxja_envs import make, render
    env = make("Meetup")
    ro = render.rollout(env, jax.random.key(0), steps=50)          # one jitted scan
    render.write_gif(render.render_rollout(ro, tile=24), "meetup.gif")

Tiles follow MiniGrid's drawings and palette (3x supersampled, grid lines on the top and left
edge of every cell) and are cached per (code, tile size), so a frame costs a gather. Agents are
triangles pointing in their direction, coloured by index: blue, red, purple, green, yellow, then
the cycle again. Only NumPy is needed; imageio is imported when a GIF is written.
"""

from jaxja_envs.render.animation import Rollout, random_policy, render_rollout, rollout, write_gif
from jaxja_envs.render.heatmaps import overlay_heatmaps
from jaxja_envs.render.tiles import (
    AGENT_COLORS,
    COLORS,
    agent_color,
    render_image,
    render_state,
    render_tile,
)

__all__ = ["AGENT_COLORS", "COLORS", "Rollout", "agent_color", "overlay_heatmaps",
           "random_policy", "render_image", "render_rollout", "render_state", "render_tile",
           "rollout", "write_gif"]
