"""3x3 'same' convolution as 9 shifted copies with zero padding, then one matmul.

XLA:CPU runs a real convolution (and its gradient) about 20-30x slower inside a `lax.scan`
body than at top level, and the training loop is a nested scan; this formulation is fast
everywhere. The tests compare it with `lax.conv_general_dilated` (tests/jaxja/conv_reference.py).
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp


def patches3x3(x: jax.Array) -> jax.Array:
    """[..., H, W, C] -> [..., H, W, 9*C]: the 3x3 neighbourhood of every cell, zero padded.

    Channel order is (row offset, column offset, channel), matching kernel.reshape(9*C, Cout).
    """
    h, w = x.shape[-3], x.shape[-2]
    pad = [(0, 0)] * (x.ndim - 3) + [(1, 1), (1, 1), (0, 0)]
    xp = jnp.pad(x, pad)
    shifted = [xp[..., i : i + h, j : j + w, :] for i in range(3) for j in range(3)]
    return jnp.concatenate(shifted, axis=-1)


def conv3x3_same(x: jax.Array, kernel: jax.Array, bias: jax.Array | None = None) -> jax.Array:
    """Stride-1, zero-padded 3x3 cross-correlation. x [..., H, W, Cin], kernel [3, 3, Cin, Cout]."""
    if kernel.shape[:2] != (3, 3) or kernel.shape[2] != x.shape[-1]:
        raise ValueError(
            f"kernel must be [3, 3, Cin={x.shape[-1]}, Cout], got {tuple(kernel.shape)}"
        )
    cin, cout = kernel.shape[2], kernel.shape[3]
    y = patches3x3(x) @ kernel.reshape(9 * cin, cout).astype(x.dtype)
    if bias is not None:
        y = y + bias.astype(y.dtype)
    return y


class Conv3x3(nn.Module):
    """3x3 'same' conv layer owning its kernel [3, 3, Cin, features] and bias [features].

    Called as `conv(x)`, or as `conv(x, more)` with `more` the 3x3 patches [..., H, W, 9 * k]
    of k more channels: the conv of the concatenation [x, more's channels] (the kernel's first
    channels read x), as a sum of two parts. Under the learner's vmap over agents, x (the
    image every agent sees) is then not batched: its patches are made once for all agents
    and one matmul applies every agent's kernel.
    """

    features: int
    kernel_init: nn.initializers.Initializer = nn.initializers.lecun_normal()
    bias_init: nn.initializers.Initializer = nn.initializers.zeros_init()

    @nn.compact
    def __call__(self, x: jax.Array, more: jax.Array | None = None) -> jax.Array:
        cx = x.shape[-1]
        cin = cx + (0 if more is None else more.shape[-1] // 9)
        kernel = self.param("kernel", self.kernel_init, (3, 3, cin, self.features))
        bias = self.param("bias", self.bias_init, (self.features,))
        if more is None:
            return conv3x3_same(x, kernel, bias)
        y = conv3x3_same(x, kernel[:, :, :cx])
        return y + (more @ kernel[:, :, cx:].reshape(-1, self.features) + bias)
