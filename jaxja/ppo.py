"""Independent recurrent PPO with the joint-attention bonus, as pure functions.

`make_ppo(config)` returns a `Learner`: `init(key) -> state` and `chunk(state) ->
(state, metrics)`, which runs `config.updates_per_chunk` updates and one greedy evaluation.
Each update: a rollout `scan` of `rollout_len` steps over `num_envs` auto-resetting envs, the
joint-attention bonus from the stored attention maps (no network rerun), GAE, then epochs and
minibatches of whole sequences as nested `scan`s. Agents share no parameters: parameters and
optimiser states are stacked on a leading agent axis and everything is vmapped over it.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import distrax
import jax
import jax.numpy as jnp
import optax

import jaxja_envs
from jaxja import bonus
from jaxja.agents_io import add_time, agent_major
from jaxja.config import TrainConfig
from jaxja.evaluation import make_evaluate
from jaxja.gae import gae
from jaxja.policy import Agents


class PPOState(NamedTuple):
    params: Any  # stacked per agent
    opt_state: Any  # stacked per agent
    env_state: Any  # [N] EpisodeStats(AutoReset(env)) states
    obs: Any  # [N, A, ...] the current observation
    starts: jax.Array  # [N] the current observation begins an episode
    carry: Any  # [A, N, lstm] recurrent states before the current observation
    key: jax.Array
    env_steps: jax.Array  # int32, env steps taken (per env batch: steps x num_envs)
    updates: jax.Array  # int32


class Rollout(NamedTuple):
    obs: Any  # [A, T, N, ...]
    starts: jax.Array  # [T, N]
    actions: jax.Array  # [A, T, N]
    log_probs: jax.Array
    values: jax.Array
    final_values: jax.Array  # [A, T, N] value of the final observation where truncated
    rewards: jax.Array  # [A, T, N] env rewards
    terminated: jax.Array  # [T, N]
    truncated: jax.Array
    done: jax.Array
    maps: Any  # [A, T, N, H, W] head-mean attention, or None
    episode_return: jax.Array  # [T] summed over agents and finished episodes
    episodes: jax.Array  # [T] finished episodes


class Learner(NamedTuple):
    config: TrainConfig
    env: Any
    agents: Any
    init: Any
    chunk: Any
    evaluate: Any
    policy_params: Any  # state -> the parameters greedy evaluation uses
    parts: dict = {}  # the learner's inner functions, for tests and notebooks


def make_optimizer(config: TrainConfig) -> optax.GradientTransformation:
    return optax.chain(optax.clip_by_global_norm(config.max_grad_norm),
                       optax.adam(config.lr, eps=1e-5))


def make_ppo(config: TrainConfig) -> Learner:
    config = config.validate()
    base_env = config.make_env()
    env = jaxja_envs.EpisodeStats(jaxja_envs.AutoReset(base_env))
    A, N, T = base_env.num_agents, config.num_envs, config.rollout_len
    agents = Agents(config.method, config.net, A)
    tx = make_optimizer(config)
    evaluate = make_evaluate(base_env, agents, config.eval_episodes, config.divergence,
                             config.aggregation, config.clip_threshold)

    def init(key: jax.Array) -> PPOState:
        k_env, k_net, key = jax.random.split(key, 3)
        obs, env_state = jax.vmap(env.reset)(jax.random.split(k_env, N))
        params = agents.init(k_net, agent_major(obs))
        return PPOState(params=params, opt_state=jax.vmap(tx.init)(params),
                        env_state=env_state, obs=obs, starts=jnp.ones((N,), bool),
                        carry=agents.initial_carry(N), key=key,
                        env_steps=jnp.int32(0), updates=jnp.int32(0))

    # ----- acting ------------------------------------------------------------------------------
    def rollout(state: PPOState) -> tuple[PPOState, Rollout]:
        def step(st: PPOState, _):
            key, k_act, k_env = jax.random.split(st.key, 3)
            obs_a = agent_major(st.obs)
            carry, logits, values, maps = agents.apply(st.params, st.carry, add_time(obs_a),
                                                       st.starts[None])
            actions, log_probs = agents.sample(k_act, logits[:, 0])
            obs, env_state, reward, done, info = jax.vmap(env.step)(
                jax.random.split(k_env, N), st.env_state, actions.T)

            # A time-out bootstraps from its final observation; the value net is run on it
            # only on steps where some env timed out.
            def final_value():
                return agents.value(st.params, carry, add_time(agent_major(info["final_obs"])),
                                    jnp.zeros((1, N), bool))[:, 0]

            final_values = jax.lax.cond(info["truncated"].any(), final_value,
                                        lambda: jnp.zeros((A, N)))
            ep = info["episode"]
            out = Rollout(obs=obs_a, starts=st.starts, actions=actions, log_probs=log_probs,
                          values=values[:, 0], final_values=final_values, rewards=reward.T,
                          terminated=info["terminated"], truncated=info["truncated"],
                          done=done, maps=None if maps is None else maps[:, 0],
                          episode_return=(ep["returns"].sum(-1) * done).sum(),
                          episodes=done.sum())
            st = st._replace(env_state=env_state, obs=obs, starts=done, carry=carry, key=key)
            return st, out

        start = state
        state, traj = jax.lax.scan(step, state, None, length=T)
        # scan stacks time first: put the agent axis first for the per-agent fields.
        traj = traj._replace(**{f: jax.tree.map(lambda x: x.swapaxes(0, 1), getattr(traj, f))
                                for f in ("obs", "actions", "log_probs", "values",
                                          "final_values", "rewards", "maps")})
        state = state._replace(env_steps=state.env_steps + T * N)
        return start, state, traj

    # ----- learning ----------------------------------------------------------------------------
    def train_rewards(traj: Rollout, env_steps: jax.Array):
        """Env rewards plus beta * r_JA for 'ja'; r_JA and the divergence for logging."""
        if traj.maps is None:
            nan = jnp.float32(jnp.nan)
            return traj.rewards, nan, nan, jnp.float32(0.0)
        per_step = traj.maps.transpose(1, 2, 0, 3, 4)  # [T, N, A, H, W]
        r_ja = bonus.ja_bonus(per_step, config.divergence, config.aggregation,
                              config.clip_threshold).transpose(2, 0, 1)  # [A, T, N]
        div = bonus.mean_pairwise_divergence(per_step, config.divergence,
                                             config.clip_threshold)
        beta = bonus.beta_schedule(env_steps, config.beta_max, config.beta_warmup_steps)
        beta = beta if config.method == "ja" else jnp.float32(0.0)
        return traj.rewards + beta * r_ja, r_ja.mean(), div.mean(), beta

    def loss_fn(params, carry0, obs, starts, actions, old_log_probs, old_values, adv, targets):
        _, (logits, values, _) = agents.model.apply(params, carry0, obs, starts)
        dist = distrax.Categorical(logits=logits)
        log_probs = dist.log_prob(actions)
        entropy = dist.entropy().mean()
        ratio = jnp.exp(log_probs - old_log_probs)
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        clipped = jnp.clip(ratio, 1 - config.clip_eps, 1 + config.clip_eps)
        pg_loss = -jnp.minimum(ratio * adv, clipped * adv).mean()
        v_clip = old_values + jnp.clip(values - old_values, -config.clip_eps, config.clip_eps)
        v_loss = 0.5 * jnp.maximum((values - targets) ** 2, (v_clip - targets) ** 2).mean()
        loss = pg_loss + config.vf_coef * v_loss - config.ent_coef * entropy
        aux = {"policy_loss": pg_loss, "value_loss": v_loss, "entropy": entropy,
               "approx_kl": ((ratio - 1) - jnp.log(ratio)).mean(),
               "clip_frac": (jnp.abs(ratio - 1) > config.clip_eps).mean(), "loss": loss}
        return loss, aux

    # Over agents; the episode starts are shared.
    grad_fn = jax.vmap(jax.grad(loss_fn, has_aux=True), in_axes=(0, 0, 0, None, 0, 0, 0, 0, 0))

    def update(state: PPOState, _):
        start, state, traj = rollout(state)
        rewards, r_ja, div, beta = train_rewards(traj, start.env_steps)
        last_values = agents.value(state.params, state.carry, add_time(agent_major(state.obs)),
                                   state.starts[None])
        next_values = jnp.concatenate([traj.values[:, 1:], last_values], axis=1)
        next_values = jnp.where(traj.truncated[None], traj.final_values, next_values)
        adv, targets = jax.vmap(gae, in_axes=(0, 0, 0, None, None, None, None))(
            rewards, traj.values, next_values, traj.terminated, traj.done, config.gamma,
            config.gae_lambda)
        data = (start.carry, traj.obs, traj.actions, traj.log_probs, traj.values, adv,
                targets)
        mb = N // config.num_minibatches

        def epoch(carry, key):
            params, opt_state = carry
            perm = jax.random.permutation(key, N).reshape(config.num_minibatches, mb)

            def minibatch(carry, idx):
                params, opt_state = carry
                carry0, obs, actions, logp, values, a, tg = data
                pick = lambda x: jnp.take(x, idx, axis=2)  # noqa: E731  [A, T, N, ...]
                grads, aux = grad_fn(
                    params, jax.tree.map(lambda x: jnp.take(x, idx, axis=1), carry0),
                    jax.tree.map(pick, obs), traj.starts[:, idx], pick(actions), pick(logp),
                    pick(values), pick(a), pick(tg))
                updates, opt_state = jax.vmap(tx.update)(grads, opt_state, params)
                return (optax.apply_updates(params, updates), opt_state), aux

            return jax.lax.scan(minibatch, (params, opt_state), perm)

        key, k_epochs = jax.random.split(state.key)
        (params, opt_state), aux = jax.lax.scan(
            epoch, (state.params, state.opt_state), jax.random.split(k_epochs, config.num_epochs))
        metrics = {k: v.mean() for k, v in aux.items()}
        metrics.update(train_return_sum=traj.episode_return.sum(), train_episodes=traj.episodes
                       .sum(), ja_bonus=r_ja, divergence=div, beta=beta,
                       env_reward=traj.rewards.sum(0).mean(),
                       loss_finite=jnp.isfinite(jnp.stack([aux["loss"].sum(),
                                                           aux["value_loss"].sum()])).all())
        state = state._replace(params=params, opt_state=opt_state, key=key,
                               updates=state.updates + 1)
        return state, metrics

    def chunk(state: PPOState) -> tuple[PPOState, dict[str, jax.Array]]:
        first_update = state.updates
        state, m = jax.lax.scan(update, state, None, length=config.updates_per_chunk)
        bad = ~m["loss_finite"]
        key, k_eval = jax.random.split(state.key)
        metrics = {k: jnp.nanmean(v) if k in ("ja_bonus", "divergence") else v.mean()
                   for k, v in m.items() if k not in ("train_return_sum", "train_episodes",
                                                      "loss_finite")}
        metrics["train_return"] = m["train_return_sum"].sum() / jnp.maximum(
            m["train_episodes"].sum(), 1)
        metrics["train_episodes"] = m["train_episodes"].sum()
        metrics["first_nonfinite_update"] = jnp.where(
            bad.any(), first_update + jnp.argmax(bad), -1)
        metrics.update(evaluate(state.params, k_eval))
        metrics["env_steps"] = state.env_steps
        return state._replace(key=key), metrics

    return Learner(config=config, env=base_env, agents=agents, init=init, chunk=chunk,
                   evaluate=evaluate, policy_params=lambda s: s.params,
                   parts=dict(rollout=rollout, update=update, train_rewards=train_rewards,
                              grad=grad_fn, loss=loss_fn))
