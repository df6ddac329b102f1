import jax
import numpy as np
import pytest

from jaxja.agents.conv import Conv3x3, conv3x3_same, patches3x3
from tests.jaxja.conv_reference import lax_conv3x3_same

# one compiled program per shape instead of op-by-op dispatch: keeps the tests fast
_conv = jax.jit(conv3x3_same)
_reference = jax.jit(lax_conv3x3_same)


@pytest.mark.parametrize(
    "lead,hw,cin,cout",
    [((), (5, 5), 3, 4), ((2,), (6, 9), 2, 7), ((3, 2), (5, 5), 3, 4), ((2,), (1, 1), 3, 2)],
)
def test_patches_equal_lax_conv(lead: tuple, hw: tuple, cin: int, cout: int) -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=lead + hw + (cin,)).astype(np.float32)
    kernel = rng.normal(size=(3, 3, cin, cout)).astype(np.float32)
    bias = rng.normal(size=(cout,)).astype(np.float32)
    ref = _reference(x, kernel, bias)
    out = _conv(x, kernel, bias)
    assert out.shape == lead + hw + (cout,)
    np.testing.assert_allclose(out, ref, atol=1e-5, rtol=1e-5)


def test_against_numpy_loop() -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=(4, 5, 2)).astype(np.float32)
    kernel = rng.normal(size=(3, 3, 2, 3)).astype(np.float32)
    xp = np.pad(x, ((1, 1), (1, 1), (0, 0)))
    ref = np.zeros((4, 5, 3), np.float32)
    for r in range(4):
        for c in range(5):
            ref[r, c] = np.einsum("ijk,ijko->o", xp[r : r + 3, c : c + 3], kernel)
    for conv in (_conv, _reference):
        np.testing.assert_allclose(conv(x, kernel), ref, atol=1e-5)


def test_bad_kernel() -> None:
    x = np.zeros((4, 4, 3), np.float32)
    with pytest.raises(ValueError, match="kernel"):
        conv3x3_same(x, np.zeros((3, 3, 2, 2), np.float32))


def test_the_module_is_the_reference_conv_with_its_params() -> None:
    rng = np.random.default_rng(3)
    x = rng.uniform(size=(2, 3, 6, 6, 3)).astype(np.float32)
    layer = Conv3x3(8)
    # shapes only (eval_shape): compiling the random init would cost seconds
    shapes = jax.eval_shape(layer.init, jax.random.key(4), x)
    assert shapes["params"]["kernel"].shape == (3, 3, 3, 8)
    assert shapes["params"]["bias"].shape == (8,)
    params = jax.tree.map(lambda s: rng.normal(size=s.shape).astype(np.float32), shapes)
    np.testing.assert_allclose(
        jax.jit(layer.apply)(params, x),
        _reference(x, params["params"]["kernel"], params["params"]["bias"]), atol=1e-5,
        rtol=1e-5)


def test_module_init_is_lecun_normal_and_zero_bias() -> None:
    x = np.zeros((1, 6, 6, 4), np.float32)
    params = Conv3x3(256).init(jax.random.key(0), x)["params"]
    np.testing.assert_array_equal(params["bias"], 0.0)
    std = float(np.std(params["kernel"]))
    assert 0.8 / 6.0 < std < 1.2 / 6.0  # lecun: std = 1 / sqrt(fan_in = 3 * 3 * 4)


def test_two_part_call_is_the_conv_of_the_concatenation() -> None:
    # conv(x, patches3x3(more)) == conv(concat(x, more)) with the same kernel and bias
    rng = np.random.default_rng(5)
    x = rng.uniform(size=(2, 5, 7, 4)).astype(np.float32)
    more = rng.uniform(size=(2, 5, 7, 3)).astype(np.float32)
    layer = Conv3x3(6)
    both = np.concatenate([x, more], -1)
    params = jax.tree.map(lambda s: rng.normal(size=s.shape).astype(np.float32),
                          jax.eval_shape(layer.init, jax.random.key(0), both))
    whole = layer.apply(params, both)
    split = layer.apply(params, x, patches3x3(more))
    np.testing.assert_allclose(split, whole, atol=1e-5, rtol=1e-5)
