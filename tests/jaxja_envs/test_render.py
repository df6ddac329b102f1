"""The renderer, heat-map overlay, GIF writer and the `python -m jaxja_envs` CLI."""

import imageio.v3 as iio
import jax
import numpy as np
import pytest

from jaxja_envs import constants as C
from jaxja_envs import make, render
from jaxja_envs.cli import main

TILE = 12


def _grid(h=5, w=6):
    g = np.tile(np.array(C.EMPTY_CELL), (h, w, 1))
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = C.WALL_CELL
    return g


def _cell(img, x, y, tile=TILE):
    return img[y * tile:(y + 1) * tile, x * tile:(x + 1) * tile]


def test_render_shape_and_dtype():
    out = render.render_image(_grid(), tile=TILE)
    assert out.shape == (5 * TILE, 6 * TILE, 3) and out.dtype == np.uint8


def test_every_code_of_the_envs_renders():
    codes = [(t, c, s) for t in range(C.NUM_TYPES) for c in range(C.NUM_COLORS) for s in range(3)
             if not (t == C.AGENT and s > 3)]
    img = np.array(codes, np.uint8).reshape(1, -1, 3)
    out = render.render_image(img, tile=8)
    assert out.shape == (8, 8 * len(codes), 3)


def test_agent_tile_differs_by_direction_and_by_index():
    rotations = [render.render_tile(C.AGENT, 0, d, TILE) for d in range(4)]
    for i in range(4):
        for j in range(i + 1, 4):
            assert not np.array_equal(rotations[i], rotations[j])
    # the triangle points right for direction 0: more paint in the right half than the left
    painted = rotations[0].any(-1)[2:-2, 2:-2]
    half = painted.shape[1] // 2
    assert painted[:, :half].sum() > painted[:, half:].sum()  # the wide base sits on the left
    colours = {tuple(render.render_tile(C.AGENT, k, 0, TILE)[TILE // 2, TILE // 3]) for k in
               range(5)}
    assert len(colours) == 5
    blue = render.render_tile(C.AGENT, 0, 0, TILE)[TILE // 2, TILE // 3]
    assert tuple(blue) == (0, 0, 255)
    assert np.array_equal(render.render_tile(C.AGENT, 5, 1, TILE),
                          render.render_tile(C.AGENT, 0, 1, TILE))  # the colours cycle


def test_wall_tile_is_the_wall_colour_inside():
    out = render.render_image(_grid(), tile=TILE)
    wall = _cell(out, 0, 0)
    assert (wall == np.array([100, 100, 100], np.uint8)).all()
    empty = _cell(out, 2, 2)
    assert (empty[2:, 2:] == 0).all() and (empty[0, :] == 100).all()  # black with grid lines


def test_door_states_and_objects_differ():
    tiles = [render.render_tile(C.DOOR, C.RED, s, TILE) for s in range(3)]
    assert len({t.tobytes() for t in tiles}) == 3
    assert tuple(render.render_tile(C.GOAL, C.GREEN, 0, TILE)[6, 6]) == (0, 255, 0)
    assert tuple(render.render_tile(C.LAVA, 0, 0, TILE)[2, 6]) == (255, 128, 0)
    assert tuple(render.render_tile(C.BALL, C.PURPLE, 0, TILE)[6, 6]) == (112, 39, 195)


def test_bad_codes_are_rejected():
    with pytest.raises(ValueError, match="object type"):
        render.render_image(np.full((2, 2, 3), 11, np.uint8))
    with pytest.raises(ValueError, match=r"\[H, W, 3\]"):
        render.render_image(np.zeros((3, 2, 2, 3), np.uint8))


def test_highlight_lightens_cells():
    g = _grid()
    mask = np.zeros(g.shape[:2], bool)
    mask[2, 2] = True
    plain = render.render_image(g, TILE).astype(int)
    lit = render.render_image(g, TILE, highlight=mask).astype(int)
    assert (lit - plain).sum() > 0 and (lit - plain)[_cell_slice(3, 2)].sum() == 0


def _cell_slice(x, y, tile=TILE):
    return slice(y * tile, (y + 1) * tile), slice(x * tile, (x + 1) * tile)


def test_render_state_of_an_env():
    env = make("Meetup", size=8)
    obs, state = env.reset(jax.random.key(0))
    out = render.render_state(env, state, tile=8)
    assert out.shape == (64, 64, 3)
    np.testing.assert_array_equal(out, render.render_image(np.asarray(obs.image[0]), 8))


def test_overlay_shape_and_a_peaked_map_brightens_its_cell_most():
    g = _grid()
    rgb = render.render_image(g, TILE)
    H, W = g.shape[:2]
    maps = np.zeros((2, H, W))
    maps[0, 2, 3] = 5.0
    maps[1] = 1.0
    out = render.overlay_heatmaps(rgb, maps)
    strip, gap = max(3, TILE // 4), max(2, TILE // 8)
    assert out.shape == (strip + H * TILE, 2 * W * TILE + gap, 3) and out.dtype == np.uint8
    panel0 = out[strip:, :W * TILE].astype(float)
    zero = render.overlay_heatmaps(rgb, np.zeros_like(maps))[strip:, :W * TILE].astype(float)
    gain = (panel0 - zero).reshape(H, TILE, W, TILE, 3).sum((1, 3, 4))
    assert np.unravel_index(gain.argmax(), gain.shape) == (2, 3)
    assert (np.delete(gain.ravel(), 2 * W + 3) == 0).all()
    assert panel0[_cell_slice(3, 2)].mean() > rgb[_cell_slice(3, 2)].mean()  # brighter than rgb
    with_mutual = render.overlay_heatmaps(rgb, maps, mutual=True)
    assert with_mutual.shape == (strip + H * TILE, 3 * W * TILE + 2 * gap, 3)
    single = render.overlay_heatmaps(rgb, maps, panels=False, mutual=np.eye(H, W, dtype=bool))
    assert single.shape == rgb.shape
    with pytest.raises(ValueError, match="not a rendering"):
        render.overlay_heatmaps(rgb, np.zeros((2, H + 1, W)))


def test_write_gif_reads_back_and_refuses_to_overwrite(tmp_path):
    frames = [np.full((16, 20, 3), 40 * i, np.uint8) for i in range(4)]
    path = tmp_path / "a.gif"
    assert render.write_gif(frames, path, fps=5) == path
    back = iio.imread(path, index=None)
    assert back.shape[0] == 4 and back.shape[1:3] == (16, 20)
    with pytest.raises(FileExistsError, match="overwrite"):
        render.write_gif(frames, path)
    render.write_gif(frames[:2], path, overwrite=True)
    assert iio.imread(path, index=None).shape[0] == 2
    with pytest.raises(FileNotFoundError, match="does not exist"):
        render.write_gif(frames, tmp_path / "missing" / "a.gif")
    with pytest.raises(ValueError, match="uint8"):
        render.write_gif([frames[0].astype(float)], tmp_path / "b.gif")


def test_rollout_host_arrays_and_frames():
    env = make("Meetup", size=6, num_landmarks=1, max_steps=4)
    ro = render.rollout(env, jax.random.key(1), 9)
    A, H, W = env.num_agents, env.height, env.width
    assert isinstance(ro.obs.image, np.ndarray)
    assert ro.obs.image.shape == (10, A, H, W, 3) and ro.final_obs.image.shape == (9, A, H, W, 3)
    assert ro.actions.shape == (9, A) and ro.reward.shape == (9, A) and ro.done.shape == (9,)
    assert ro.done.sum() >= 2  # max_steps=4: time-outs at steps 4 and 8 at the latest
    frames = render.render_rollout(ro, tile=4)
    assert len(frames) == 10 + ro.done.sum()
    again = render.rollout(env, jax.random.key(1), 9)
    np.testing.assert_array_equal(ro.obs.image, again.obs.image)


def test_cli_render_writes_a_gif(tmp_path, capsys):
    out = tmp_path / "m.gif"
    rc = main(["render", "--env", "Meetup", "--steps", "5", "--seed", "0", "--out", str(out),
               "--tile", "6", "--set", "size=6"])
    assert rc == 0 and out.is_file()
    assert iio.imread(out, index=None).shape[1:3] == (36, 36)
    assert "wrote" in capsys.readouterr().out
    rc = main(["render", "--env", "Meetup", "--steps", "5", "--out", str(out)])
    assert rc == 2 and "--overwrite" in capsys.readouterr().err


def test_cli_list_prints_the_names(capsys):
    assert main(["list"]) == 0
    text = capsys.readouterr().out
    assert "Meetup" in text and "num_landmarks=3" in text and "MultiGrid-StagHunt-v0" in text


def test_cli_unknown_env_exits_2_with_a_close_match(tmp_path, capsys):
    rc = main(["render", "--env", "Meetp", "--out", str(tmp_path / "x.gif")])
    err = capsys.readouterr().err
    assert rc == 2 and "Meetup" in err and "Traceback" not in err
    assert not (tmp_path / "x.gif").exists()
    rc = main(["render", "--env", "Meetup", "--set", "size=2", "--out", str(tmp_path / "x.gif")])
    assert rc == 2 and "size" in capsys.readouterr().err
