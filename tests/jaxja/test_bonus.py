import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxja.agents.bonus import (
    beta_schedule,
    clipped_maps,
    ja_bonus,
    jsd,
    kl,
    mean_pairwise_divergence,
    pairwise_divergence,
)


def random_maps(seed: int, shape: tuple) -> np.ndarray:
    x = np.random.default_rng(seed).random(shape) + 0.05
    return (x / x.sum(axis=(-2, -1), keepdims=True)).astype(np.float32)


def kl_np(p: np.ndarray, q: np.ndarray) -> float:
    p, q = np.asarray(p, np.float64).ravel(), np.asarray(q, np.float64).ravel()
    return float(sum(pi * math.log(pi / qi) for pi, qi in zip(p, q, strict=True) if pi > 0))


def jsd_np(p: np.ndarray, q: np.ndarray) -> float:
    m = 0.5 * (np.asarray(p, np.float64) + np.asarray(q, np.float64))
    return 0.5 * kl_np(p, m) + 0.5 * kl_np(q, m)


def clip_np(w: np.ndarray, threshold: float) -> np.ndarray:
    w = np.where(w >= threshold * w.max(), w, 0.0)
    return w / w.sum()


ONE_HOT = np.zeros((2, 3, 3), np.float32)
ONE_HOT[0, 0, 0] = 1.0
ONE_HOT[1, 2, 1] = 1.0


def test_kl_and_jsd_match_numpy() -> None:
    maps = random_maps(0, (2, 4, 5))
    p, q = maps
    np.testing.assert_allclose(kl(p, q), kl_np(p, q), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(kl(q, p), kl_np(q, p), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(jsd(p, q), jsd_np(p, q), rtol=1e-4, atol=1e-6)
    # batch dims broadcast; the divergence is over the last two axes only
    batch = random_maps(1, (3, 2, 4, 5))
    ref = [jsd_np(a, b) for a, b in batch]
    np.testing.assert_allclose(jsd(batch[:, 0], batch[:, 1]), ref, rtol=1e-4, atol=1e-6)


def test_jsd_properties() -> None:
    p, q = random_maps(2, (2, 6, 6))
    np.testing.assert_allclose(jsd(p, q), jsd(q, p), rtol=1e-6)
    assert float(jsd(p, p)) == 0.0
    assert float(kl(p, p)) == 0.0
    assert 0.0 < float(jsd(p, q)) <= math.log(2)
    # disjoint supports: the maximum, ln 2, and still finite
    d = float(jsd(ONE_HOT[0], ONE_HOT[1]))
    assert math.log(2) - 1e-4 < d <= math.log(2) + 1e-6
    assert np.isfinite(float(kl(ONE_HOT[0], ONE_HOT[1])))


def test_clipped_maps_match_numpy() -> None:
    w = random_maps(3, (2, 5, 5))
    out = clipped_maps(w, 0.5)
    for i in range(2):
        np.testing.assert_allclose(out[i], clip_np(w[i], 0.5), rtol=1e-5, atol=1e-7)
    assert (np.asarray(out) == 0).any()
    # the paper's definition, in NumPy: logits below an absolute threshold -> -inf before the
    # softmax; relative weight clipping is it at the threshold (max logit + ln 0.4)
    logits = np.random.default_rng(4).normal(size=(2, 4, 4)).astype(np.float64)
    w = jax.nn.softmax(jnp.asarray(logits, jnp.float32).reshape(2, -1)).reshape(2, 4, 4)
    for i in range(2):
        threshold = logits[i].max() + math.log(0.4)
        e = np.where(logits[i] >= threshold, np.exp(logits[i]), 0.0)
        np.testing.assert_allclose(clipped_maps(w, 0.4)[i], e / e.sum(), rtol=1e-5, atol=1e-7)


def test_clipped_jsd_matches_numpy() -> None:
    maps = random_maps(5, (3, 4, 4))
    d = pairwise_divergence(maps, "clipped_jsd", clip_threshold=0.6)
    for k in range(3):
        for j in range(3):
            ref = jsd_np(clip_np(maps[k], 0.6), clip_np(maps[j], 0.6)) if k != j else 0.0
            np.testing.assert_allclose(d[k, j], ref, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("kind", ["jsd", "kl", "clipped_jsd"])
def test_finite_values_and_gradients_with_zeros(kind: str) -> None:
    maps = np.concatenate([ONE_HOT, np.full((1, 3, 3), 1 / 9, np.float32)])  # [3, 3, 3]
    for aggregation in ("shared", "per_agent"):
        bonus = jax.jit(lambda m, a=aggregation: ja_bonus(m, kind, a))
        assert np.isfinite(bonus(maps)).all()
        grad = jax.jit(jax.grad(lambda m, a=aggregation: ja_bonus(m, kind, a).sum()))(maps)
        assert np.isfinite(grad).all()
    # through a softmax from logits, as the attention maps are made
    logits = jnp.asarray(np.random.default_rng(6).normal(size=(3, 9)) * 30, jnp.float32)

    def from_logits(x):
        return mean_pairwise_divergence(jax.nn.softmax(x).reshape(3, 3, 3), kind)

    assert np.isfinite(jax.jit(jax.grad(from_logits))(logits)).all()

    def clipped(x):  # sharp softmax maps, most entries clipped
        return jsd(*clipped_maps(jax.nn.softmax(x).reshape(2, 3, 3), 0.5))

    assert np.isfinite(jax.jit(jax.grad(clipped))(logits[:2])).all()


@pytest.mark.parametrize("kind,ref", [("jsd", jsd_np), ("kl", kl_np)])
def test_aggregations_on_three_agents(kind: str, ref) -> None:
    maps = random_maps(7, (3, 3, 4))
    d = np.array([[ref(maps[k], maps[j]) if k != j else 0.0 for j in range(3)] for k in range(3)])
    np.testing.assert_allclose(pairwise_divergence(maps, kind), d, rtol=1e-4, atol=1e-6)
    # the paper: one shared value, minus the sum over all ordered pairs
    shared = -d.sum()
    np.testing.assert_allclose(ja_bonus(maps, kind, "shared"), [shared] * 3, rtol=1e-4)
    # the released code: agent i, minus its own pairs D(A^i || A^j)
    per_agent = [-(d[0, 1] + d[0, 2]), -(d[1, 0] + d[1, 2]), -(d[2, 0] + d[2, 1])]
    out = ja_bonus(maps, kind, "per_agent")
    np.testing.assert_allclose(out, per_agent, rtol=1e-4)
    assert not np.allclose(out[0], out[1])  # with 3 agents the bonuses differ
    # logging: the mean over unordered pairs i < j (symmetrised for KL)
    pairs = [(0, 1), (0, 2), (1, 2)]
    mean = np.mean([0.5 * (d[i, j] + d[j, i]) for i, j in pairs])
    np.testing.assert_allclose(mean_pairwise_divergence(maps, kind), mean, rtol=1e-4)


def test_two_agents_shared_is_twice_per_agent_for_jsd() -> None:
    maps = random_maps(8, (4, 2, 3, 3))  # batch of 4, 2 agents
    shared, per_agent = ja_bonus(maps, "jsd", "shared"), ja_bonus(maps, "jsd", "per_agent")
    assert shared.shape == per_agent.shape == (4, 2)
    np.testing.assert_allclose(shared, 2 * per_agent, rtol=1e-5)
    assert pairwise_divergence(maps).shape == (4, 2, 2)
    np.testing.assert_allclose(np.diagonal(pairwise_divergence(maps), axis1=-2, axis2=-1), 0.0)


def test_equal_maps_give_zero_bonus_and_one_agent_logs_zero() -> None:
    maps = np.broadcast_to(random_maps(9, (1, 4, 4)), (3, 4, 4))
    for kind in ("jsd", "kl", "clipped_jsd"):
        np.testing.assert_array_equal(ja_bonus(maps, kind), 0.0)
    assert float(mean_pairwise_divergence(maps[:1])) == 0.0


def test_bad_arguments() -> None:
    maps = random_maps(0, (2, 3, 3))
    with pytest.raises(ValueError, match="kind"):
        pairwise_divergence(maps, "l2")
    with pytest.raises(ValueError, match="aggregation"):
        ja_bonus(maps, "jsd", "mean")
    with pytest.raises(ValueError, match="A, H, W"):
        pairwise_divergence(maps[0])


def test_beta_schedule() -> None:
    assert float(beta_schedule(0)) == 0.0
    np.testing.assert_allclose(beta_schedule(50_000), 2.5e-3, rtol=1e-6)
    np.testing.assert_allclose(beta_schedule(100_000), 5e-3, rtol=1e-6)
    np.testing.assert_allclose(beta_schedule(200_000), 1e-2, rtol=1e-6)
    np.testing.assert_allclose(beta_schedule(5_000_000), 1e-2, rtol=1e-6)
    assert float(beta_schedule(-10)) == 0.0
    np.testing.assert_allclose(beta_schedule(10, beta_max=0.5, warmup_steps=20), 0.25, rtol=1e-6)
    np.testing.assert_allclose(beta_schedule(0, warmup_steps=0), 1e-2, rtol=1e-6)
    # traced, under jit and vmap
    steps = jnp.asarray([0, 100_000, 400_000])
    np.testing.assert_allclose(jax.jit(jax.vmap(beta_schedule))(steps), [0, 5e-3, 1e-2], rtol=1e-6)


@pytest.mark.parametrize("kind", ["jsd", "kl", "clipped_jsd"])
def test_divergence_to_others_is_the_agents_share_of_the_per_agent_bonus(kind: str) -> None:
    from jaxja.agents.bonus import divergence_to_others

    maps = random_maps(7, (4, 3, 5, 5))  # [batch, A, H, W]
    per_agent = np.asarray(ja_bonus(maps, kind, "per_agent"))  # [batch, A]
    for k in range(3):
        got = divergence_to_others(maps[:, k], maps, k, kind)
        np.testing.assert_allclose(got, -per_agent[:, k], rtol=1e-5, atol=1e-6)
    # the NumPy reference for JSD
    ref = [sum(jsd_np(m[1], m[j]) for j in (0, 2)) for m in maps]
    np.testing.assert_allclose(divergence_to_others(maps[:, 1], maps, 1), ref, rtol=1e-4)


def test_divergence_to_others_holds_the_others_fixed() -> None:
    from jaxja.agents.bonus import divergence_to_others

    maps = jnp.asarray(random_maps(8, (3, 4, 4)))
    grad = jax.grad(lambda m: divergence_to_others(m[0], m, 0))(maps)
    assert float(jnp.abs(grad[0]).sum()) > 0
    np.testing.assert_array_equal(grad[1:], 0.0)


def test_map_entropy_and_shared_top_cell_match_numpy() -> None:
    from jaxja.agents.bonus import map_entropy, shared_top_cell

    maps = random_maps(9, (5, 3, 4, 4))
    ref = [[-(m * np.log(m)).sum() for m in agents] for agents in maps]
    np.testing.assert_allclose(map_entropy(maps), ref, rtol=1e-5)
    np.testing.assert_allclose(map_entropy(np.full((4, 4), 1 / 16, np.float32)), np.log(16),
                               rtol=1e-6)
    assert float(map_entropy(ONE_HOT[0])) == 0.0
    top = maps.reshape(5, 3, -1).argmax(-1)
    np.testing.assert_array_equal(shared_top_cell(maps), (top == top[:, :1]).all(-1))
    same = np.broadcast_to(ONE_HOT[:1], (3, 3, 3))
    assert float(shared_top_cell(same)) == 1.0 and float(shared_top_cell(ONE_HOT)) == 0.0
