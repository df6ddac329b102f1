"""Orthogonal initialisation without LAPACK.

`jax.nn.initializers.orthogonal` takes Q from `jnp.linalg.qr`, which XLA:CPU runs as a LAPACK
custom call. jaxlib 0.10's batched LAPACK kernels (QR under vmap: our seeds and agents) split
the batch over XLA's intra-op thread pool and wait for it; on 2 cores, when the pool's other
thread is held by a computation waiting for this one's output (the next dispatched program:
evaluation or a training chunk after `init`), nothing runs the split work and the process
hangs with every thread idle (seen in the suite, test_maddpg's learning test). This
initialiser computes the same Q (up to float rounding) with Gram-Schmidt in plain jnp ops.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax


def _orthonormal_columns(a: jax.Array) -> jax.Array:
    """Q of a tall matrix's QR with R's diagonal positive: Gram-Schmidt, each column
    orthogonalised twice against the earlier ones (float32 accuracy)."""
    rows, cols = a.shape

    def add_column(j, q):
        v = a[:, j]
        for _ in range(2):  # "twice is enough" (Giraud et al. 2005): orthogonal to rounding
            v = v - q @ (q.T @ v)
        return q.at[:, j].set(v / jnp.linalg.norm(v))

    return lax.fori_loop(0, cols, add_column, jnp.zeros((rows, cols), a.dtype))


def orthogonal(scale: float = 1.0, column_axis: int = -1) -> jax.nn.initializers.Initializer:
    """`jax.nn.initializers.orthogonal(scale, column_axis)`'s distribution and draws (the same
    normal matrix, Q with the same signs), computed without LAPACK."""

    # jitted with the shape static: flax's `param` traces the initialiser (eval_shape) at
    # every apply to check the shape, and a jitted function is traced once per shape (the
    # Gram-Schmidt loop cost ~5 ms of tracing per parameter per apply, ~1 s per chunk).
    @functools.partial(jax.jit, static_argnums=(1, 2))
    def init(key: jax.Array, shape, dtype=jnp.float32) -> jax.Array:
        n_cols = shape[column_axis]
        n_rows = int(np.prod(shape)) // n_cols
        wide = n_rows < n_cols
        a = jax.random.normal(key, (n_cols, n_rows) if wide else (n_rows, n_cols), dtype)
        q = _orthonormal_columns(a)
        q = q.T if wide else q
        q = jnp.reshape(q, tuple(np.delete(shape, column_axis)) + (n_cols,))
        return scale * jnp.moveaxis(q, -1, column_axis)

    return init
