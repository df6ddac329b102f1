"""The joint-attention incentive (paper, 'Incentivizing joint attention' and appendix).

Pure jnp on attention maps [..., H, W] (each map sums to 1 over its last two axes). Every
divergence stays finite, with finite gradients, for maps that contain exact zeros: logs are
taken of (x + eps), and a term with p = 0 contributes exactly 0 (its limit). Equal maps give
exactly 0. The bonus is a reward: PPO does not differentiate through it, but the gradient is
kept finite so it may be used in a loss too.
"""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp

from jaxja.config.train import AGGREGATIONS, CLIP_THRESHOLD, DIVERGENCES

Kind = Literal["jsd", "kl", "clipped_jsd"]
Aggregation = Literal["shared", "per_agent"]
KINDS: tuple[str, ...] = DIVERGENCES
EPS = 1e-8


def _sum_map(x: jax.Array) -> jax.Array:
    return x.sum(axis=(-2, -1))


def kl(p: jax.Array, q: jax.Array, eps: float = EPS) -> jax.Array:
    """KL(p || q) = sum_xy p log(p / q) over the last two axes.

    Written p * (log(p + eps) - log(q + eps)): finite where q = 0 (about -p log eps there).
    """
    return _sum_map(p * (jnp.log(p + eps) - jnp.log(q + eps)))


def jsd(p: jax.Array, q: jax.Array, eps: float = EPS) -> jax.Array:
    """Jensen-Shannon divergence over the last two axes; symmetric, in [0, ln 2]."""
    m = 0.5 * (p + q)
    return 0.5 * kl(p, m, eps) + 0.5 * kl(q, m, eps)


def clipped_maps(maps: jax.Array, threshold: float = CLIP_THRESHOLD) -> jax.Array:
    """Maps [..., H, W] (softmax weights) for the clipped JSD: entries below
    `threshold * max(map)` zeroed and the map renormalised. For a per-head softmax map this is
    the paper's definition, logits below a threshold set to -inf before the softmax, with the
    threshold max_logit + ln(threshold): relative to the map's peak. For the paper's variant
    pass the per-head weights and average over heads afterwards:
    mean_attention(clipped_maps(att)). For the bonus only: the network's weights are unchanged.
    """
    peak = maps.max(axis=(-2, -1), keepdims=True)
    kept = jnp.where(maps >= threshold * peak, maps, 0.0)
    total = _sum_map(kept)[..., None, None]
    return kept / jnp.maximum(total, jnp.finfo(maps.dtype).tiny)


def _check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise ValueError(f"divergence kind must be one of {KINDS}, got {kind!r}")


def pairwise_divergence(
    maps: jax.Array, kind: Kind = "jsd", clip_threshold: float = CLIP_THRESHOLD
) -> jax.Array:
    """[..., A, H, W] -> [..., A, A] with D[k, j] = D(A^k || A^j) and a zero diagonal.

    kind "clipped_jsd" first applies clipped_maps(maps, clip_threshold) (relative threshold).
    """
    _check_kind(kind)
    if maps.ndim < 3:
        raise ValueError(f"maps must be [..., A, H, W], got shape {tuple(maps.shape)}")
    if kind == "clipped_jsd":
        maps = clipped_maps(maps, clip_threshold)
    p = maps[..., :, None, :, :]
    q = maps[..., None, :, :, :]
    d = kl(p, q) if kind == "kl" else jsd(p, q)
    n = maps.shape[-3]
    return jnp.where(jnp.eye(n, dtype=bool), 0.0, d)


def ja_bonus(
    maps: jax.Array,
    kind: Kind = "jsd",
    aggregation: Aggregation = "shared",
    clip_threshold: float = CLIP_THRESHOLD,
) -> jax.Array:
    """The joint-attention reward r^JA per agent, [..., A, H, W] -> [..., A] (before beta).

    "shared" (paper, our default): minus the sum over ALL ordered pairs (k, j) of D(A^k||A^j),
      the same value for every agent.
    "per_agent" (released code): agent i gets minus sum_{j != i} D(A^i || A^j).
    """
    if aggregation not in AGGREGATIONS:
        raise ValueError(f"aggregation must be one of {AGGREGATIONS}, got {aggregation!r}")
    d = pairwise_divergence(maps, kind, clip_threshold)
    if aggregation == "per_agent":
        return -d.sum(axis=-1)
    total = -d.sum(axis=(-2, -1))
    return jnp.broadcast_to(total[..., None], d.shape[:-1])


def divergence_to_others(own: jax.Array, maps: jax.Array, agent: jax.Array | int,
                         kind: Kind = "jsd", clip_threshold: float = CLIP_THRESHOLD) -> jax.Array:
    """sum_{j != agent} D(own || maps[j]): own [..., H, W], maps [..., A, H, W] -> [...].

    Agent `agent`'s own share of the per-agent bonus (minus it), as a loss on its own map; the
    other agents' maps are held fixed (their gradient stopped).
    """
    _check_kind(kind)
    others = jax.lax.stop_gradient(maps)
    if kind == "clipped_jsd":
        own, others = clipped_maps(own, clip_threshold), clipped_maps(others, clip_threshold)
    p = jnp.broadcast_to(own[..., None, :, :], others.shape)
    d = kl(p, others) if kind == "kl" else jsd(p, others)  # [..., A]
    return jnp.where(jnp.arange(maps.shape[-3]) == agent, 0.0, d).sum(-1)


def mean_pairwise_divergence(
    maps: jax.Array, kind: Kind = "jsd", clip_threshold: float = CLIP_THRESHOLD
) -> jax.Array:
    """For logging: the mean divergence over pairs of agents, [..., A, H, W] -> [...].

    Averaged over all ordered pairs k != j: for the symmetric JSD this is the mean over the
    unordered pairs i < j; for KL it is the mean of the symmetrised KL. 0 for a single agent.
    """
    d = pairwise_divergence(maps, kind, clip_threshold)
    n = maps.shape[-3]
    pairs = max(n * (n - 1), 1)
    return d.sum(axis=(-2, -1)) / pairs


def map_entropy(maps: jax.Array, eps: float = EPS) -> jax.Array:
    """The entropy of each map over its last two axes, in nats: [..., H, W] -> [...].

    ln(H * W) for a uniform map, 0 for one cell. Beside the divergence it tells maps that
    differ because they are sharp (a peaked map on another cell) from maps that are spread.
    """
    return -_sum_map(maps * jnp.log(maps + eps))


def shared_top_cell(maps: jax.Array) -> jax.Array:
    """1.0 where every agent's map peaks on the same cell, else 0.0: [..., A, H, W] -> [...].

    The paper's Figure 4 reads joint attention this way; unlike the JSD it ignores how the
    rest of each map is spread. Ties go to the first cell in row-major order. 1.0 for a single
    agent.
    """
    top = maps.reshape(maps.shape[:-2] + (-1,)).argmax(-1)  # [..., A]
    return (top == top[..., :1]).all(-1).astype(jnp.float32)


def beta_schedule(
    env_steps: jax.Array | int | float,
    beta_max: float = 1e-2,
    warmup_steps: int | float = 200_000,
) -> jax.Array:
    """Bonus weight: linear from 0 to beta_max over the first warmup_steps env steps, then flat."""
    steps = jnp.asarray(env_steps, jnp.float32)
    warmup = jnp.asarray(warmup_steps, jnp.float32)  # may be traced (jaxja.algos.hparams)
    ramp = jnp.clip(steps / jnp.maximum(warmup, 1.0), 0.0, 1.0)
    return beta_max * jnp.where(warmup > 0, ramp, 1.0)
