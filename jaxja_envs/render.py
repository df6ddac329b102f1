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

import functools
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxja_envs import constants as C
from jaxja_envs.rollout import rollout as rollout_primitive
from jaxja_envs.types import Observation
from jaxja_envs.wrappers import AutoReset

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

    n = tile * _SUBDIVS
    img = np.zeros((n, n, 3), np.float64)
    y, x = (np.mgrid[0:n, 0:n] + 0.5) / n  # cell-relative coordinates in (0, 1), y down

    def fill(mask, rgb):
        img[mask] = rgb

    c = COLORS[color].astype(np.float64) if color < C.NUM_COLORS else np.zeros(3)
    black = (0, 0, 0)
    if obj_type != C.UNSEEN:  # MiniGrid's 0.031 of a tile, at least one whole pixel
        line = max(0.031, 1.0 / tile)
        fill(_rect(x, y, 0, line, 0, 1), GRID_LINE)
        fill(_rect(x, y, 0, 1, 0, line), GRID_LINE)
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

    out = img.reshape(tile, _SUBDIVS, tile, _SUBDIVS, 3).mean((1, 3))
    out = np.rint(out).astype(np.uint8)
    out.setflags(write=False)
    return out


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


# ----- attention heat maps ------------------------------------------------------------------------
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
    A, H, W = maps.shape
    tile = rgb.shape[0] // H if H else 0
    if tile < 1 or rgb.shape[:2] != (H * tile, W * tile):
        raise ValueError(f"rgb of shape {rgb.shape[:2]} is not a rendering of the {H}x{W} grid "
                         f"of maps {maps.shape}")
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must be in [0, 1], got {alpha}")
    if colors is None:
        colors = [agent_color(a) for a in range(A)]
    if len(colors) < A:
        raise ValueError(f"{A} maps but only {len(colors)} colours")
    norm = _normalise(maps)
    if mutual is None or mutual is False:
        mask = None
    elif mutual is True:
        mask = norm.min(0) >= threshold
    else:
        mask = np.asarray(mutual, bool)
        if mask.shape != (H, W):
            raise ValueError(f"mutual must be True or bool[{H}, {W}], got shape {mask.shape}")

    def up(m):  # cell values -> pixels
        return np.repeat(np.repeat(m, tile, 0), tile, 1)[..., None]

    def tint(color):
        return 0.7 * np.asarray(color, np.float64)[:3] + 0.3 * 255.0

    rgbf = rgb.astype(np.float64)
    base = (1.0 - alpha) * rgbf

    def lit(m, color):  # m: float[H, W] in [0, 1]
        m = up(m)
        return base + alpha * (m * tint(color) + (1.0 - m) * 0.5 * rgbf)
    width = max(1, tile // 10)
    white = (255, 255, 255)
    if not panels:
        out = (1.0 - alpha + 0.5 * alpha) * rgbf + sum(
            alpha * up(norm[a]) * (tint(colors[a]) - 0.5 * rgbf) for a in range(A))
        out = np.clip(np.rint(out), 0, 255).astype(np.uint8)
        if mask is not None:
            _outline(out, mask, tile, white, width)
        return out

    layers = [(lit(norm[a], colors[a]), colors[a]) for a in range(A)]
    if mask is not None:
        layers.append((lit(norm.min(0), (180, 180, 180)), white))
    strip, gap = max(3, tile // 4), max(2, tile // 8)
    Ht, Wt = rgb.shape[:2]
    out = np.full((strip + Ht, len(layers) * Wt + (len(layers) - 1) * gap, 3), 255, np.uint8)
    for i, (layer, color) in enumerate(layers):
        x0 = i * (Wt + gap)
        out[:strip, x0:x0 + Wt] = np.asarray(color, np.uint8)[:3]
        out[strip:, x0:x0 + Wt] = np.clip(np.rint(layer), 0, 255).astype(np.uint8)
        if mask is not None and i == len(layers) - 1:
            _outline(out[strip:, x0:x0 + Wt], mask, tile, white, width)
    return out


# ----- GIFs ---------------------------------------------------------------------------------------
def write_gif(frames: Sequence[Any], path: str | os.PathLike, fps: float = 4,
              overwrite: bool = False, loop: int = 0) -> Path:
    """Write uint8[H, W, 3] RGB frames as an animated GIF (imageio, Pillow); returns the path.

    Refuses to overwrite an existing file unless overwrite=True, and to create directories.
    Note: Pillow merges consecutive identical frames into one longer frame.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"cannot write {path}: directory {path.parent} does not exist")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} already exists; pass overwrite=True (CLI: --overwrite) "
                              "to replace it")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    frames = [np.asarray(f) for f in frames]
    if not frames:
        raise ValueError("write_gif needs at least one frame")
    shape = frames[0].shape
    for i, f in enumerate(frames):
        if f.dtype != np.uint8 or f.ndim != 3 or f.shape[-1] != 3 or f.shape != shape:
            raise ValueError(f"frame {i} is {f.dtype}{list(f.shape)}; every frame must be "
                             f"uint8[H, W, 3] of one shape (frame 0: {list(shape)})")
    import imageio.v3 as iio  # only here: rendering needs NumPy alone

    data = iio.imwrite("<bytes>", np.stack(frames), extension=".gif", is_batch=True,
                       duration=1000.0 / fps, loop=loop)
    with open(path, "wb" if overwrite else "xb") as fh:  # "xb": never clobber a racing writer
        fh.write(data)
    return path


# ----- rollouts -----------------------------------------------------------------------------------
class Rollout(NamedTuple):
    """Host (NumPy) arrays of one auto-reset rollout of `steps` steps.

    obs: Observation with a leading axis of steps + 1: obs[0] from reset, obs[t + 1] after step t
        (on a terminal step, the next episode's first observation).
    final_obs: Observation[steps], the observation each step produced before any auto-reset.
    actions: int32[steps, A]; reward: float32[steps, A]; done: bool[steps].
    """

    obs: Observation
    final_obs: Observation
    actions: np.ndarray
    reward: np.ndarray
    done: np.ndarray


def _has_autoreset(env: Any) -> bool:
    while env is not None:
        if isinstance(env, AutoReset):
            return True
        env = env.__dict__.get("env") if hasattr(env, "__dict__") else None
    return False


def random_policy(env: Any) -> Callable[[jax.Array, Observation], jax.Array]:
    """policy(key, obs) -> int32[A]: uniform random actions."""
    shape, n = (env.num_agents,), env.num_actions
    return lambda key, obs: jax.random.randint(key, shape, 0, n, jnp.int32)


def _build_rollout(env: Any, steps: int, policy: Callable | None):
    stepper = env if _has_autoreset(env) else AutoReset(env)
    act = random_policy(env) if policy is None else policy

    def batched(carry, obs, first, key):  # the primitive's batch of one env
        one = jax.tree.map(lambda x: x[0], obs)
        return carry, jnp.asarray(act(key, one), jnp.int32)[None], ()

    def run(key):
        end, traj = rollout_primitive(stepper, batched, key, steps, 1)
        obs = jax.tree.map(lambda t, e: jnp.concatenate([t, e[None]])[:, 0], traj.obs, end.obs)
        final = jax.tree.map(lambda x: x[:, 0], traj.info["final_obs"])
        return obs, (final, traj.actions[:, 0], traj.reward[:, 0], traj.done[:, 0])

    return jax.jit(run)


_cached_rollout = functools.lru_cache(maxsize=32)(_build_rollout)


def rollout(env: Any, key: Any, steps: int, policy: Callable | None = None) -> Rollout:
    """A jitted rollout (one `lax.scan` over `AutoReset(env).step`) as host arrays.

    env: an environment (wrapped in AutoReset here unless it already is). key: a JAX PRNG key
    or an int seed. policy: `policy(key, obs) -> int32[A]`, traceable; default uniform random.
    The compiled program is cached per (env, steps, policy).
    """
    if not isinstance(steps, int | np.integer) or isinstance(steps, bool) or steps < 0:
        raise ValueError(f"steps must be an int >= 0, got {steps!r}")
    if isinstance(key, int | np.integer):
        key = jax.random.key(int(key))
    try:
        fn = _cached_rollout(env, int(steps), policy)
    except TypeError:  # unhashable env or policy: compile without the cache
        fn = _build_rollout(env, int(steps), policy)
    obs, (final_obs, actions, reward, done) = jax.device_get(fn(key))
    obs, final_obs = (jax.tree.map(np.asarray, o) for o in (obs, final_obs))
    return Rollout(obs, final_obs, np.asarray(actions), np.asarray(reward), np.asarray(done))


def render_rollout(ro: Rollout, tile: int = 32, show_final: bool = True) -> list[np.ndarray]:
    """RGB frames of a rollout. With show_final, a terminal step shows its final observation
    before the next episode's first one (so steps + 1 + number of terminal steps frames)."""
    images, finals = ro.obs.image[:, 0], ro.final_obs.image[:, 0]
    frames = [render_image(images[0], tile)]
    for t in range(len(ro.done)):
        if show_final and ro.done[t]:
            frames.append(render_image(finals[t], tile))
        frames.append(render_image(images[t + 1], tile))
    return frames
