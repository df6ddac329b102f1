import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxja.agents import AttentionActorCritic, ConvLSTMActorCritic, NetConfig, mean_attention

CFG = NetConfig(
    conv_filters=8, num_heads=2, head_dim=4, scalar_fc=3, lstm_size=8, fc_sizes=(8,), num_actions=5
)
NETS = [AttentionActorCritic, ConvLSTMActorCritic]
T, B, SIZE, K = 5, 3, 6, 2  # the shapes most tests share, so compiled programs are reused


def make_obs(seed: int, t: int = T, b: int = B, size: int = SIZE, k: int = K, lead=()) -> dict:
    rng = np.random.default_rng(seed)
    pre = lead + (t, b)
    return {
        "image": jnp.asarray(rng.integers(0, 11, pre + (size, size, 3)), jnp.uint8),
        "direction": jnp.asarray(rng.integers(0, 4, pre), jnp.int32),
        "position": jnp.asarray(rng.integers(0, size, pre + (2,)), jnp.int32),
        "extra": jnp.asarray(rng.normal(size=pre + (k,)), jnp.float32),
    }


def random_carry(seed: int, b: int = B, lead=()) -> tuple:
    rng = np.random.default_rng(seed)
    shape = lead + (b, CFG.lstm_size)
    return tuple(
        tuple(jnp.asarray(rng.normal(size=shape), jnp.float32) for _ in range(2)) for _ in range(2)
    )


# Compiling a model's init costs seconds on CPU, so only a few tests use the real init (cached);
# the others draw random parameters of the right shapes (eval_shape: no compile), with non-zero
# biases so that, e.g., the query at an episode start is not trivially zero.
@functools.cache
def real_params(net: type, size: int, k: int) -> dict:
    carry = net.initial_carry(CFG, 1)
    obs = make_obs(0, 1, 1, size, k)
    return jax.jit(net(CFG).init)(jax.random.key(0), carry, obs, jnp.zeros((1, 1), bool))


@functools.cache
def param_shapes(net: type, size: int, k: int):
    carry = net.initial_carry(CFG, 1)
    obs = make_obs(0, 1, 1, size, k)
    return jax.eval_shape(net(CFG).init, jax.random.key(0), carry, obs, jnp.zeros((1, 1), bool))


def random_params(net: type, size: int = SIZE, k: int = K, seed: int = 0, lead=()) -> dict:
    rng = np.random.default_rng(seed)

    def draw(leaf):
        scale = 1.0 / np.sqrt(np.prod(leaf.shape[:-1])) if len(leaf.shape) > 1 else 0.3
        return jnp.asarray(scale * rng.normal(size=lead + leaf.shape), jnp.float32)

    return jax.tree.map(draw, param_shapes(net, size, k))


@functools.cache
def jitted_apply(net: type):
    return jax.jit(net(CFG).apply)


def assert_tree_close(a, b, atol: float = 1e-5) -> None:
    jax.tree.map(lambda x, y: np.testing.assert_allclose(x, y, atol=atol, rtol=1e-5), a, b)


def max_diff(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max())


@pytest.mark.parametrize("net", NETS)
@pytest.mark.parametrize("size,k", [(6, 0), (12, 10)])
def test_output_shapes(net: type, size: int, k: int) -> None:
    real = net is AttentionActorCritic and k == 0  # one real init: it takes seconds to compile
    params = real_params(net, size, k) if real else random_params(net, size, k)
    for t in (1, 5):
        obs = make_obs(1, t, B, size, k)
        carry = net.initial_carry(CFG, B)
        new_carry, (logits, value, att) = jitted_apply(net)(
            params, carry, obs, jnp.zeros((t, B), bool)
        )
        assert logits.shape == (t, B, CFG.num_actions)
        assert value.shape == (t, B)
        assert jax.tree.map(jnp.shape, new_carry) == jax.tree.map(jnp.shape, carry)
        assert np.isfinite(logits).all() and np.isfinite(value).all()
        if net is ConvLSTMActorCritic:
            assert att is None
            continue
        assert att.shape == (t, B, CFG.num_heads, size, size)
        assert (att >= 0).all()
        np.testing.assert_allclose(att.sum(axis=(-2, -1)), 1.0, atol=1e-5)
        mean = mean_attention(att)
        assert mean.shape == (t, B, size, size)
        np.testing.assert_allclose(mean.sum(axis=(-2, -1)), 1.0, atol=1e-5)


class Obs(NamedTuple):  # the env's observation type: read by attribute, extra may be absent
    image: jax.Array
    direction: jax.Array
    position: jax.Array


def test_obs_as_attributes_and_without_extra() -> None:
    net = AttentionActorCritic
    params, obs = random_params(net, k=0), make_obs(0, k=0)
    carry, starts = random_carry(1), jnp.zeros((T, B), bool)
    ref = jitted_apply(net)(params, carry, obs, starts)
    named = Obs(obs["image"], obs["direction"], obs["position"])
    assert_tree_close(jitted_apply(net)(params, carry, named, starts), ref)


def test_fresh_init_attends_uniformly_at_an_episode_start() -> None:
    # at a start the query is Dense(zeros), i.e. its bias, zero at init: all logits are equal
    params = real_params(AttentionActorCritic, 6, 0)
    obs = make_obs(0, 2, B, 6, 0)
    apply = jitted_apply(AttentionActorCritic)
    _, (_, _, att) = apply(params, random_carry(1), obs, jnp.ones((2, B), bool))
    np.testing.assert_allclose(att, 1.0 / 36, atol=1e-6)
    _, (_, _, att) = apply(params, random_carry(1), obs, jnp.zeros((2, B), bool))
    assert max_diff(att[0], 1.0 / 36) > 1e-4  # not a start: the carry's query


def test_query_comes_from_the_previous_state() -> None:
    net = AttentionActorCritic
    apply, params, obs = jitted_apply(net), random_params(net), make_obs(0)
    no_starts = jnp.zeros((T, B), bool)
    carry = random_carry(1)
    _, (logits, _, att) = apply(params, carry, obs, no_starts)

    # the actor carry passed in drives the query at step 0 ...
    other = (random_carry(2)[0], carry[1])
    _, (_, _, att_other) = apply(params, other, obs, no_starts)
    assert max_diff(att_other[0], att[0]) > 1e-4
    # ... but not after a reset at step 0 (query from zeros); the critic's carry never does
    starts0 = no_starts.at[0].set(True)
    _, (_, _, a1) = apply(params, carry, obs, starts0)
    _, (_, _, a2) = apply(params, other, obs, starts0)
    np.testing.assert_allclose(a1, a2, atol=1e-6)
    _, (_, _, a3) = apply(params, (carry[0], random_carry(3)[1]), obs, no_starts)
    np.testing.assert_allclose(a3, att, atol=1e-6)

    # scalars at step 2 enter the LSTM at step 2: logits at 2 and attention at 3 change, but
    # not the attention at 2 (keys see only the image; the query, the state after step 1)
    moved = dict(obs)
    moved["position"] = obs["position"].at[2].add(1)
    moved["direction"] = (obs["direction"].at[2].add(1)) % 4
    moved["extra"] = obs["extra"].at[2].add(1.0)
    _, (logits_m, _, att_m) = apply(params, carry, moved, no_starts)
    np.testing.assert_allclose(att_m[:3], att[:3], atol=1e-6)
    np.testing.assert_allclose(logits_m[:2], logits[:2], atol=1e-6)
    assert max_diff(logits_m[2], logits[2]) > 1e-5
    assert max_diff(att_m[3], att[3]) > 1e-5

    # the image at step 2 changes the attention at step 2 (through the keys), nothing earlier
    img = dict(obs)
    img["image"] = obs["image"].at[2].set((obs["image"][2] + 1) % 11)
    _, (_, _, att_i) = apply(params, carry, img, no_starts)
    np.testing.assert_allclose(att_i[:2], att[:2], atol=1e-6)
    assert max_diff(att_i[2], att[2]) > 1e-5


@pytest.mark.parametrize("net", NETS)
def test_reset_equals_a_fresh_run(net: type) -> None:
    s = 2
    apply, params, obs = jitted_apply(net), random_params(net), make_obs(0)
    carry = random_carry(1)
    starts = jnp.zeros((T, B), bool).at[s].set(True)
    end, out = apply(params, carry, obs, starts)
    tail = jax.tree.map(lambda x: x[s:], obs)
    fresh_end, fresh = apply(params, net.initial_carry(CFG, B), tail, starts[s:])
    assert_tree_close(jax.tree.map(lambda x: x[s:], out), fresh)
    assert_tree_close(end, fresh_end)
    # without the reset the history matters
    _, no_reset = apply(params, carry, obs, jnp.zeros((T, B), bool))
    assert max_diff(no_reset[0][s:], out[0][s:]) > 1e-5


@pytest.mark.parametrize("net", NETS)
def test_step_by_step_equals_one_unroll(net: type) -> None:
    apply, params, obs = jitted_apply(net), random_params(net), make_obs(0)
    starts = jnp.asarray(np.random.default_rng(4).random((T, B)) < 0.3)
    carry0 = random_carry(1)
    end, out = apply(params, carry0, obs, starts)
    carry, steps = carry0, []
    for i in range(T):
        step_obs = jax.tree.map(lambda x, i=i: x[i : i + 1], obs)
        carry, o = apply(params, carry, step_obs, starts[i : i + 1])
        steps.append(o)
    chained = jax.tree.map(lambda *xs: jnp.concatenate(xs, axis=0), *steps)
    assert_tree_close(out, chained)
    assert_tree_close(end, carry)


@pytest.mark.parametrize("net", NETS)
def test_vmap_over_stacked_agents_and_inside_scan(net: type) -> None:
    n, t = 3, T
    model = net(CFG)
    obs = make_obs(0, t, lead=(n,))
    starts = jnp.zeros((n, t, B), bool).at[:, 1, 0].set(True)
    carry = net.initial_carry(CFG, B, num_agents=n)
    assert carry[0][0].shape == (n, B, CFG.lstm_size)
    carry = random_carry(5, lead=(n,))
    params = random_params(net, lead=(n,))
    end, out = jax.jit(jax.vmap(model.apply))(params, carry, obs, starts)
    assert out[0].shape == (n, t, B, CFG.num_actions)
    for i in range(n):
        mine = jax.tree.map(lambda x, i=i: x[i], (params, carry, obs, starts))
        ref_end, ref_out = jitted_apply(net)(*mine)
        assert_tree_close(jax.tree.map(lambda x, i=i: x[i], out), ref_out)
        assert_tree_close(jax.tree.map(lambda x, i=i: x[i], end), ref_end)

    # acting inside lax.scan, one T=1 step per iteration, equals the unroll
    def body(c, xs):
        return jax.vmap(model.apply)(params, c, *xs)

    per_step = jax.tree.map(lambda x: jnp.moveaxis(x, 1, 0)[:, :, None], (obs, starts))
    scan_end, scan_out = jax.jit(lambda c: jax.lax.scan(body, c, per_step))(carry)
    scan_out = jax.tree.map(lambda x: jnp.moveaxis(x[:, :, 0], 0, 1), scan_out)
    assert_tree_close(scan_out, out)
    assert_tree_close(scan_end, end)


@pytest.mark.parametrize("net", NETS)
def test_the_patches_conv_agrees_with_lax_conv_and_gradients_are_finite(net: type,
                                                                         monkeypatch) -> None:
    from jaxja.agents import conv
    from tests.jaxja.conv_reference import lax_conv3x3_same

    params, obs = random_params(net), make_obs(0)
    carry, starts = random_carry(1), jnp.zeros((T, B), bool).at[1, 1].set(True)
    patches = jitted_apply(net)(params, carry, obs, starts)
    monkeypatch.setattr(conv, "conv3x3_same", lax_conv3x3_same)  # the reference, inside
    reference = jax.jit(net(CFG).apply)
    assert "convolution" in reference.lower(params, carry, obs, starts).as_text()
    assert_tree_close(patches, reference(params, carry, obs, starts))
    monkeypatch.undo()

    def loss(p):
        _, (logits, value, _) = net(CFG).apply(p, carry, obs, starts)
        return jax.nn.log_softmax(logits)[..., 0].sum() + (value**2).sum()

    grads = jax.jit(jax.grad(loss))(params)
    assert all(np.isfinite(g).all() for g in jax.tree.leaves(grads))
    for tower in ("actor", "critic"):
        assert max_diff(grads["params"][tower]["conv"]["kernel"], 0.0) > 0


@pytest.mark.parametrize(
    "field,value",
    [
        ("conv_filters", 0),
        ("basis_depth", 6),
        ("num_actions", 1),
        ("fc_sizes", (8, 0)),
        ("lstm_size", 2.5),
    ],
)
def test_config_validation_names_the_field(field: str, value: object) -> None:
    cfg = dataclasses.replace(CFG, **{field: value})
    with pytest.raises(ValueError, match=field):
        cfg.validate()
    carry = AttentionActorCritic.initial_carry(CFG, 1)
    with pytest.raises(ValueError, match=field):
        AttentionActorCritic(cfg).init(
            jax.random.key(0), carry, make_obs(0, 1, 1), jnp.zeros((1, 1), bool)
        )


def test_bad_image_shape_raises() -> None:
    obs = make_obs(0)
    obs["image"] = obs["image"][0]  # [B, H, W, 3]: the time axis is missing
    with pytest.raises(ValueError, match="T, B, H, W"):
        jax.eval_shape(
            AttentionActorCritic(CFG).init,
            jax.random.key(0),
            random_carry(0),
            obs,
            jnp.zeros((T, B), bool),
        )


def test_defaults_are_the_papers() -> None:
    cfg = NetConfig().validate()
    assert (cfg.conv_filters, cfg.num_heads, cfg.head_dim, cfg.basis_depth) == (64, 4, 16, 8)
    assert (cfg.scalar_fc, cfg.lstm_size, cfg.fc_sizes, cfg.num_actions) == (5, 64, (64, 64), 7)


def test_keys_and_values_are_dense_layers_over_features_and_basis() -> None:
    # one matmul for both, each equal to nn.Dense on concat(features, basis) with its params
    from jaxja.agents.networks import _CellDense, _keys_values
    from jaxja.agents.spatial_basis import spatial_basis

    rng = np.random.default_rng(0)
    feats = jnp.asarray(rng.normal(size=(2, 3, 4, 5, 6)), jnp.float32)
    basis = jnp.asarray(spatial_basis(4, 5, 8))
    params = _CellDense(7).init(jax.random.key(0), 6, 8)
    assert params["params"]["kernel"].shape == (6 + 8, 7)
    concat = jnp.concatenate([feats, jnp.broadcast_to(basis, (2, 3, 4, 5, 8))], axis=-1)
    kernels = [jnp.asarray(rng.normal(size=(14, 7)), jnp.float32) for _ in range(2)]
    biases = [jnp.asarray(rng.normal(size=(7,)), jnp.float32) for _ in range(2)]
    keys, values = _keys_values(feats, basis, (kernels[0], biases[0]), (kernels[1], biases[1]))
    for got, kernel, bias in zip((keys, values), kernels, biases, strict=True):
        np.testing.assert_allclose(got, concat @ kernel + bias, atol=1e-5, rtol=1e-5)


def test_shared_keys_attend_alike_wherever_the_agent_is() -> None:
    # Two agents at different cells, same parameters and state: with shared keys their maps
    # differ only through the query's scalar inputs; with the own-cell channel they differ
    # through the keys even when the query ignores the scalars.
    obs = make_obs(0)
    moved = dict(obs, position=(obs["position"] + 1) % SIZE, direction=(obs["direction"] + 1) % 4)
    no_starts = jnp.zeros((T, B), bool)
    for shared, own in ((True, False), (False, True)):
        cfg = dataclasses.replace(CFG, shared_keys=shared, own_cell_channel=own)
        net = AttentionActorCritic(cfg)
        carry = net.initial_carry(cfg, 1)
        params = jax.eval_shape(net.init, jax.random.key(0), carry, make_obs(0, 1, 1),
                                jnp.zeros((1, 1), bool))
        rng = np.random.default_rng(1)
        params = jax.tree.map(
            lambda x, rng=rng: jnp.asarray(0.3 * rng.normal(size=x.shape), jnp.float32), params)
        kernel = params["params"]["actor"]["core"]["query"]["kernel"]
        blind = kernel.at[2 * cfg.lstm_size:].set(0.0)  # the query ignores the scalars
        params["params"]["actor"]["core"]["query"]["kernel"] = blind
        apply = jax.jit(net.apply)
        state = random_carry(1)
        _, (_, _, a) = apply(params, state, obs, no_starts)
        _, (_, _, b) = apply(params, state, moved, no_starts)
        # step 0: same state, so only the keys can tell the two agents apart
        assert (max_diff(a[0], b[0]) < 1e-6) == shared
        if shared:  # the scalars reach the query when the kernel reads them
            params["params"]["actor"]["core"]["query"]["kernel"] = kernel
            _, (_, _, a) = apply(params, state, obs, no_starts)
            _, (_, _, b) = apply(params, state, moved, no_starts)
            assert max_diff(a[0], b[0]) > 1e-4


def test_shared_keys_refuse_the_agents_own_channels() -> None:
    with pytest.raises(ValueError, match="shared_keys.*own_cell_channel"):
        dataclasses.replace(CFG, shared_keys=True, relative_coords=True).validate()
