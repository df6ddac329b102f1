"""The network input options (jaxja/agents/inputs.py) against NumPy references."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxja_envs
from jaxja.agents import AttentionActorCritic, ConvLSTMActorCritic, NetConfig
from jaxja.agents.networks import scalar_inputs
from tests.jaxja.inputs_reference import agent_channels, encode_image, image_channels

TINY = NetConfig(conv_filters=4, num_heads=1, head_dim=4, basis_depth=4, scalar_fc=2,
                 lstm_size=8, fc_sizes=(8,))
ALL = dataclasses.replace(TINY, image_encoding="onehot", own_cell_channel=True,
                          relative_coords=True, position_scale="grid")


def _obs(seed=0, size=7):
    env = jaxja_envs.make("Meetup", size=size)
    obs, _ = env.reset(jax.random.key(seed))
    return env, obs


def test_raw_is_the_original_codes_over_ten():
    _, obs = _obs()
    x = encode_image(TINY, obs.image)
    np.testing.assert_allclose(np.asarray(x), np.asarray(obs.image, np.float32) / 10.0)
    assert image_channels(TINY) == 3


def test_onehot_own_cell_and_relative_coords_match_numpy():
    _, obs = _obs(3)
    img = np.asarray(obs.image)  # [A, H, W, 3]
    pos, dirs = np.asarray(obs.position), np.asarray(obs.direction)
    x = np.asarray(encode_image(ALL, obs.image, obs.position, obs.direction))
    A, H, W, _ = img.shape
    assert x.shape == (A, H, W, 21 + 1 + 2) and image_channels(ALL) == 24
    vec = {0: (1, 0), 1: (0, 1), 2: (-1, 0), 3: (0, -1)}
    for a in range(A):
        for y in range(H):
            for xx in range(W):
                ref = np.zeros(24, np.float32)
                t, c, s = img[a, y, xx]
                ref[t] = ref[11 + c] = ref[17 + s] = 1.0
                ref[21] = float((xx, y) == tuple(pos[a]))
                dx, dy = vec[int(dirs[a])]
                rx, ry = xx - pos[a, 0], y - pos[a, 1]
                ref[22] = (rx * dx + ry * dy) / max(H, W)  # ahead
                ref[23] = (rx * -dy + ry * dx) / max(H, W)  # to the right
                np.testing.assert_allclose(x[a, y, xx], ref, atol=1e-6)


def test_right_is_where_a_right_turn_then_forward_goes():
    # facing up (3): turning right faces +x, so the cell at x + 1 is 1/size to the right
    image = jnp.zeros((5, 5, 3), jnp.uint8)
    x = encode_image(ALL, image, jnp.array([2, 2]), jnp.array(3))
    assert float(x[2, 3, 23]) == pytest.approx(1 / 5) and float(x[2, 3, 22]) == 0
    assert float(x[1, 2, 22]) == pytest.approx(1 / 5)  # y - 1 is ahead when facing up


def test_position_scale_grid():
    _, obs = _obs(size=9)
    tb = jax.tree.map(lambda v: v[None], obs)
    s10 = np.asarray(scalar_inputs(tb, TINY))
    sg = np.asarray(scalar_inputs(tb, ALL))
    np.testing.assert_allclose(s10[..., :2], np.asarray(obs.position)[None] / 10.0)
    np.testing.assert_allclose(sg[..., :2], np.asarray(obs.position)[None] / 8.0)
    np.testing.assert_allclose(sg[..., 2:], s10[..., 2:])


@pytest.mark.parametrize("encoding", ["raw", "onehot"])
def test_front_cell_is_the_cell_ahead_in_the_images_encoding(encoding):
    cfg = dataclasses.replace(TINY, image_encoding=encoding, front_cell=True)
    env = jaxja_envs.make("ColorGather", size=7)
    obs, _ = jax.vmap(env.reset)(jax.random.split(jax.random.key(3), 16))  # [N, A, ...]
    img, pos, d = (np.asarray(x) for x in (obs.image, obs.position, obs.direction))
    step = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]])[d]  # (dx, dy) per direction
    fx, fy = (pos + step)[..., 0], (pos + step)[..., 1]
    n, a = np.meshgrid(np.arange(16), np.arange(3), indexing="ij")
    codes = img[n, a, fy, fx]  # [N, A, 3]: the cell ahead (walls surround, so inside)
    if encoding == "raw":
        want = codes / 10.0
    else:
        want = np.concatenate([np.eye(11)[codes[..., 0]], np.eye(6)[codes[..., 1]],
                               np.eye(4)[codes[..., 2]]], -1)
    got = np.asarray(scalar_inputs(obs, cfg))
    np.testing.assert_allclose(got[..., -want.shape[-1]:], want)
    np.testing.assert_allclose(got[..., :-want.shape[-1]], np.asarray(scalar_inputs(obs, TINY)))
    assert (codes[..., 0] == 6).any()  # some agent faces a coin: the test sees objects
    shared = obs._replace(image=obs.image[:, 0])  # one image for all agents (MADDPG's replay)
    np.testing.assert_allclose(np.asarray(scalar_inputs(shared, cfg)), got)


@pytest.mark.parametrize("cls", [AttentionActorCritic, ConvLSTMActorCritic])
def test_networks_run_with_every_option(cls):
    _, obs = _obs()
    tb = jax.tree.map(lambda v: v[None], obs)  # [T=1, B=A, ...]
    model = cls(dataclasses.replace(ALL, front_cell=True))
    carry = cls.initial_carry(ALL, 3)
    params = model.init(jax.random.key(0), carry, tb, jnp.ones((1, 3), bool))
    _, (logits, value, _) = model.apply(params, carry, tb, jnp.ones((1, 3), bool))
    assert logits.shape == (1, 3, 7) and np.isfinite(np.asarray(logits)).all()


@pytest.mark.parametrize("field, value", [("image_encoding", "bits"), ("position_scale", 10),
                                          ("own_cell_channel", 1), ("relative_coords", "yes"),
                                          ("front_cell", 1)])
def test_bad_options_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(TINY, **{field: value}).validate()


def test_small_preset_on_meetup_and_elsewhere_paper_unchanged():
    from jaxja.config import SMALL_NET, TASK_SMALL_NET, describe, preset

    cfg = preset("small", env="Meetup")
    assert dict(cfg.env_overrides) == {"size": 8, "distance_reward": "current_target"}
    assert cfg.net.image_encoding == "onehot" and cfg.net.relative_coords
    assert "size=8*" in describe(cfg) and "distance_reward=current_target*" in describe(cfg)
    for task in ("StagHunt", "ColorGather"):
        cfg = preset("small", env=task)
        assert dict(cfg.env_overrides) == {"size": 8} and cfg.net == TASK_SMALL_NET
    assert TASK_SMALL_NET.front_cell and TASK_SMALL_NET.scalar_fc == 16
    assert preset("small", env="TaskList-Experts").net == preset("small", env="TaskList").net
    other = preset("small", env="Empty")
    assert dict(other.env_overrides) == {"size": 6} and other.net == SMALL_NET
    assert preset("paper").net == NetConfig() and NetConfig().image_encoding == "raw"


def test_cli_net_flag_is_checked_before_compiling(tmp_path, capsys):
    from jaxja.cli.commands import main

    rc = main(["train", "--out", str(tmp_path / "r"), "--image-encoding", "bits"])
    assert rc == 2 and "image_encoding" in capsys.readouterr().err


def test_maddpg_takes_every_input_option():
    from jaxja.config import preset

    cfg = preset("small", env="Meetup", method="maddpg")
    assert cfg.net == preset("small", env="Meetup").net and cfg.net.relative_coords
    cfg.validate()


def test_feedforward_torso_reads_onehot():
    from jaxja.agents.feedforward import Actor

    _, obs = _obs()
    cfg = dataclasses.replace(TINY, image_encoding="onehot")
    scal = scalar_inputs(obs)  # [A, F]
    params = Actor(cfg).init(jax.random.key(0), obs.image[0], scal[0])
    assert params["params"]["torso"]["conv"]["kernel"].shape[-2] in (21, 9 * 21)


def test_feedforward_actor_reads_the_agent_channels():
    # the actor's conv on the shared image plus the agent's own channels equals the conv of
    # encode_image's concatenation, with the same parameters
    from jaxja.agents.conv import conv3x3_same
    from jaxja.agents.feedforward import Actor

    _, obs = _obs(4)
    scal = scalar_inputs(obs, ALL)  # [A, F]
    actor = Actor(ALL)
    params = actor.init(jax.random.key(0), obs.image[0], scal[0], obs.position[0],
                        obs.direction[0])
    conv = params["params"]["torso"]["conv"]
    assert conv["kernel"].shape[-2] == image_channels(ALL)
    _, inter = actor.apply(params, obs.image[0], scal[0], obs.position[0], obs.direction[0],
                           capture_intermediates=True)
    got = inter["intermediates"]["torso"]["conv"]["__call__"][0]
    x = encode_image(ALL, obs.image[0], obs.position[0], obs.direction[0])
    np.testing.assert_allclose(got, conv3x3_same(x, conv["kernel"], conv["bias"]), atol=1e-5)


def test_central_critic_reads_every_agents_channels():
    # the critic's conv equals the conv of the shared channels concatenated with every
    # agent's own channels (agent-major), with the same parameters: it sees all observations
    from jaxja.agents.conv import conv3x3_same
    from jaxja.agents.feedforward import CentralCritic
    from jaxja.agents.inputs import shared_channels

    _, obs = _obs(5)
    A = obs.position.shape[0]
    scal = scalar_inputs(obs, ALL)  # [A, F]
    actions = jax.nn.one_hot(jnp.arange(A), ALL.num_actions)
    critic = CentralCritic(ALL)
    params = critic.init(jax.random.key(0), obs.image[0], scal, actions, obs.position,
                         obs.direction)
    conv = params["params"]["torso"]["conv"]
    assert conv["kernel"].shape[-2] == 21 + A * 3  # own cell, ahead, right per agent
    _, inter = critic.apply(params, obs.image[0], scal, actions, obs.position, obs.direction,
                            capture_intermediates=True)
    got = inter["intermediates"]["torso"]["conv"]["__call__"][0]
    grid = obs.image.shape[1:3]
    own = [agent_channels(ALL, grid, obs.position[a], obs.direction[a]) for a in range(A)]
    x = jnp.concatenate([shared_channels(ALL, obs.image[0])] + own, axis=-1)
    np.testing.assert_allclose(got, conv3x3_same(x, conv["kernel"], conv["bias"]), atol=1e-5)
    # and a critic on raw codes with no per-agent channels (the paper's input) ignores them
    raw = CentralCritic(TINY)
    p_raw = raw.init(jax.random.key(0), obs.image[0], scalar_inputs(obs, TINY), actions,
                     obs.position, obs.direction)
    assert p_raw["params"]["torso"]["conv"]["kernel"].shape[-2] == 3
