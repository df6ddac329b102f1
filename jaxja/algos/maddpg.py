"""MADDPG (Lowe et al., 2017) for discrete actions: the paper's centralised-critic baseline.

`make_maddpg(config)` returns the same `Learner` as PPO (`init(key) -> state`,
`chunk(state) -> (state, metrics)`), compiled end to end and vmappable over seeds.

* Actors: the IPPO torso without its LSTM (`jaxja.agents.feedforward.Actor`), one per agent,
  parameters stacked on a leading agent axis. Discrete actions go through the Gumbel-softmax
  relaxation, straight-through (hard one-hot forward, soft gradient), at temperature
  `maddpg_gumbel_temperature`; acting samples it (= a sample of softmax(logits)); greedy
  evaluation takes the argmax.
* Critics: one per agent (`CentralCritic`), fed the shared image once, every agent's scalar
  inputs, every agent's per-agent image channels (NetConfig's own cell and relative
  coordinates, when on) and every agent's action vector (openai/maddpg).
  Critic loss: (Q_i(s, a) - y_i)^2, y_i = r_i + gamma (1 - terminated) Q'_i(s', a'), where a'_j
  is a hard Gumbel-softmax sample of target actor j on s' and a the buffer's one-hot actions.
  Time-outs bootstrap from their final observation (stored as s'); terminations do not.
  Actor loss: -Q_i(s, a_1..a_i(relaxed)..a_A) + 1e-3 mean(logits^2) (openai/maddpg's logit
  regulariser), the other agents' actions from the buffer, with the critic just updated.
  (Greedy targets, epsilon-greedy acting, per-action critics and an expected-value actor
  objective were tried and did not help; docs/notes.md records what they gave.)
* Targets: Polyak averaging after every gradient step, target <- (1 - tau) target + tau online.
* Replay: `jaxja.algos.replay`, a ring buffer of the last `maddpg_buffer_episodes * max_steps`
  steps.
* Schedule: an update is `rollout_len` vectorised steps of `num_envs` envs (exploring, written
  to the buffer), then `max(1, steps_per_update // maddpg_train_every)` gradient steps (each:
  every critic, then every actor, vmapped over agents), skipped until the buffer holds a batch.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from jaxja.agents.feedforward import CentralCritic
from jaxja.agents.io import agent_major
from jaxja.agents.networks import scalar_inputs
from jaxja.agents.policy import FeedForwardAgents
from jaxja.algos import replay
from jaxja.algos.evaluation import make_evaluate
from jaxja.algos.hparams import HParams, MADDPGSettings, settings
from jaxja.algos.learner import (
    Learner,
    Metrics,
    finished_episodes,
    make_optimizer,
    run_chunk,
    training_env,
)
from jaxja.config import TrainConfig
from jaxja_envs.rollout import RolloutEnd, Trajectory, rollout_from

LOGIT_REG = 1e-3  # openai/maddpg: p_loss = -mean(q) + 1e-3 * mean(square(logits))


# ----- the formulas (tested against NumPy) ------------------------------------------------------
def gumbel_softmax(key: jax.Array, logits: jax.Array, temperature: float,
                   hard: bool = True) -> jax.Array:
    """A Gumbel-softmax sample over the last axis: softmax((logits + g) / temperature), or with
    `hard` the one-hot of its argmax in the forward pass and the soft sample's gradient."""
    g = jax.random.gumbel(key, logits.shape, logits.dtype)
    soft = jax.nn.softmax((logits + g) / temperature, axis=-1)
    if not hard:
        return soft
    one_hot = jax.nn.one_hot(jnp.argmax(soft, -1), logits.shape[-1], dtype=soft.dtype)
    return soft + jax.lax.stop_gradient(one_hot - soft)


def critic_targets(rewards: jax.Array, terminated: jax.Array, next_q: jax.Array,
                   discount: float | jax.Array) -> jax.Array:
    """y = r + discount * (1 - terminated) * Q'(s', a'); terminated and discount (gamma)
    broadcast over agents."""
    return rewards + discount * (1.0 - terminated.astype(rewards.dtype)) * next_q


def polyak(target: Any, online: Any, tau: float) -> Any:
    """target <- (1 - tau) * target + tau * online, leaf by leaf."""
    return jax.tree.map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)


def entropy(logits: jax.Array) -> jax.Array:
    logp = jax.nn.log_softmax(logits, -1)
    return -(jnp.exp(logp) * logp).sum(-1)


class MADDPGState(NamedTuple):
    actor_params: Any  # stacked per agent
    critic_params: Any
    target_actor_params: Any
    target_critic_params: Any
    actor_opt_state: Any
    critic_opt_state: Any
    buffer: replay.Buffer
    env_state: Any  # [N] EpisodeStats(AutoReset(env)) states
    obs: Any  # [N, A, ...]
    key: jax.Array
    env_steps: jax.Array  # int32
    updates: jax.Array  # int32
    grad_steps: jax.Array  # int32, gradient steps taken (skipped ones not counted)


class Nets(NamedTuple):
    """What the MADDPG functions share: the actors, the critic module, the optimiser and the
    traced settings it and the losses read."""

    agents: FeedForwardAgents
    critic: CentralCritic
    tx: optax.GradientTransformation
    hs: MADDPGSettings


def gradient_steps_per_update(config: TrainConfig) -> int:
    """One gradient step every `maddpg_train_every` env steps, at least one per update."""
    return max(1, config.steps_per_update // config.maddpg.train_every)


def critic_q(nets: Nets, params: Any, image: jax.Array, scalars: jax.Array,
             actions: jax.Array, obs: Any) -> jax.Array:
    """Stacked critics [A] on a shared input: image [B, ...], scalars [B, A, F], actions
    [B, A, n] or per critic [A, B, A, n] (then vmapped too), obs (positions [B, A, 2] and
    directions [B, A] read) -> Q [A, B]."""
    axis = 0 if actions.ndim == 4 else None
    return jax.vmap(nets.critic.apply, in_axes=(0, None, None, axis, None, None))(
        params, image, scalars, actions, obs.position, obs.direction)


def init_state(nets: Nets, env: Any, config: TrainConfig, key: jax.Array) -> MADDPGState:
    A, N, n_act = env.num_agents, config.num_envs, config.net.num_actions
    k_env, k_actor, k_critic, key = jax.random.split(key, 4)
    obs, env_state = jax.vmap(env.reset)(jax.random.split(k_env, N))
    obs_a = agent_major(obs)
    image, scal = obs_a.image[0], scalar_inputs(obs_a, nets.agents.cfg)  # [N, ...], [A, N, F]
    actor_params = nets.agents.init(k_actor, image, scal, obs_a.position, obs_a.direction)
    critic_params = jax.vmap(nets.critic.init, in_axes=(0, None, None, None, None, None))(
        jax.random.split(k_critic, A), image, scal.swapaxes(0, 1), jnp.zeros((N, A, n_act)),
        obs.position, obs.direction)
    example = replay.make_transitions(
        obs, jnp.zeros((N, A), jnp.int32), jnp.zeros((N, A)),
        {"final_obs": obs, "terminated": jnp.zeros((N,), bool)})
    capacity = config.maddpg.buffer_episodes * env.max_steps
    buffer = replay.init(capacity, jax.tree.map(lambda x: x[0], example))
    return MADDPGState(
        actor_params=actor_params, critic_params=critic_params,
        target_actor_params=actor_params, target_critic_params=critic_params,
        actor_opt_state=jax.vmap(nets.tx.init)(actor_params),
        critic_opt_state=jax.vmap(nets.tx.init)(critic_params), buffer=buffer,
        env_state=env_state, obs=obs, key=key, env_steps=jnp.int32(0), updates=jnp.int32(0),
        grad_steps=jnp.int32(0))


# ----- acting and storing ------------------------------------------------------------------------
def explore(key: jax.Array, logits: jax.Array, temperature: Any) -> jax.Array:
    """Exploring actions int32 [...] from logits [..., n]: a Gumbel-softmax sample, that is a
    sample of softmax(logits) (openai/maddpg)."""
    return jnp.argmax(gumbel_softmax(key, logits, temperature), -1).astype(jnp.int32)


def _exploring(nets: Nets, params: Any) -> Any:
    """The rollout's policy: every agent's exploring action (`explore`); out: the policy's
    entropy."""
    def policy(carry, obs, first, key):
        logits = nets.agents.logits_of(params, agent_major(obs))  # [A, N, n]
        return carry, explore(key, logits, nets.hs.gumbel_temperature).T, entropy(logits).mean()
    return policy


def _kept(step: Trajectory) -> tuple[replay.Transition, jax.Array, jax.Array, jax.Array]:
    """What MADDPG keeps of a rollout step: (transitions [N], finished return, finished
    episodes, policy entropy)."""
    trans = replay.make_transitions(step.obs, step.actions, step.reward, step.info)
    return (trans, *finished_episodes(step.info, step.done), step.out)


def collect_and_store(nets: Nets, env: Any, config: TrainConfig,
                      state: MADDPGState) -> tuple[MADDPGState, Metrics]:
    """`rollout_len` steps of every env (`jaxja_envs.rollout.rollout_from`), their T * N
    transitions written to the buffer."""
    T, N = config.rollout_len, config.num_envs
    start = RolloutEnd(obs=state.obs, state=state.env_state, carry=(),
                       first=jnp.zeros((N,), bool), key=state.key)
    end, (trans, ep_return, episodes, ent) = rollout_from(
        env, _exploring(nets, state.actor_params), start, T, _kept)
    trans = jax.tree.map(lambda x: x.reshape((T * N,) + x.shape[2:]), trans)
    state = state._replace(env_state=end.state, obs=end.obs, key=end.key,
                           buffer=replay.add(state.buffer, trans),
                           env_steps=state.env_steps + T * N)
    return state, {"train_return_sum": ep_return.sum(), "train_episodes": episodes.sum(),
                   "entropy": ent.mean(), "reward_finite": jnp.isfinite(trans.rewards).all()}


# ----- the losses --------------------------------------------------------------------------------
def critic_loss(nets: Nets, params: Any, image: jax.Array, scalars: jax.Array,
                actions: jax.Array, obs: Any, y: jax.Array) -> tuple[jax.Array, jax.Array]:
    """One agent's critic: (Q(s, a) - y)^2 on the buffer's actions; returns (loss, Q)."""
    q = nets.critic.apply(params, image, scalars, actions, obs.position, obs.direction)
    return jnp.mean((q - y) ** 2), q


def actor_loss(nets: Nets, params: Any, critic_params: Any,
               i: jax.Array, key: jax.Array, image: jax.Array, scalars: jax.Array,
               actions: jax.Array, obs: Any) -> jax.Array:
    """Agent i's loss: its relaxed action, a straight-through Gumbel-softmax sample, replaces
    its buffer action in its critic."""
    num_agents = actions.shape[1]
    logits = nets.agents.model.apply(params, image, scalars[:, i], obs.position[:, i],
                                     obs.direction[:, i])
    relaxed = gumbel_softmax(key, logits, nets.hs.gumbel_temperature)  # [B, n]
    mine = (jnp.arange(num_agents) == i)[None, :, None]
    q = nets.critic.apply(critic_params, image, scalars,
                          jnp.where(mine, relaxed[:, None], actions), obs.position,
                          obs.direction)
    return -q.mean() + LOGIT_REG * jnp.mean(logits ** 2)


def targets_of(nets: Nets, state: MADDPGState, batch: replay.Transition, discount: jax.Array,
               key: jax.Array) -> jax.Array:
    """y [A, B] from the target actors' one-hot actions on s' (hard Gumbel-softmax samples, as
    openai/maddpg) and the target critics; `discount` [B] is gamma."""
    nxt = batch.next_obs
    next_image, next_scal = nxt.image, scalar_inputs(nxt, nets.agents.cfg)  # [B, A, F]
    next_logits = nets.agents.logits(state.target_actor_params, next_image,
                                     next_scal.swapaxes(0, 1), nxt.position.swapaxes(0, 1),
                                     nxt.direction.swapaxes(0, 1))  # [A, B, n]
    next_actions = gumbel_softmax(key, next_logits, nets.hs.gumbel_temperature, hard=True)
    next_q = critic_q(nets, state.target_critic_params, next_image, next_scal,
                      next_actions.swapaxes(0, 1), nxt)
    return critic_targets(batch.rewards.T, batch.terminated[None], next_q, discount[None])


def apply_grads(tx: optax.GradientTransformation, params: Any, grads: Any,
                opt_state: Any) -> tuple[Any, Any]:
    updates, opt_state = jax.vmap(tx.update)(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state


# ----- one gradient step -------------------------------------------------------------------------
def train_step(nets: Nets, config: TrainConfig, state: MADDPGState, buffer: replay.Buffer,
               key: jax.Array) -> tuple[MADDPGState, Metrics]:
    """Sample a batch; every critic, then every actor (with the critics just updated); Polyak."""
    k_sample, k_next, k_actor = jax.random.split(key, 3)
    batch = replay.sample(buffer, k_sample, config.maddpg.batch_size)
    discount = jnp.full((config.maddpg.batch_size,), nets.hs.gamma, jnp.float32)
    A, tau = state.obs.direction.shape[1], nets.hs.tau
    image, scal = batch.obs.image, scalar_inputs(batch.obs, nets.agents.cfg)  # [B, A, F]
    actions = jax.nn.one_hot(batch.actions, config.net.num_actions)  # [B, A, n]
    y = targets_of(nets, state, batch, discount, k_next)
    critic_grad = jax.vmap(jax.value_and_grad(functools.partial(critic_loss, nets), has_aux=True),
                           in_axes=(0, None, None, None, None, 0))
    (c_loss, q), c_grads = critic_grad(state.critic_params, image, scal, actions, batch.obs, y)
    critic_params, c_opt = apply_grads(nets.tx, state.critic_params, c_grads,
                                       state.critic_opt_state)
    actor_grad = jax.vmap(jax.value_and_grad(functools.partial(actor_loss, nets)),
                          in_axes=(0, 0, 0, 0, None, None, None, None))
    a_loss, a_grads = actor_grad(state.actor_params, critic_params, jnp.arange(A),
                                 jax.random.split(k_actor, A), image, scal, actions, batch.obs)
    actor_params, a_opt = apply_grads(nets.tx, state.actor_params, a_grads, state.actor_opt_state)
    state = state._replace(
        actor_params=actor_params, critic_params=critic_params,
        target_actor_params=polyak(state.target_actor_params, actor_params, tau),
        target_critic_params=polyak(state.target_critic_params, critic_params, tau),
        actor_opt_state=a_opt, critic_opt_state=c_opt, grad_steps=state.grad_steps + 1)
    return state, {"critic_loss": c_loss.mean(), "actor_loss": a_loss.mean(), "q_mean": q.mean()}


_LOSSES = ("critic_loss", "actor_loss", "q_mean")


def maddpg_update(nets: Nets, env: Any, config: TrainConfig, state: MADDPGState,
                  _: Any = None) -> tuple[MADDPGState, Metrics]:
    """Collect and store, then the update's gradient steps (skipped until the buffer holds a
    batch: their metrics are NaN)."""
    state, roll = collect_and_store(nets, env, config, state)
    buffer = state.buffer
    ready = buffer.size >= config.maddpg.batch_size
    nan_metrics = {k: jnp.float32(jnp.nan) for k in _LOSSES}

    def grad_step(st, key):
        return jax.lax.cond(ready, lambda: train_step(nets, config, st, buffer, key),
                            lambda: (st, nan_metrics))

    # The buffer stays out of the carry (it is only read here): no select copies it.
    key, k_train = jax.random.split(state.key)
    state, m = jax.lax.scan(grad_step, state._replace(key=key, buffer=None),
                            jax.random.split(k_train, gradient_steps_per_update(config)))
    state = state._replace(buffer=buffer)
    finite = jnp.isfinite(jnp.stack([m["critic_loss"], m["actor_loss"]])).all()
    metrics = {k: v.mean() for k, v in m.items()}
    metrics.update(roll, loss_finite=finite | ~ready)
    return state._replace(updates=state.updates + 1), metrics


def make_nets(config: TrainConfig, agents: FeedForwardAgents, hs: MADDPGSettings) -> Nets:
    """The actors `agents`, the critics and the optimiser of `hs` (traced or constant)."""
    return Nets(agents, CentralCritic(config.net), make_optimizer(hs.lr, hs.max_grad_norm), hs)


def make_maddpg(config: TrainConfig) -> Learner:
    config = config.validate()
    base_env = config.make_env()
    env = training_env(base_env)
    agents = FeedForwardAgents(config.net, base_env.num_agents)
    nets = make_nets(config, agents, settings(config))
    evaluate = make_evaluate(base_env, agents, config.eval_episodes)
    policy_params = lambda s: s.actor_params  # noqa: E731

    def update(state: MADDPGState, hp: HParams | None = None) -> tuple[MADDPGState, Metrics]:
        """One update; `hp`: traced settings."""
        return maddpg_update(make_nets(config, agents, settings(config, hp)), env, config, state)

    def chunk(state: MADDPGState, hp: HParams | None = None) -> tuple[MADDPGState, Metrics]:
        """`updates_per_chunk` updates and an evaluation; `hp`: traced settings."""
        state, metrics = run_chunk(lambda s, _: update(s, hp), evaluate, policy_params,
                                   config.updates_per_chunk, state, nan_mean=_LOSSES)
        nan = jnp.float32(jnp.nan)
        metrics.update(ja_bonus=nan, divergence=nan, shared_top_cell=nan, attention_entropy=nan,
                       grad_steps=state.grad_steps, buffer_size=state.buffer.size)
        return state, metrics

    return Learner(config=config, env=base_env, agents=agents,
                   init=functools.partial(init_state, nets, env, config), update=update,
                   chunk=chunk,
                   evaluate=evaluate, policy_params=policy_params)
