"""Recurrent actor-critic networks for ONE agent; the learner vmaps them over stacked params.

Both modules share one interface:

    new_carry, (logits [T,B,A_n], value [T,B], attention [T,B,heads,H,W] | None) =
        model.apply(params, carry, obs, starts)

`obs` holds arrays with leading [T, B] under the keys (or attributes) `image` uint8 [T,B,H,W,3],
`direction` int32 [T,B], `position` int32 [T,B,2] as (x, y) and `extra` float32 [T,B,k]
(k may be 0; a missing `extra` is read as k = 0). `starts[t, b]` is True where step t is the
first step of an episode: the carry is zeroed right before step t is processed.

Speed: everything that does not depend on the recurrent state (conv, keys and values, scalar
FC, and the FC head after the LSTM) runs on all T*B steps at once; only the part that does
(query, softmax, weighted sum, LSTM, reset) is inside the time scan. The conv uses 3x3 patches
and a matmul by default, because a real convolution is ~30x slower inside scans on XLA:CPU.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import flax.linen as nn
import jax
import jax.numpy as jnp

from jaxja.agents.conv import Conv3x3
from jaxja.agents.init import orthogonal
from jaxja.agents.inputs import agent_patches, front_cell, position_scale, shared_channels
from jaxja.agents.spatial_basis import spatial_basis
from jaxja.config.net import NetConfig

LSTMState = tuple[jax.Array, jax.Array]  # (c, h), each [B, lstm_size]
Carry = tuple[LSTMState, LSTMState]  # (actor, critic)
Outputs = tuple[jax.Array, jax.Array, jax.Array | None]

# Orthogonal without LAPACK (jaxja/agents/init.py: jaxlib 0.10's batched QR can hang on 2 cores)
_HIDDEN_INIT = orthogonal(2.0**0.5)  # ReLU gain
_POLICY_INIT = orthogonal(0.01)  # near-uniform initial policy
_VALUE_INIT = orthogonal(1.0)


def _lstm_cell(size: int) -> nn.OptimizedLSTMCell:
    """flax's LSTM cell, its orthogonal recurrent kernels drawn without LAPACK."""
    return nn.OptimizedLSTMCell(size, recurrent_kernel_init=orthogonal(), name="lstm")


def _obs_field(obs: Any, name: str) -> Any:
    """A field of an Observation, or of a dict of its fields (None where it has none)."""
    if isinstance(obs, Mapping):
        return obs.get(name)
    return getattr(obs, name, None)


def scalar_inputs(obs: Any, cfg: NetConfig | None = None) -> jax.Array:
    """[T, B, 2 + 4 + k (+ c)]: position / 10 (or / (grid size - 1), see
    NetConfig.position_scale), one-hot(direction, 4), extra (and, with NetConfig.front_cell, the
    c channels of the cell in front of the agent)."""
    scale = 0.1
    if cfg is not None and cfg.position_scale != "ten":
        scale = position_scale(cfg, int(max(_obs_field(obs, "image").shape[-3:-1])))
    position = jnp.asarray(_obs_field(obs, "position")).astype(jnp.float32) * scale
    direction = jax.nn.one_hot(_obs_field(obs, "direction"), 4, dtype=jnp.float32)
    parts = [position, direction]
    extra = _obs_field(obs, "extra")
    if extra is not None:
        parts.append(jnp.asarray(extra, jnp.float32))
    if cfg is not None and cfg.front_cell:
        parts.append(front_cell(cfg, _obs_field(obs, "image"), _obs_field(obs, "position"),
                                _obs_field(obs, "direction")))
    return jnp.concatenate(parts, axis=-1)


def _image(obs: Any, cfg: NetConfig) -> tuple[jax.Array, jax.Array | None]:
    """(the channels every agent sees alike [T, B, H, W, c], the 3x3 patches of the agent's
    own channels [T, B, H, W, 9k] or None): kept apart so that the conv of the first is
    shared by all agents (`Conv3x3`)."""
    image = _obs_field(obs, "image")
    if image is None or image.ndim != 5:
        shape = None if image is None else tuple(image.shape)
        raise ValueError(f"obs image must be [T, B, H, W, C], got {shape}")
    # raw MiniGrid codes scaled by 1/10 as in the original, unless NetConfig asks otherwise
    own = agent_patches(cfg, image.shape[-3:-1], _obs_field(obs, "position"),
                        _obs_field(obs, "direction"))
    return shared_channels(cfg, image), own


def _reset(state: LSTMState, start: jax.Array) -> LSTMState:
    """Zero the rows of (c, h) whose step begins an episode."""
    return tuple(jnp.where(start[:, None], 0.0, s) for s in state)


def _zeros_state(cfg: NetConfig, batch_size: int, lead: tuple[int, ...]) -> LSTMState:
    z = jnp.zeros(lead + (batch_size, cfg.lstm_size), jnp.float32)
    return (z, z)


def mean_attention(att: jax.Array) -> jax.Array:
    """[..., heads, H, W] -> [..., H, W]: the map the joint-attention bonus compares."""
    return att.mean(axis=-3)


class _AttentionStep(nn.Module):
    """One time step of the recurrent part: reset, query from the previous state, LSTM."""

    cfg: NetConfig

    @nn.compact
    def __call__(self, state: LSTMState, xs: tuple) -> tuple[LSTMState, tuple]:
        keys, values, scalars, start = xs  # keys, values [B, heads, N, d]; scalars [B, F]
        cfg = self.cfg
        state = _reset(state, start)
        c, h = state
        # The paper's query reads the LSTM state; with shared keys the agent's own inputs
        # join it, so that where it is can steer where it looks.
        q_in = [c, h, scalars] if cfg.shared_keys else [c, h]
        q = nn.Dense(cfg.attention_dim, name="query")(jnp.concatenate(q_in, axis=-1))
        q = q.reshape(q.shape[0], cfg.num_heads, cfg.head_dim)
        logits = jnp.einsum("bhnd,bhd->bhn", keys, q)  # no 1/sqrt(d), as in the paper
        weights = jax.nn.softmax(logits, axis=-1)  # over all H*W cells, per head
        attended = jnp.einsum("bhn,bhnd->bhd", weights, values).reshape(q.shape[0], -1)
        lstm_in = jnp.concatenate([attended, scalars], axis=-1)
        state, out = _lstm_cell(cfg.lstm_size)(state, lstm_in)
        return state, (out, weights)


class _LSTMStep(nn.Module):
    """One time step of the baseline's recurrent part: reset, LSTM."""

    cfg: NetConfig

    @nn.compact
    def __call__(self, state: LSTMState, xs: tuple) -> tuple[LSTMState, jax.Array]:
        inputs, start = xs
        state = _reset(state, start)
        state, out = _lstm_cell(self.cfg.lstm_size)(state, inputs)
        return state, out


def _time_scan(step: type[nn.Module], unroll: int | bool = 1) -> type[nn.Module]:
    # Parameters are shared over time; the scanned axis is the leading T of every input.
    return nn.scan(
        step,
        variable_broadcast="params",
        split_rngs={"params": False},
        in_axes=0,
        out_axes=0,
        unroll=unroll,
    )


class _Head(nn.Module):
    """FC layers (ReLU) then a linear output, applied to all [T, B] LSTM outputs at once."""

    cfg: NetConfig
    out_dim: int
    out_init: nn.initializers.Initializer

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for i, size in enumerate(self.cfg.fc_sizes):
            x = nn.relu(nn.Dense(size, kernel_init=_HIDDEN_INIT, name=f"fc{i}")(x))
        return nn.Dense(self.out_dim, kernel_init=self.out_init, name="out")(x)


class _CellDense(nn.Module):
    """The parameters of a 1x1 conv (Dense per cell) over concat(features, spatial basis):
    kernel [C + depth, out] and bias, as nn.Dense on the concatenation would hold them.

    It returns them instead of applying them, so that keys and values are one matmul.
    """

    features: int

    @nn.compact
    def __call__(self, num_features: int, depth: int) -> tuple[jax.Array, jax.Array]:
        shape = (num_features + depth, self.features)
        kernel = self.param("kernel", nn.initializers.lecun_normal(), shape)
        bias = self.param("bias", nn.initializers.zeros_init(), (self.features,))
        return kernel, bias


def _keys_values(feats: jax.Array, basis: jax.Array, keys: tuple, values: tuple
                 ) -> tuple[jax.Array, jax.Array]:
    """Both 1x1 convs in one matmul, without materialising concat(feats, basis): the basis
    is the same for every image, so its part is projected once, not T*B times."""
    nf = feats.shape[-1]
    kernel = jnp.concatenate([keys[0], values[0]], axis=-1)
    bias = jnp.concatenate([keys[1], values[1]], axis=-1)
    kv = feats @ kernel[:nf] + (basis @ kernel[nf:] + bias)
    return kv[..., :keys[0].shape[-1]], kv[..., keys[0].shape[-1]:]


class _AttentionTower(nn.Module):
    """The paper's recurrent visual-attention network (one of policy or value)."""

    cfg: NetConfig
    out_dim: int
    out_init: nn.initializers.Initializer

    @nn.compact
    def __call__(
        self, state: LSTMState, obs: Any, starts: jax.Array
    ) -> tuple[LSTMState, jax.Array, jax.Array]:
        cfg = self.cfg
        image, own = _image(obs, cfg)
        t, b, hgt, wid = image.shape[:4]
        feats = nn.relu(Conv3x3(cfg.conv_filters, name="conv")(image, own))
        basis = jnp.asarray(spatial_basis(hgt, wid, cfg.basis_depth))

        def heads_first(x: jax.Array) -> jax.Array:  # [T,B,H,W,m*d] -> [T,B,m,H*W,d]
            x = x.reshape(t, b, hgt * wid, cfg.num_heads, cfg.head_dim)
            return x.transpose(0, 1, 3, 2, 4)

        nf, depth = feats.shape[-1], basis.shape[-1]
        keys, values = _keys_values(feats, basis,
                                    _CellDense(cfg.attention_dim, name="keys")(nf, depth),
                                    _CellDense(cfg.attention_dim, name="values")(nf, depth))
        keys, values = heads_first(keys), heads_first(values)
        scalars = nn.Dense(cfg.scalar_fc, name="scalar_fc")(scalar_inputs(obs, cfg))
        state, (out, weights) = _time_scan(_AttentionStep, cfg.scan_unroll)(cfg, name="core")(
            state, (keys, values, scalars, starts)
        )
        y = _Head(cfg, self.out_dim, self.out_init, name="head")(out)
        return state, y, weights.reshape(t, b, cfg.num_heads, hgt, wid)


class _ConvLSTMTower(nn.Module):
    """The independent-PPO baseline: conv, flatten, FC where the attention output stood."""

    cfg: NetConfig
    out_dim: int
    out_init: nn.initializers.Initializer

    @nn.compact
    def __call__(
        self, state: LSTMState, obs: Any, starts: jax.Array
    ) -> tuple[LSTMState, jax.Array, None]:
        cfg = self.cfg
        image, own = _image(obs, cfg)
        t, b = image.shape[:2]
        feats = nn.relu(Conv3x3(cfg.conv_filters, name="conv")(image, own))
        feats = feats.reshape(t, b, -1)
        emb = nn.relu(nn.Dense(cfg.attention_dim, kernel_init=_HIDDEN_INIT, name="embed")(feats))
        scalars = nn.Dense(cfg.scalar_fc, name="scalar_fc")(scalar_inputs(obs, cfg))
        inputs = jnp.concatenate([emb, scalars], axis=-1)
        state, out = _time_scan(_LSTMStep, cfg.scan_unroll)(cfg, name="core")(
            state, (inputs, starts))
        y = _Head(cfg, self.out_dim, self.out_init, name="head")(out)
        return state, y, None


class _ActorCritic(nn.Module):
    """Policy and value towers of the same architecture, sharing no weights."""

    cfg: NetConfig

    tower: ClassVar[type[nn.Module]]  # the network of one of policy or value; set by subclasses

    @staticmethod
    def initial_carry(cfg: NetConfig, batch_size: int, num_agents: int | None = None) -> Carry:
        """Zero (actor (c, h), critic (c, h)), each [B, lstm]; [A, B, lstm] with num_agents."""
        lead = () if num_agents is None else (num_agents,)
        return (_zeros_state(cfg, batch_size, lead), _zeros_state(cfg, batch_size, lead))

    def setup(self) -> None:
        cfg = self.cfg.validate()
        self.actor = self.tower(cfg, cfg.num_actions, _POLICY_INIT)
        self.critic = self.tower(cfg, 1, _VALUE_INIT)

    def __call__(self, carry: Carry, obs: Any, starts: jax.Array) -> tuple[Carry, Outputs]:
        starts = jnp.asarray(starts, bool)
        actor_state, critic_state = carry
        actor_state, logits, attention = self.actor(actor_state, obs, starts)
        critic_state, value, _ = self.critic(critic_state, obs, starts)
        return (actor_state, critic_state), (logits, value[..., 0], attention)

    def value(self, carry: Carry, obs: Any, starts: jax.Array) -> jax.Array:
        """The value net alone, [T, B] (bootstrapping a time-out from its final observation)."""
        _, value, _ = self.critic(carry[1], obs, jnp.asarray(starts, bool))
        return value[..., 0]


class AttentionActorCritic(_ActorCritic):
    """Recurrent visual-attention agent (paper section 'Model architecture').

    Returns the policy net's per-head attention [T, B, heads, H, W]; take `mean_attention` for
    the joint-attention map. The value net has its own attention, which is not returned.
    """

    tower: ClassVar[type[nn.Module]] = _AttentionTower


class ConvLSTMActorCritic(_ActorCritic):
    """Independent-PPO baseline without attention; its attention output is None."""

    tower: ClassVar[type[nn.Module]] = _ConvLSTMTower
