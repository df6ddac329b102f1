"""Where each agent's attention goes, per lane of a run or sweep program: the share of its
head-mean map on its own cell, within its own 3x3 neighbourhood, and on the other agents'
cells, its entropy, the agents' mean pairwise JSD and how far apart they stand (mean
Chebyshev distance over pairs), over greedy episodes (a uniform map
puts 1/64 on a cell of an 8x8 grid and at most 9/64 in a 3x3 block; its entropy is ln 64 =
4.16 nats).

    python experiments/attention_locality.py --run sweeps/dose-meetup/programs/p0 \\
        --json docs/results/dose/dose-meetup/locality.json
    python experiments/attention_locality.py --run sweeps/grad-meetup/programs/p0 \\
        --set bonus_grad_coef 0.1 --json docs/results/dose/grad-meetup/locality.json  # adds lanes
    python experiments/attention_locality.py --json docs/results/dose/dose-meetup/locality.json \\
        --table beta_max

The run is copied first, so a sweep that is still training is not touched.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shutil
import tempfile

import jax
import jax.numpy as jnp

from jaxja.agents import bonus
from jaxja.agents.io import agent_major
from jaxja.config.compiler import jit
from jaxja.run.finished import load_run
from jaxja_envs.rollout import rollout


def shares(env, agents, params, key, episodes: int) -> dict[str, jax.Array]:
    """Means over alive steps and agents of the map's mass on the agent's own cell, its
    3x3 block, and the other agents' cells."""
    def policy(carry, obs, first, key):
        carry, actions, maps = agents.act_greedy(params, carry, agent_major(obs), first)
        return carry, actions.T, (maps.swapaxes(0, 1), obs.position)

    _, traj = rollout(env, policy, key, env.max_steps, episodes,
                      agents.initial_carry(episodes))
    maps, pos = traj.out  # [T, N, A, H, W]; [T, N, A, 2] as (x, y)
    ys = jnp.arange(maps.shape[-2])[:, None]
    xs = jnp.arange(maps.shape[-1])[None, :]
    x, y = pos[..., 0][..., None, None], pos[..., 1][..., None, None]  # [T, N, A, 1, 1]
    own = (maps * ((ys == y) & (xs == x))).sum((-2, -1))  # [T, N, A]
    block = (maps * ((jnp.abs(ys - y) <= 1) & (jnp.abs(xs - x) <= 1))).sum((-2, -1))
    cell = ((ys == y) & (xs == x)).astype(maps.dtype)  # [T, N, A, H, W]: each agent's cell
    on_cell = jnp.einsum("tnahw,tnjhw->tnaj", maps, cell)  # agent a's mass on agent j's cell
    others = on_cell.sum(-1) - jnp.diagonal(on_cell, axis1=-2, axis2=-1)
    # how far apart the agents stand: the mean over pairs of their Chebyshev distance
    gap = jnp.abs(pos[:, :, :, None] - pos[:, :, None, :]).max(-1)  # [T, N, A, A]
    apart = gap.sum(-1) / (gap.shape[-1] - 1)  # [T, N, A]
    alive = traj.alive[..., None]
    mean = lambda v: (v * alive).sum() / (alive.sum() * v.shape[-1])  # noqa: E731
    entropy = bonus.map_entropy(maps)  # [T, N, A]
    jsd = bonus.mean_pairwise_divergence(maps)[..., None]  # [T, N, 1]
    return {"own_cell": mean(own), "own_3x3": mean(block), "other_agents_cells": mean(others),
            "map_entropy": mean(entropy), "jsd": mean(jnp.broadcast_to(jsd, own.shape)),
            "agents_apart": mean(apart)}


MEASURES = (("map_entropy", "map entropy (nats; uniform 4.16)"),
            ("own_3x3", "mass in the agent's own 3x3 block (uniform at most 0.14)"),
            ("other_agents_cells", "mass on the other agents' cells"),
            ("jsd", "mean pairwise JSD"), ("agents_apart", "agents apart (cells)"))


def table(lanes: list[dict], setting: str) -> list[str]:
    """Markdown: per value of `setting`, each measure's mean over seeds [min, max]."""
    values = sorted({lane[setting] for lane in lanes})
    keys = [(k, label) for k, label in MEASURES if all(k in lane for lane in lanes)]
    lines = [f"| {setting} | " + " | ".join(label for _, label in keys) + " |",
             "|---" * (len(keys) + 1) + "|"]
    for v in values:
        group = [lane for lane in lanes if lane[setting] == v]
        cells = []
        for k, _ in keys:
            x = [lane[k] for lane in group]
            cells.append(f"{sum(x) / len(x):.2f} [{min(x):.2f}, {max(x):.2f}]")
        lines.append(f"| {v:g} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", type=pathlib.Path, default=None)
    ap.add_argument("--json", type=pathlib.Path, required=True)
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--set", nargs=2, metavar=("NAME", "VALUE"), default=None,
                    help="add NAME=VALUE to every lane (a setting that shaped the program)")
    ap.add_argument("--table", metavar="SETTING", default=None,
                    help="print --json's lanes as a markdown table by SETTING (no --run)")
    args = ap.parse_args()
    if args.table:
        print("\n".join(table(json.loads(args.json.read_text())["lanes"], args.table)))
        return
    copy = pathlib.Path(tempfile.mkdtemp()) / "run"
    shutil.copytree(args.run, copy, ignore=shutil.ignore_patterns(".lock"))
    run, state = load_run(copy)
    keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(run.num_seeds) + 77)
    out = jax.device_get(jit(jax.vmap(
        lambda p, k: shares(run.learner.env, run.learner.agents, p, k, args.episodes)))(
        run.learner.policy_params(state), keys))
    env_steps = int(jax.device_get(state.env_steps).reshape(-1)[0])
    extra = {args.set[0]: float(args.set[1])} if args.set else {}
    lanes = [{**row, **extra, **{k: float(v[i]) for k, v in out.items()}}
             for i, row in enumerate(run.rows)]
    if args.json.exists():  # another program of the same sweep (other values): add its lanes
        lanes = json.loads(args.json.read_text())["lanes"] + lanes
    args.json.write_text(json.dumps({"env_steps": env_steps, "episodes": args.episodes,
                                     "lanes": lanes}, indent=1))
    print(f"wrote {args.json} ({env_steps:,} env steps)")


if __name__ == "__main__":
    main()
