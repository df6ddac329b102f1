"""Where greedy MADDPG agents end on Meetup when they do not meet (docs/meetup-learning.md).

Plays a trained run's seed greedily on fresh layouts and reports, over the episodes that time
out: how many agents end next to the selected landmark, the summed distance at the end and its
minimum over the episode, how often an agent still moved in the last 100 steps, the actions it
took there, and a few final layouts drawn as text. Then it asks each agent's critic, on the
final states, what every action of that agent would be worth (the others' greedy actions
fixed): how far apart its values are, how often the actor's greedy action is the critic's best,
and the mean value per action.

    python experiments/maddpg_diagnosis.py RUN_DIR [--seed 0] [--episodes 128] [--show 3]
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from jaxja.agents.feedforward import CentralCritic
from jaxja.agents.io import agent_major
from jaxja.agents.networks import scalar_inputs
from jaxja.config.compiler import jit
from jaxja.run.finished import load_run, seed_params

ARROWS = ">v<^"


def play(run_dir: str, seed: int, episodes: int, key: int = 123):
    """Greedy episodes [T, N, ...]: distance to the selected landmark, moved, done, alive,
    actions, positions, directions; and the landmarks [N, K, 2]."""
    run, state = load_run(run_dir)
    params = seed_params(run, state, seed)
    env, agents = run.learner.env, run.learner.agents
    obs, st = jax.vmap(env.reset)(jax.random.split(jax.random.key(key), episodes))

    def step(carry, k):
        obs, st, alive, carry_a = carry
        carry_a, actions, _ = agents.act_greedy(params, carry_a, agent_major(obs),
                                                jnp.zeros((episodes,), bool))
        obs, nxt, reward, done, _ = jax.vmap(env.step)(jax.random.split(k, episodes), st,
                                                       actions.T)
        moved = (nxt.agent_pos != st.agent_pos).any(-1)
        out = (nxt.env.past_dist, moved, done, alive, actions.T, nxt.agent_pos, nxt.agent_dir,
               reward)
        return (obs, nxt, alive & ~done, carry_a), out

    carry = (obs, st, jnp.ones((episodes,), bool), agents.initial_carry(episodes))
    keys = jax.random.split(jax.random.key(key + 1), env.max_steps)
    (last_obs, _, _, _), out = jit(lambda c: jax.lax.scan(step, c, keys))(carry)
    critic = jax.tree.map(lambda x: x[seed], state.critic_params)
    q = critic_values(agents, critic, params, last_obs, run.config)
    return (env, [np.asarray(x) for x in out], np.asarray(st.env.landmark_pos), q,
            np.asarray(st.env.past_dist))


def critic_values(agents, critic_params, actor_params, obs, config):
    """Q_i(s, a_i = each action, the others' greedy actions) [A, n_actions, N], and the
    greedy actions [A, N], on observations [N, A, ...], by the critics of TrainConfig `config`."""
    cfg = agents.cfg
    critic = CentralCritic(config.net)
    _, greedy, _ = agents.act_greedy(actor_params, (), agent_major(obs), None)  # [A, N]
    scal = scalar_inputs(obs, cfg)

    def q(i, params, action):
        acts = jax.nn.one_hot(greedy.T.at[:, i].set(action), cfg.num_actions)
        return critic.apply(params, obs.image[:, 0], scal, acts, obs.position, obs.direction)

    per_action = jax.vmap(q, in_axes=(None, None, 0))
    values = jax.vmap(per_action, in_axes=(0, 0, None))(
        jnp.arange(greedy.shape[0]), critic_params, jnp.arange(cfg.num_actions))
    return np.asarray(values), np.asarray(greedy)


def draw(env, landmarks, pos, dirs) -> str:
    grid = [["#" if x in (0, env.width - 1) or y in (0, env.height - 1) else "."
             for x in range(env.width)] for y in range(env.height)]
    for x, y in landmarks:
        grid[y][x] = "L"
    for a, ((x, y), d) in enumerate(zip(pos, dirs, strict=True)):
        grid[y][x] = f"{a}{ARROWS[d]}"
    return "\n".join(" ".join(c.ljust(2) for c in row) for row in grid)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--episodes", type=int, default=128)
    p.add_argument("--show", type=int, default=3, help="failed episodes drawn")
    args = p.parse_args()
    env, (dist, moved, done, alive, acts, pos, dirs, reward), landmarks, (q, greedy), start = \
        play(args.run_dir, args.seed, args.episodes)
    num_agents = dist.shape[-1]
    met = (done & alive & (dist.sum(-1) == num_agents)).any(0)
    # the distance shaping earned, against the decrease of the least summed distance (a
    # potential): more than it means the agents earn shaping in cycles (distance_reward=
    # current_target pays a walk back and forth across a switch of the selected landmark)
    ends = np.where(met, np.argmax(done & alive, 0), len(done) - 1)
    last_dist = dist[ends, np.arange(len(ends))]
    shaping = (reward.sum(-1) * alive).sum(0) - met * num_agents
    print(f"distance shaping earned per episode (summed over agents) {shaping.mean():.2f}, the "
          f"least summed distance's decrease {(start.sum(-1) - last_dist.sum(-1)).mean():.2f}")
    fail = ~met
    print(f"greedy meeting rate {met.mean():.3f} over {args.episodes} episodes")
    spread = q.max(1) - q.min(1)
    best = np.take_along_axis(q, greedy[:, None], 1)[:, 0] - q.max(1)
    print(f"critics on the final states: values of an agent's actions {np.median(spread):.3f} "
          f"apart (median); the actor's greedy action is the critic's best in "
          f"{(q.argmax(1) == greedy).mean():.2f}, {best.mean():.3f} below it on average")
    print("mean value per action (left, right, forward, pickup, drop, toggle, done):",
          [f"{v:.3f}" for v in q.mean((0, 2))])
    if not fail.any():
        return
    last = dist[-1][fail]
    print("failed episodes, agents next to the selected landmark at the end:",
          np.bincount((last == 1).sum(-1), minlength=num_agents + 1).tolist())
    print(f"summed distance at the end {last.sum(-1).mean():.2f}, its minimum over the "
          f"episode {dist[:, fail].sum(-1).min(0).mean():.2f} (a meeting is {num_agents})")
    print(f"steps an agent moved in the last 100: {moved[-100:, fail].mean():.3f}")
    hist = np.bincount(acts[-100:, fail].ravel(), minlength=7) / acts[-100:, fail].size
    print("actions in the last 100 steps (left, right, forward, pickup, drop, toggle, done):",
          np.round(hist, 3).tolist())
    for e in np.flatnonzero(fail)[:args.show]:
        print(f"\nepisode {e}: distances {dist[-1, e].tolist()}, last actions per agent "
              f"{acts[-6:, e].T.tolist()}")
        print(draw(env, landmarks[e], pos[-1, e], dirs[-1, e]))


if __name__ == "__main__":
    main()
