"""The reference 3x3 'same' convolution the product's patches formulation is tested against."""

import jax
import jax.numpy as jnp


def lax_conv3x3_same(x: jax.Array, kernel: jax.Array, bias: jax.Array | None = None) -> jax.Array:
    """`lax.conv_general_dilated` with jaxja.agents.conv.conv3x3_same's signature."""
    lead = x.shape[:-3]
    flat = jnp.reshape(x, (-1,) + x.shape[-3:])
    y = jax.lax.conv_general_dilated(flat, jnp.asarray(kernel).astype(flat.dtype),
                                     window_strides=(1, 1), padding="SAME",
                                     dimension_numbers=("NHWC", "HWIO", "NHWC"))
    y = y.reshape(lead + y.shape[1:])
    return y if bias is None else y + jnp.asarray(bias).astype(y.dtype)
