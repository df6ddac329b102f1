"""cells.py and rng.py against NumPy: the multi-cell write and the small argsort the step uses."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxja_envs import cells, rng


def _reference(table, indices, values, keep):
    out = table.copy()
    for i, v, k in zip(indices, values, keep, strict=True):
        if k:
            out[i] = v
    return out


@pytest.mark.parametrize("seed", range(8))
def test_write_many_matches_numpy_with_dropped_writes(seed):
    rng = np.random.default_rng(seed)
    table = rng.integers(0, 11, (36, 3), dtype=np.uint8)
    indices = rng.permutation(36)[:5].astype(np.int32)
    values = rng.integers(0, 11, (5, 3), dtype=np.uint8)
    keep = rng.random(5) < 0.6
    got = cells.write_many(jnp.asarray(table), jnp.asarray(indices), jnp.asarray(values),
                           jnp.asarray(keep))
    np.testing.assert_array_equal(np.asarray(got), _reference(table, indices, values, keep))


def test_write_many_under_vmap_writes_each_env_its_own_cells():
    table = jnp.zeros((4, 9, 3), jnp.uint8)
    indices = jnp.array([[0, 1], [8, 2], [4, 5], [3, 7]], jnp.int32)
    values = jnp.arange(4 * 2 * 3, dtype=jnp.uint8).reshape(4, 2, 3) + 1
    keep = jnp.array([[True, True], [True, False], [False, False], [False, True]])
    got = np.asarray(jax.jit(jax.vmap(cells.write_many))(table, indices, values, keep))
    for e in range(4):
        np.testing.assert_array_equal(
            got[e], _reference(np.zeros((9, 3), np.uint8), np.asarray(indices[e]),
                               np.asarray(values[e]), np.asarray(keep[e])))


@pytest.mark.parametrize("n", [1, 2, 3, 7, 16])
def test_argsort_small_is_a_stable_argsort(n):
    rng_np = np.random.default_rng(n)
    for _ in range(20):
        x = rng_np.integers(0, 4, n).astype(np.uint32)  # many ties
        got = np.asarray(rng.argsort_small(jnp.asarray(x)))
        np.testing.assert_array_equal(got, np.argsort(x, kind="stable"))


def test_permutation_is_the_argsort_of_its_noise():
    seeds = jnp.arange(500, dtype=jnp.uint32)
    got = jax.vmap(lambda s: rng.permutation(s, rng.AGENT_ORDER, 3))(seeds)
    ref = jax.vmap(lambda s: jnp.argsort(rng.noise(s, rng.AGENT_ORDER, (3,))))(seeds)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(ref))
