"""Independent recurrent PPO with the joint-attention bonus, as module-level pure functions.

One update, in the order `ppo_update` runs it:

1. `collect_trajectory`: a rollout `scan` of `rollout_len` steps over `num_envs`
   auto-resetting envs, storing the attention maps the policy produced;
2. `add_bonus`: env rewards plus beta * r_JA, from the stored maps (no network rerun);
3. `advantages`: GAE, bootstrapping time-outs from their final observation;
4. `run_epochs`: epochs of minibatches of whole sequences (nested `scan`s), each a step of
   Adam on `ppo_loss`.

`make_ppo(config)` wires them into a `Learner`. Agents share no parameters: parameters and
optimiser states are stacked on a leading agent axis and everything is vmapped over it. The
update is written for one device's share of the envs, under the "env" axis that
`jaxja.algos.env_split` binds (over one device too).
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import distrax
import jax
import jax.numpy as jnp
import optax

from jaxja.agents import bonus, mean_attention
from jaxja.agents.io import add_time, agent_major, shared_image
from jaxja.agents.policy import Agents, agents_in_axes
from jaxja.algos import env_split
from jaxja.algos.evaluation import make_evaluate
from jaxja.algos.experts import Experts, check_fits, per_agent, put_experts
from jaxja.algos.gae import gae
from jaxja.algos.hparams import HParams, PPOSettings, settings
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
    obs: Any  # [A, T, N, ...], the image once: [T, N, H, W, 3]
    starts: jax.Array  # [T, N]
    actions: jax.Array  # [A, T, N]
    log_probs: jax.Array
    values: jax.Array
    final_values: jax.Array  # [A, T, N] value of the final observation where truncated
    rewards: jax.Array  # [A, T, N] env rewards
    terminated: jax.Array  # [T, N]
    truncated: jax.Array
    done: jax.Array
    maps: Any  # [T, N, A, H, W] head-mean attention (the bonus's layout), or None
    episode_return: jax.Array  # [T] summed over agents and finished episodes
    episodes: jax.Array  # [T] finished episodes


class TrainRewards(NamedTuple):
    rewards: jax.Array  # [A, T, N] what PPO trains on
    ja_bonus: jax.Array  # mean r_JA (NaN without attention)
    divergence: jax.Array  # mean pairwise divergence (NaN without attention)
    shared_top_cell: jax.Array  # fraction of steps whose maps all peak on one cell (or NaN)
    attention_entropy: jax.Array  # mean entropy of a map, in nats (or NaN)
    beta: jax.Array


class Batch(NamedTuple):
    """Sequences to learn from: fields [A, T, N, ...] but carry0 [A, N, ...], starts [T, N]."""

    carry0: Any  # recurrent states before each sequence's first step
    obs: Any
    starts: jax.Array
    actions: jax.Array
    log_probs: jax.Array
    values: jax.Array
    advantages: jax.Array
    targets: jax.Array
    maps: Any = None  # [T, N, A, H, W] every agent's rollout maps (for bonus_grad_coef > 0)
    agent: Any = None  # int [A]: which agent each row of the other fields is


# Over agents; the episode starts and the rollout maps are shared.
_AGENT_AXES = Batch(carry0=0, obs=0, starts=None, actions=0, log_probs=0, values=0,
                    advantages=0, targets=0, maps=None, agent=0)


def init_state(env: Any, agents: Agents, tx: optax.GradientTransformation, num_envs: int,
               key: jax.Array, experts: Experts | None = None) -> PPOState:
    k_env, k_net, key = jax.random.split(key, 3)
    obs, env_state = jax.vmap(env.reset)(jax.random.split(k_env, num_envs))
    params = put_experts(experts, agents.init(k_net, agent_major(obs)))
    return PPOState(params=params, opt_state=per_agent(tx).init(params), env_state=env_state,
                    obs=obs, starts=jnp.ones((num_envs,), bool),
                    carry=agents.initial_carry(num_envs), key=key, env_steps=jnp.int32(0),
                    updates=jnp.int32(0))


# ----- 1. acting ---------------------------------------------------------------------------------
def _acting(agents: Agents, params: Any) -> Any:
    """The rollout's policy: every agent's step, sampled; out: (the carry after it, log-probs,
    values, maps), agent-major."""
    def policy(carry, obs, first, key):
        carry, logits, values, maps = agents.apply(params, carry, add_time(agent_major(obs)),
                                                   first[None])
        actions, log_probs = agents.sample(key, logits[:, 0])
        return carry, actions.T, (carry, log_probs, values[:, 0], maps)
    return policy


def _kept(agents: Agents, params: Any) -> Any:
    """What PPO keeps of a rollout step: a `Rollout` step (the image once, agent-major fields);
    a time-out bootstraps from its final observation, the value net run on it only on steps
    where some env timed out."""
    def keep(step: Trajectory) -> Rollout:
        carry, log_probs, values, maps = step.out
        A, N = values.shape

        def final_value():
            return agents.value(params, carry, add_time(agent_major(step.info["final_obs"])),
                                jnp.zeros((1, N), bool))[:, 0]

        final_values = jax.lax.cond(step.info["truncated"].any(), final_value,
                                    lambda: jnp.zeros((A, N)))
        episode_return, episodes = finished_episodes(step.info, step.done)
        return Rollout(obs=shared_image(step.obs), starts=step.first, actions=step.actions.T,
                       log_probs=log_probs, values=values, final_values=final_values,
                       rewards=step.reward.T, terminated=step.info["terminated"],
                       truncated=step.info["truncated"], done=step.done,
                       maps=None if maps is None else maps[:, 0].swapaxes(0, 1),
                       episode_return=episode_return, episodes=episodes)
    return keep


_PER_AGENT = ("actions", "log_probs", "values", "final_values", "rewards")


def collect_trajectory(env: Any, agents: Agents, num_steps: int,
                       state: PPOState) -> tuple[PPOState, Rollout]:
    """`num_steps` steps of every env (`jaxja_envs.rollout.rollout_from`): (the state after
    them, the trajectory: the agent axis first for the per-agent fields the loss is vmapped
    over; the image once, [T, N, ...], and the maps [T, N, A, H, W], as the bonus reads
    them)."""
    start = RolloutEnd(obs=state.obs, state=state.env_state, carry=state.carry,
                       first=state.starts, key=state.key)
    end, traj = rollout_from(env, _acting(agents, state.params), start, num_steps,
                             _kept(agents, state.params))
    agent_first = lambda x: x.swapaxes(0, 1)  # noqa: E731  [T, A, ...] -> [A, T, ...]
    traj = traj._replace(**{f: jax.tree.map(agent_first, getattr(traj, f)) for f in _PER_AGENT},
                         obs=jax.tree.map(agent_first, traj.obs._replace(image=None))._replace(
                             image=traj.obs.image))
    num_envs = state.starts.shape[0]
    return state._replace(env_state=end.state, obs=end.obs, starts=end.first, carry=end.carry,
                          key=end.key, env_steps=state.env_steps + num_steps * num_envs), traj


# ----- 2. the bonus ------------------------------------------------------------------------------
def add_bonus(config: TrainConfig, hs: PPOSettings, traj: Rollout,
              env_steps: jax.Array) -> TrainRewards:
    """Env rewards plus beta * r_JA for 'ja' (beta at `env_steps`); r_JA and the divergence
    are logged for 'attention' too."""
    if traj.maps is None:
        nan = jnp.float32(jnp.nan)
        return TrainRewards(traj.rewards, nan, nan, nan, nan, jnp.float32(0.0))
    per_step = traj.maps  # [T, N, A, H, W]
    r_ja = bonus.ja_bonus(per_step, config.divergence, config.aggregation,
                          config.clip_threshold).transpose(2, 0, 1)  # [A, T, N]
    div = bonus.mean_pairwise_divergence(per_step, config.divergence, config.clip_threshold)
    beta = bonus.beta_schedule(env_steps, hs.beta_max, hs.beta_warmup_steps)
    return TrainRewards(traj.rewards + beta * r_ja, r_ja.mean(), div.mean(),
                        bonus.shared_top_cell(per_step).mean(),
                        bonus.map_entropy(per_step).mean(), beta)


# ----- 3. advantages -----------------------------------------------------------------------------
def advantages(hs: PPOSettings, traj: Rollout, rewards: jax.Array,
               last_values: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(advantages, value targets) [A, T, N] by GAE; `last_values` [A, 1, N] is the value of
    the observation after the last step. A time-out bootstraps from its final observation."""
    next_values = jnp.concatenate([traj.values[:, 1:], last_values], axis=1)
    next_values = jnp.where(traj.truncated[None], traj.final_values, next_values)
    return jax.vmap(gae, in_axes=(0, 0, 0, None, None, None, None))(
        rewards, traj.values, next_values, traj.terminated, traj.done, hs.gamma,
        hs.gae_lambda)


# ----- 4. learning -------------------------------------------------------------------------------
def ppo_loss(model: Any, config: TrainConfig, hs: PPOSettings, params: Any,
             batch: Batch) -> tuple[jax.Array, Metrics]:
    """One agent's clipped PPO loss on `batch` (its fields without the agent axis)."""
    _, (logits, values, att) = model.apply(params, batch.carry0, batch.obs, batch.starts)
    dist = distrax.Categorical(logits=logits)
    log_probs = dist.log_prob(batch.actions)
    entropy = dist.entropy().mean()
    ratio = jnp.exp(log_probs - batch.log_probs)
    adv = batch.advantages
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    clipped = jnp.clip(ratio, 1 - hs.clip_eps, 1 + hs.clip_eps)
    pg_loss = -jnp.minimum(ratio * adv, clipped * adv).mean()
    old = batch.values
    v_clip = old + jnp.clip(values - old, -hs.clip_eps, hs.clip_eps)
    v_loss = 0.5 * jnp.maximum((values - batch.targets) ** 2,
                               (v_clip - batch.targets) ** 2).mean()
    loss = pg_loss + hs.vf_coef * v_loss - hs.ent_coef * entropy
    aux = {}
    if batch.maps is not None:  # the bonus's divergence, descended through the agent's attention
        div = bonus.divergence_to_others(mean_attention(att), batch.maps, batch.agent,
                                         config.divergence, config.clip_threshold).mean()
        loss = loss + config.bonus_grad_coef * div
        aux["attention_loss"] = div
    aux |= {"policy_loss": pg_loss, "value_loss": v_loss, "entropy": entropy,
           "approx_kl": ((ratio - 1) - jnp.log(ratio)).mean(),
           "clip_frac": (jnp.abs(ratio - 1) > hs.clip_eps).mean(), "loss": loss}
    return loss, aux


def loss_grads(model: Any, config: TrainConfig, hs: PPOSettings, params: Any,
               batch: Batch) -> tuple[Any, Metrics]:
    """Every agent's gradient of `ppo_loss` (stacked params, batch fields [A, ...])."""
    grad = jax.grad(functools.partial(ppo_loss, model, config, hs), has_aux=True)
    obs, obs_axes = agents_in_axes(batch.obs)
    return jax.vmap(grad, in_axes=(0, _AGENT_AXES._replace(obs=obs_axes)))(
        params, batch._replace(obs=obs))


def select_envs(batch: Batch, idx: jax.Array) -> Batch:
    """The sequences of envs `idx`."""
    pick = lambda x: jnp.take(x, idx, axis=2)  # noqa: E731  [A, T, N, ...]
    obs = jax.tree.map(pick, batch.obs._replace(image=None))._replace(
        image=jnp.take(batch.obs.image, idx, axis=1))  # the image once: [T, N, ...]
    return Batch(carry0=jax.tree.map(lambda x: jnp.take(x, idx, axis=1), batch.carry0),
                 obs=obs, starts=batch.starts[:, idx],
                 actions=pick(batch.actions), log_probs=pick(batch.log_probs),
                 values=pick(batch.values), advantages=pick(batch.advantages),
                 targets=pick(batch.targets),
                 maps=None if batch.maps is None else jnp.take(batch.maps, idx, axis=1),
                 agent=batch.agent)


def run_epochs(model: Any, tx: optax.GradientTransformation, config: TrainConfig,
               hs: PPOSettings, params: Any, opt_state: Any, data: Batch,
               key: jax.Array) -> tuple[Any, Any, Metrics]:
    """`num_epochs` passes over the envs' sequences in `num_minibatches` random minibatches,
    one step of `tx` (over the stacked agents: `per_agent`) each; the loss terms come out
    stacked [epochs, minibatches]. Under the "env" axis (`jaxja.algos.env_split`): `data` is
    one device's envs and the gradients are averaged over the devices."""
    num_envs = data.starts.shape[1]
    mb = num_envs // config.num_minibatches

    def minibatch(carry, idx):
        params, opt_state = carry
        grads, aux = loss_grads(model, config, hs, params, select_envs(data, idx))
        grads = jax.lax.pmean(grads, env_split.ENV_AXIS)
        updates, opt_state = tx.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), aux

    def epoch(carry, key):
        perm = jax.random.permutation(key, num_envs).reshape(config.num_minibatches, mb)
        return jax.lax.scan(minibatch, carry, perm)

    (params, opt_state), aux = jax.lax.scan(epoch, (params, opt_state),
                                            jax.random.split(key, config.num_epochs))
    return params, opt_state, aux


def ppo_update(env: Any, agents: Agents, tx: optax.GradientTransformation, config: TrainConfig,
               hs: PPOSettings, state: PPOState, _: Any = None,
               experts: Experts | None = None) -> tuple[PPOState, Metrics]:
    """One update of one device's envs, under the "env" axis (`jaxja.algos.env_split`; of
    size 1 when unsplit): collect, add the bonus, advantages, epochs of minibatches of `tx`
    (one agent's optimiser; experts' rows are held, `per_agent`)."""
    start = state
    state = state._replace(key=env_split.device_key(state.key))  # each device its own draws
    state, traj = collect_trajectory(env, agents, config.rollout_len, state)
    taken = jax.lax.psum(state.env_steps - start.env_steps, env_split.ENV_AXIS)  # all devices'
    state = state._replace(env_steps=start.env_steps + taken)
    train = add_bonus(config, hs, traj, start.env_steps)
    last_values = agents.value(state.params, state.carry, add_time(agent_major(state.obs)),
                               state.starts[None])
    adv, targets = advantages(hs, traj, train.rewards, last_values)
    data = Batch(carry0=start.carry, obs=traj.obs, starts=traj.starts, actions=traj.actions,
                 log_probs=traj.log_probs, values=traj.values, advantages=adv, targets=targets,
                 maps=traj.maps if config.bonus_grad_coef > 0 else None,
                 agent=jnp.arange(agents.num_agents))
    key, k_epochs = jax.random.split(state.key)
    stacked = per_agent(tx, None if experts is None else experts.frozen)
    params, opt_state, aux = run_epochs(agents.model, stacked, config, hs, state.params,
                                        state.opt_state, data, k_epochs)
    metrics = {k: v.mean() for k, v in aux.items()}
    finite = jnp.isfinite(jnp.stack([aux["loss"].sum(), aux["value_loss"].sum()])).all()
    metrics.update(train_return_sum=traj.episode_return.sum(),
                   train_episodes=traj.episodes.sum(), ja_bonus=train.ja_bonus,
                   divergence=train.divergence, shared_top_cell=train.shared_top_cell,
                   attention_entropy=train.attention_entropy,
                   beta=train.beta,
                   env_reward=traj.rewards.sum(0).mean(), loss_finite=finite,
                   reward_finite=jnp.isfinite(traj.rewards).all())
    metrics = env_split.reduce_metrics(metrics)
    state = state._replace(params=params, opt_state=opt_state, key=env_split.first_device(key),
                           updates=state.updates + 1)
    return state, metrics


def ppo_optimizer(hs: PPOSettings) -> optax.GradientTransformation:
    """Adam with eps 1e-5 (PPO's usual choice) after gradient clipping."""
    return make_optimizer(hs.lr, hs.max_grad_norm, eps=1e-5)


def make_ppo(config: TrainConfig, mesh: Any = None, experts: Experts | None = None) -> Learner:
    """The PPO learner; its updates split each seed's envs over the "env" axis of `mesh`
    (default: the first env_devices local devices; one device: unsplit). `experts`: frozen
    agents, whose rows are held through every update."""
    config = config.validate()
    base_env = config.make_env()
    env = training_env(base_env)
    agents = Agents(config.net, base_env.num_agents, attention=config.method != "ippo")
    tx = ppo_optimizer(settings(config))
    init = functools.partial(init_state, env, agents, tx, config.num_envs)
    if experts is not None:  # tracing the init costs ~0.5 s: only here
        check_fits(experts, jax.eval_shape(init, jax.random.PRNGKey(0)).params)
    evaluate = make_evaluate(base_env, agents, config.eval_episodes, config.divergence,
                             config.aggregation, config.clip_threshold)
    policy_params = lambda s: s.params  # noqa: E731

    def update(state: PPOState, hp: HParams | None = None) -> tuple[PPOState, Metrics]:
        """One update of the whole state; `hp`: traced settings."""
        hs = settings(config, hp)
        local = functools.partial(ppo_update, env, agents, ppo_optimizer(hs), config, hs,
                                  experts=experts)
        # the mesh made here, not before: a learner is also made to evaluate a split run
        return env_split.split_envs(local, mesh or env_split.run_mesh(1, config.env_devices))(
            state)

    def chunk(state: PPOState, hp: HParams | None = None) -> tuple[PPOState, Metrics]:
        """`updates_per_chunk` updates and an evaluation; `hp`: traced settings."""
        return run_chunk(lambda s, _: update(s, hp), evaluate, policy_params,
                         config.updates_per_chunk, state,
                         nan_mean=("ja_bonus", "divergence", "shared_top_cell",
                                   "attention_entropy"))

    return Learner(config=config, env=base_env, agents=agents,
                   init=functools.partial(init, experts=experts), update=update,
                   chunk=chunk, evaluate=evaluate, policy_params=policy_params)
