"""The LAPACK-free orthogonal initialiser (jaxja/agents/init.py): jax's draws, orthonormal, and no
LAPACK call left in the learners' compiled init (regression: a batched QR there hung the suite
on 2 cores, every thread idle)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxja.agents.init import orthogonal
from jaxja.algos.methods import make_learner
from jaxja.config import TrainConfig

SHAPES = [(5, 3), (3, 5), (64, 64), (3, 3, 21, 16), (32, 128), (189, 16), (1, 8)]


@pytest.mark.parametrize("shape", SHAPES)
def test_matches_jax_orthogonal(shape):
    key = jax.random.key(7)
    ours = orthogonal(1.5)(key, shape)
    theirs = jax.nn.initializers.orthogonal(1.5)(key, shape)  # jnp.linalg.qr (LAPACK)
    assert ours.shape == shape and ours.dtype == jnp.float32
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=2e-5)


@pytest.mark.parametrize("shape", [(64, 16), (16, 64), (3, 3, 4, 8)])
def test_rows_or_columns_are_orthonormal(shape):
    q = np.asarray(orthogonal()(jax.random.key(0), shape), np.float64).reshape(-1, shape[-1])
    gram = q.T @ q if q.shape[0] >= q.shape[1] else q @ q.T
    np.testing.assert_allclose(gram, np.eye(gram.shape[0]), atol=1e-5)


def test_column_axis_is_the_orthogonal_one():
    key = jax.random.key(3)
    np.testing.assert_allclose(orthogonal(column_axis=0)(key, (6, 10)),
                               jax.nn.initializers.orthogonal(column_axis=0)(key, (6, 10)),
                               atol=2e-5)


@pytest.mark.parametrize("method", ["ja", "maddpg"])
def test_learner_init_has_no_lapack_call(method):
    config = dataclasses.replace(TrainConfig(method=method), num_envs=4)
    learner = make_learner(config)
    hlo = jax.jit(learner.init).lower(jax.random.PRNGKey(0)).as_text()
    assert "lapack" not in hlo and "custom_call" not in hlo
