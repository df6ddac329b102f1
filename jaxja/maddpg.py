"""MADDPG (Lowe et al., 2017) for discrete actions: the paper's centralised-critic baseline.

`make_maddpg(config)` returns the same `Learner` as PPO (`init(key) -> state`,
`chunk(state) -> (state, metrics)`), compiled end to end and vmappable over seeds.

* Actors: the IPPO torso without its LSTM (`jaxja.nets.feedforward.Actor`), one per agent,
  parameters stacked on a leading agent axis. Discrete actions go through the Gumbel-softmax
  relaxation, straight-through (hard one-hot forward, soft gradient), at temperature
  `maddpg_gumbel_temperature`; acting samples it (= a sample of softmax(logits)); greedy
  evaluation takes the argmax.
* Critics: one per agent (`CentralCritic`), fed the shared image once, every agent's scalar
  inputs and every agent's action vector.
  Critic loss: (Q_i(s, a) - y_i)^2, y_i = r_i + gamma (1 - terminated) Q'_i(s', a'), where a'_j
  is a hard Gumbel-softmax sample of target actor j on s' and a the buffer's one-hot actions.
  Time-outs bootstrap from their final observation (stored as s'); terminations do not.
  Actor loss: -Q_i(s, a_1..a_i(relaxed)..a_A) + 1e-3 mean(logits^2) (openai/maddpg's logit
  regulariser), the other agents' actions from the buffer, with the critic just updated.
* Targets: Polyak averaging after every gradient step, target <- (1 - tau) target + tau online.
* Replay: `jaxja.replay`, a ring buffer of the last `maddpg_buffer_episodes * max_steps` steps.
* Schedule: an update is `rollout_len` vectorised steps of `num_envs` envs (exploring, written
  to the buffer), then `max(1, steps_per_update // maddpg_train_every)` gradient steps (each:
  every critic, then every actor, vmapped over agents), skipped until the buffer holds a batch.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

import jaxja_envs
from jaxja import replay
from jaxja.agents_io import agent_major
from jaxja.config import TrainConfig
from jaxja.evaluation import make_evaluate
from jaxja.nets.agents import scalar_inputs
from jaxja.nets.feedforward import Actor, CentralCritic
from jaxja.ppo import Learner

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
                   gamma: float) -> jax.Array:
    """y = r + gamma * (1 - terminated) * Q'(s', a'); terminated broadcasts over agents."""
    return rewards + gamma * (1.0 - terminated.astype(rewards.dtype)) * next_q


def polyak(target: Any, online: Any, tau: float) -> Any:
    """target <- (1 - tau) * target + tau * online, leaf by leaf."""
    return jax.tree.map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)


def entropy(logits: jax.Array) -> jax.Array:
    logp = jax.nn.log_softmax(logits, -1)
    return -(jnp.exp(logp) * logp).sum(-1)


# ----- agents ------------------------------------------------------------------------------------
class FeedForwardAgents:
    """A actors with stacked parameters, applied as one batched call; the evaluation interface."""

    has_attention = False

    def __init__(self, net_cfg: Any, num_agents: int):
        self.cfg = net_cfg.validate()
        self.model = Actor(net_cfg)
        self.num_agents = num_agents

    def init(self, key: jax.Array, image: jax.Array, scalars: jax.Array) -> Any:
        """image [B, H, W, 3], scalars [A, B, F] -> parameters stacked over agents."""
        keys = jax.random.split(key, self.num_agents)
        return jax.vmap(self.model.init, in_axes=(0, None, 0))(keys, image, scalars)

    def logits(self, params: Any, image: jax.Array, scalars: jax.Array) -> jax.Array:
        """image [B, H, W, 3] (shared), scalars [A, B, F] -> logits [A, B, n_actions]."""
        return jax.vmap(self.model.apply, in_axes=(0, None, 0))(params, image, scalars)

    def initial_carry(self, batch: int) -> tuple:
        return ()

    def act_greedy(self, params: Any, carry: Any, obs_a: Any, starts: jax.Array):
        """obs_a agent-major [A, N, ...] -> ((), actions int32[A, N], None)."""
        logits = self.logits(params, obs_a.image[0], scalar_inputs(obs_a))
        return carry, jnp.argmax(logits, -1).astype(jnp.int32), None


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


def make_optimizer(config: TrainConfig) -> optax.GradientTransformation:
    return optax.chain(optax.clip_by_global_norm(config.max_grad_norm),
                       optax.adam(config.maddpg_lr))


def gradient_steps_per_update(config: TrainConfig) -> int:
    """One gradient step every `maddpg_train_every` env steps, at least one per update."""
    return max(1, config.steps_per_update // config.maddpg_train_every)


def make_maddpg(config: TrainConfig) -> Learner:
    config = config.validate()
    base_env = config.make_env()
    env = jaxja_envs.EpisodeStats(jaxja_envs.AutoReset(base_env))
    A, N, T = base_env.num_agents, config.num_envs, config.rollout_len
    B, n_act = config.maddpg_batch_size, config.net.num_actions
    G = gradient_steps_per_update(config)
    capacity = config.maddpg_buffer_episodes * base_env.max_steps
    gamma, tau, temp = config.gamma, config.maddpg_tau, config.maddpg_gumbel_temperature
    agents = FeedForwardAgents(config.net, A)
    critic = CentralCritic(config.net)
    tx = make_optimizer(config)
    evaluate = make_evaluate(base_env, agents, config.eval_episodes)

    def actor_logits(params, obs_a):
        return agents.logits(params, obs_a.image[0], scalar_inputs(obs_a))

    def critic_q(params, image, scalars, actions):
        """Stacked critics [A] on a shared input: image [B, ...], scalars [B, A, F],
        actions [B, A, n] or per critic [A, B, A, n] (then vmapped too)."""
        axis = 0 if actions.ndim == 4 else None
        return jax.vmap(critic.apply, in_axes=(0, None, None, axis))(
            params, image, scalars, actions)

    def init(key: jax.Array) -> MADDPGState:
        k_env, k_actor, k_critic, key = jax.random.split(key, 4)
        obs, env_state = jax.vmap(env.reset)(jax.random.split(k_env, N))
        obs_a = agent_major(obs)
        image, scal = obs_a.image[0], scalar_inputs(obs_a)  # [N, ...], [A, N, F]
        actor_params = agents.init(k_actor, image, scal)
        critic_params = jax.vmap(critic.init, in_axes=(0, None, None, None))(
            jax.random.split(k_critic, A), image, scal.swapaxes(0, 1),
            jnp.zeros((N, A, n_act)))
        example = replay.make_transitions(
            obs, jnp.zeros((N, A), jnp.int32), jnp.zeros((N, A)),
            {"final_obs": obs, "terminated": jnp.zeros((N,), bool)})
        buffer = replay.init(capacity, jax.tree.map(lambda x: x[0], example))
        return MADDPGState(
            actor_params=actor_params, critic_params=critic_params,
            target_actor_params=actor_params, target_critic_params=critic_params,
            actor_opt_state=jax.vmap(tx.init)(actor_params),
            critic_opt_state=jax.vmap(tx.init)(critic_params), buffer=buffer,
            env_state=env_state, obs=obs, key=key, env_steps=jnp.int32(0),
            updates=jnp.int32(0), grad_steps=jnp.int32(0))

    # ----- acting ------------------------------------------------------------------------------
    def rollout(state: MADDPGState) -> tuple[MADDPGState, dict[str, jax.Array]]:
        def step(st: MADDPGState, _):
            key, k_act, k_env = jax.random.split(st.key, 3)
            logits = actor_logits(st.actor_params, agent_major(st.obs))  # [A, N, n]
            actions = jnp.argmax(gumbel_softmax(k_act, logits, temp), -1).astype(jnp.int32)
            obs, env_state, reward, done, info = jax.vmap(env.step)(
                jax.random.split(k_env, N), st.env_state, actions.T)
            trans = replay.make_transitions(st.obs, actions.T, reward, info)
            ep = info["episode"]
            out = (trans, (ep["returns"].sum(-1) * done).sum(), done.sum(),
                   entropy(logits).mean())
            return st._replace(env_state=env_state, obs=obs, key=key), out

        # The buffer stays out of the scan's carry; the T * N transitions go in at once.
        buffer = state.buffer
        state, (trans, ep_return, episodes, ent) = jax.lax.scan(
            step, state._replace(buffer=None), None, length=T)
        trans = jax.tree.map(lambda x: x.reshape((T * N,) + x.shape[2:]), trans)
        state = state._replace(buffer=replay.add(buffer, trans),
                               env_steps=state.env_steps + T * N)
        return state, {"train_return_sum": ep_return.sum(), "train_episodes": episodes.sum(),
                       "entropy": ent.mean()}

    # ----- learning ----------------------------------------------------------------------------
    def critic_loss(params, image, scalars, actions, y):
        q = critic.apply(params, image, scalars, actions)
        return jnp.mean((q - y) ** 2), q

    def actor_loss(params, critic_params, i, key, image, scalars, actions):
        """Agent i's loss: its relaxed action replaces its buffer action in its critic."""
        logits = agents.model.apply(params, image, scalars[:, i])
        relaxed = gumbel_softmax(key, logits, temp)  # [B, n]
        mine = (jnp.arange(A) == i)[None, :, None]
        q = critic.apply(critic_params, image, scalars, jnp.where(mine, relaxed[:, None],
                                                                  actions))
        return -q.mean() + LOGIT_REG * jnp.mean(logits ** 2)

    critic_grad = jax.vmap(jax.value_and_grad(critic_loss, has_aux=True),
                           in_axes=(0, None, None, None, 0))
    actor_grad = jax.vmap(jax.value_and_grad(actor_loss),
                          in_axes=(0, 0, 0, 0, None, None, None))

    def train_step(st: MADDPGState, buffer: replay.Buffer, key: jax.Array):
        k_sample, k_next, k_actor = jax.random.split(key, 3)
        batch = replay.sample(buffer, k_sample, B)
        image, next_image = batch.obs.image, batch.next_obs.image
        scal, next_scal = scalar_inputs(batch.obs), scalar_inputs(batch.next_obs)  # [B, A, F]
        actions = jax.nn.one_hot(batch.actions, n_act)  # [B, A, n]

        next_logits = agents.logits(st.target_actor_params, next_image,
                                    next_scal.swapaxes(0, 1))  # [A, B, n]
        next_actions = gumbel_softmax(k_next, next_logits, temp).swapaxes(0, 1)
        next_q = critic_q(st.target_critic_params, next_image, next_scal, next_actions)
        y = critic_targets(batch.rewards.T, batch.terminated[None], next_q, gamma)  # [A, B]
        (c_loss, q), c_grads = critic_grad(st.critic_params, image, scal, actions, y)
        c_updates, c_opt = jax.vmap(tx.update)(c_grads, st.critic_opt_state, st.critic_params)
        critic_params = optax.apply_updates(st.critic_params, c_updates)

        a_loss, a_grads = actor_grad(st.actor_params, critic_params, jnp.arange(A),
                                     jax.random.split(k_actor, A), image, scal, actions)
        a_updates, a_opt = jax.vmap(tx.update)(a_grads, st.actor_opt_state, st.actor_params)
        actor_params = optax.apply_updates(st.actor_params, a_updates)

        st = st._replace(
            actor_params=actor_params, critic_params=critic_params,
            target_actor_params=polyak(st.target_actor_params, actor_params, tau),
            target_critic_params=polyak(st.target_critic_params, critic_params, tau),
            actor_opt_state=a_opt, critic_opt_state=c_opt, grad_steps=st.grad_steps + 1)
        return st, {"critic_loss": c_loss.mean(), "actor_loss": a_loss.mean(),
                    "q_mean": q.mean()}

    nan_metrics = {k: jnp.float32(jnp.nan) for k in ("critic_loss", "actor_loss", "q_mean")}

    def update(state: MADDPGState, _):
        state, roll = rollout(state)
        buffer = state.buffer
        ready = buffer.size >= B  # learning starts once the buffer holds a batch

        def grad_step(st, key):
            return jax.lax.cond(ready, lambda: train_step(st, buffer, key),
                                lambda: (st, nan_metrics))

        # The buffer stays out of the carry (it is only read here): no select copies it.
        key, k_train = jax.random.split(state.key)
        state, m = jax.lax.scan(grad_step, state._replace(key=key, buffer=None),
                                jax.random.split(k_train, G))
        state = state._replace(buffer=buffer)
        finite = jnp.isfinite(jnp.stack([m["critic_loss"], m["actor_loss"]])).all()
        metrics = {k: v.mean() for k, v in m.items()}  # NaN where the steps were skipped
        metrics.update(roll, loss_finite=finite | ~ready)
        return state._replace(updates=state.updates + 1), metrics

    def chunk(state: MADDPGState) -> tuple[MADDPGState, dict[str, jax.Array]]:
        first_update = state.updates
        state, m = jax.lax.scan(update, state, None, length=config.updates_per_chunk)
        bad = ~m["loss_finite"]
        key, k_eval = jax.random.split(state.key)
        metrics = {k: jnp.nanmean(m[k]) for k in ("critic_loss", "actor_loss", "q_mean")}
        metrics["entropy"] = m["entropy"].mean()
        metrics["train_return"] = m["train_return_sum"].sum() / jnp.maximum(
            m["train_episodes"].sum(), 1)
        metrics["train_episodes"] = m["train_episodes"].sum()
        metrics["ja_bonus"] = metrics["divergence"] = jnp.float32(jnp.nan)
        metrics["first_nonfinite_update"] = jnp.where(
            bad.any(), first_update + jnp.argmax(bad), -1)
        metrics["grad_steps"] = state.grad_steps
        metrics["buffer_size"] = state.buffer.size
        metrics.update(evaluate(state.actor_params, k_eval))
        metrics["env_steps"] = state.env_steps
        return state._replace(key=key), metrics

    return Learner(config=config, env=base_env, agents=agents, init=init, chunk=chunk,
                   evaluate=evaluate, policy_params=lambda s: s.actor_params)
