"""Where one PPO update's time goes, part by part (the table in bench/README.md).

    python bench/profile_update.py                       # small and paper configs, ja
    python bench/profile_update.py --configs small --method attention

Each part of `jaxja.algos.ppo.ppo_update` is jitted on its own, on the inputs the update gives it,
and timed as the best of --repeats calls after a warm-up:

* rollout: `collect_trajectory` (rollout_len steps of the policy and the envs);
* bonus: `add_bonus` (r_JA from the stored maps);
* bootstrap + GAE: the value of the last observation and `advantages`;
* forward: the loss of one minibatch (`ppo_loss` for every agent, vmapped);
* forward + backward: `loss_grads` on one minibatch;
* Adam: `tx.update` + `apply_updates` over the stacked parameters, on one gradient;
* epochs: the whole `run_epochs` (num_epochs x num_minibatches gradient steps);
* update: the whole `ppo_update`.
The conv encoder's share of a forward is the network run with rollout_len 1 (time scan of
one step) subtracted from the full one: printed as "time scan (recurrent part)".
Writes bench/results/profile_update.json.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import time
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from machine import machine  # bench/machine.py (scripts run from bench/)
from train_throughput import CONFIGS, make_config, matmul_gflops

from jaxja.agents.io import add_time, agent_major
from jaxja.agents.policy import agents_in_axes
from jaxja.algos.env_split import unsplit
from jaxja.algos.experts import per_agent
from jaxja.algos.hparams import settings
from jaxja.algos.ppo import (
    Batch,
    add_bonus,
    advantages,
    collect_trajectory,
    loss_grads,
    make_ppo,
    ppo_loss,
    ppo_optimizer,
    run_epochs,
    select_envs,
)
from jaxja.config.compiler import jit

RESULTS = Path(__file__).parent / "results" / "profile_update.json"


def best_of(fn, args, repeats: int) -> float:
    jax.block_until_ready(fn(*args))
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best


class UpdateInputs(NamedTuple):
    """What the parts of one update read: made by running the update's own pieces once."""

    cfg: Any
    learner: Any
    env: Any  # the auto-resetting training env
    state: Any
    after: Any  # the state after the rollout
    traj: Any
    rewards: Any
    data: Batch  # the whole update's batch
    minibatch: Batch  # its first minibatch
    bootstrap_gae: Any  # (state after, traj, rewards) -> (advantages, targets)


def update_inputs(name: str, method: str) -> UpdateInputs:
    """The `name` config's learner, a fresh state, one rollout and its batch."""
    from jaxja.algos.learner import training_env

    cfg = make_config(name, method, quick=False)
    learner = make_ppo(cfg)
    agents, tenv = learner.agents, training_env(learner.env)
    state = jit(learner.init)(jax.random.PRNGKey(0))
    after, traj = jit(functools.partial(collect_trajectory, tenv, agents,
                                            cfg.rollout_len))(state)
    rewards = jit(functools.partial(add_bonus, cfg, settings(cfg)))(traj, state.env_steps)

    def bootstrap_gae(st, traj, rewards):
        last = agents.value(st.params, st.carry, add_time(agent_major(st.obs)), st.starts[None])
        return advantages(settings(cfg), traj, rewards, last)
    adv, targets = jit(bootstrap_gae)(after, traj, rewards.rewards)
    data = Batch(carry0=state.carry, obs=traj.obs, starts=traj.starts, actions=traj.actions,
                 log_probs=traj.log_probs, values=traj.values, advantages=adv, targets=targets)
    mb = select_envs(data, jnp.arange(cfg.num_envs // cfg.num_minibatches))
    return UpdateInputs(cfg, learner, tenv, state, after, traj, rewards, data, mb,
                        bootstrap_gae)


def update_parts(inputs: UpdateInputs) -> dict[str, tuple[Any, tuple]]:
    """Each part of the update, jitted, with the inputs it reads: {name: (fn, args)}."""
    cfg, learner, tenv, state, after, traj, rewards, data, mb, bootstrap_gae = inputs
    agents = learner.agents
    hs = settings(cfg)
    tx = ppo_optimizer(hs)
    collect = jit(functools.partial(collect_trajectory, tenv, agents, cfg.rollout_len))
    mb_obs, obs_axes = agents_in_axes(mb.obs)  # the image once, as loss_grads reads it
    mb = mb._replace(obs=mb_obs)
    forward = jax.vmap(functools.partial(ppo_loss, agents.model, cfg, hs),
                       in_axes=(0, Batch(0, obs_axes, None, 0, 0, 0, 0, 0)))
    grads = jax.tree.map(jnp.zeros_like, state.params)  # Adam's cost does not depend on them

    def adam(params, opt_state, grads):
        updates, opt_state = jax.vmap(tx.update)(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state

    return {
        "rollout": (collect, (state,)),
        "bonus": (jit(functools.partial(add_bonus, cfg, hs)), (traj, state.env_steps)),
        "bootstrap + GAE": (jit(bootstrap_gae), (after, traj, rewards.rewards)),
        "forward (1 minibatch)": (jit(forward), (state.params, mb)),
        "forward + backward (1 minibatch)": (
            jit(functools.partial(loss_grads, agents.model, cfg, hs)), (state.params, mb)),
        "Adam (1 step)": (jit(adam), (state.params, state.opt_state, grads)),
        "epochs": (jit(unsplit(functools.partial(run_epochs, agents.model, per_agent(tx), cfg,
                                                 hs))),
                   (state.params, state.opt_state, data, jax.random.PRNGKey(1))),
        "update": (jit(learner.update), (state,)),
    }


def profile(name: str, method: str, repeats: int) -> dict:
    inputs = update_inputs(name, method)
    cfg, env = inputs.cfg, inputs.learner.env
    seconds = {k: best_of(f, a, repeats) for k, (f, a) in update_parts(inputs).items()}
    steps = cfg.num_epochs * cfg.num_minibatches
    return {"config": name, "method": method, "num_envs": cfg.num_envs,
            "rollout_len": cfg.rollout_len, "gradient_steps": steps,
            "agent_steps_per_s": cfg.num_envs * cfg.rollout_len * env.num_agents
            / seconds["update"], "seconds": seconds}


def print_table(rec: dict) -> None:
    s, steps = rec["seconds"], rec["gradient_steps"]
    total = s["update"]
    rows = [("rollout", s["rollout"]), ("bonus", s["bonus"]),
            ("bootstrap + GAE", s["bootstrap + GAE"]),
            (f"{steps} x forward", steps * s["forward (1 minibatch)"]),
            (f"{steps} x backward (fwd+bwd - fwd)", steps * (
                s["forward + backward (1 minibatch)"] - s["forward (1 minibatch)"])),
            (f"{steps} x Adam", steps * s["Adam (1 step)"]),
            ("epochs (measured whole)", s["epochs"]), ("update (measured whole)", total)]
    print(f"\n{rec['config']} {rec['method']}: {rec['num_envs']} envs x {rec['rollout_len']}, "
          f"{steps} gradient steps; {rec['agent_steps_per_s']:,.0f} agent-steps/s")
    print("| part | ms | share of the update |")
    print("|---|---|---|")
    for label, sec in rows:
        print(f"| {label} | {sec * 1e3:.1f} | {100 * sec / total:.0f}% |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    p.add_argument("--method", default="ja", choices=("ippo", "attention", "ja"))
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--json", default=str(RESULTS))
    args = p.parse_args()
    load = os.getloadavg()[0]
    records = [profile(c, args.method, args.repeats) for c in args.configs]
    ceiling = matmul_gflops()
    for rec in records:
        print_table(rec)
    print(f"\nfp32 matmul ceiling here: {ceiling:.0f} GFLOP/s; load {load:.1f} before, "
          f"{os.getloadavg()[0]:.1f} after")
    Path(args.json).write_text(json.dumps({"records": records, "matmul_gflops": ceiling,
                                           "load_before": load, "machine": machine()},
                                          indent=1))


if __name__ == "__main__":
    main()
