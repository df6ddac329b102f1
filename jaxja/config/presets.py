"""Presets: named settings that replace TrainConfig's defaults, with per-env settings on top, and
the one-line description of what a run really trains."""

from __future__ import annotations

import dataclasses
from typing import Any

from jaxja.config.net import NetConfig
from jaxja.config.train import TrainConfig

SMALL_NET = NetConfig(conv_filters=16, num_heads=2, head_dim=8, basis_depth=8, lstm_size=32,
                      fc_sizes=(32,))

# Presets: a name -> settings that replace the defaults (any flag still overrides them).
PRESETS: dict[str, dict[str, Any]] = {
    # The paper's architecture and optimiser (appendix A): lr 1e-4, beta 0 -> 1e-2 over 200k.
    "paper": dict(net=NetConfig(), lr=1e-4, num_envs=32, rollout_len=128, num_epochs=4,
                  num_minibatches=4, beta_max=1e-2, beta_warmup_steps=200_000,
                  eval_every=100_000, ent_coef=0.01),
    # A small network and a faster optimiser; the tasks' own grids, inputs and budgets are in
    # PRESET_ENVS (the 6x6 grid and 100,000 steps below are for envs without settings there).
    "small": dict(env_overrides=(("size", 6),), net=SMALL_NET, lr=1e-3, num_envs=32,
                  rollout_len=32, num_epochs=4, num_minibatches=2, total_steps=100_000,
                  eval_every=10_240, beta_max=1e-2, beta_warmup_steps=20_000, ent_coef=0.01),
    # Seconds: for tests and smoke runs.
    "tiny": dict(env_overrides=(("size", 5),), net=NetConfig(
        conv_filters=4, num_heads=1, head_dim=4, basis_depth=4, scalar_fc=2, lstm_size=8,
        fc_sizes=(8,)), lr=1e-3, num_envs=8, rollout_len=8, num_epochs=1, num_minibatches=2,
        total_steps=256, eval_every=128, eval_episodes=2, beta_warmup_steps=128),
}


# The small network with the input options that make Meetup learnable (docs/meetup-learning.md):
# one-hot cells, a channel on the agent's own cell, each cell's offset from the agent in the
# agent's frame, and the position scaled by the grid size.
SEEING_SMALL_NET = dataclasses.replace(SMALL_NET, image_encoding="onehot", own_cell_channel=True,
                                       relative_coords=True, position_scale="grid")

# The seeing inputs and the cell in front of the agent among the scalar inputs, through a wider
# scalar layer (16 units: the front cell alone is 21 one-hot inputs). Without the front cell
# ColorGather's greedy policy never learned to pick up the coin it faces (docs/learning.md).
TASK_SMALL_NET = dataclasses.replace(SEEING_SMALL_NET, front_cell=True, scalar_fc=16)

# Per-env settings a preset adds for the env it trains, on top of PRESETS[name] (a caller's
# settings still override them), measured in docs/learning.md and docs/meetup-learning.md.
# `small` on Meetup: an 8x8 grid (6x6 layouts are crowded and often unsolvable), the reward
# measured to the current target (no target-switch spikes), the seeing inputs, 64 envs per
# update, and 1M steps. On StagHunt, ColorGather and TaskList: the paper's 8x8 (StagHunt's 6x6
# puts 2 agents, 2 stags and 3 plants on 16 free cells), the seeing inputs with the front cell,
# 64 envs, each task's budget. The original's behaviour is one flag away: --env-arg
# distance_reward=previous_target, --image-encoding raw ... (or --preset paper).
_TASK = dict(net=TASK_SMALL_NET, num_envs=64, rollout_len=32, num_minibatches=2,
             eval_episodes=16, ent_coef=0.005)
_TASKLIST = dict(_TASK, env_overrides=(("size", 8),), total_steps=1_966_080, eval_every=81_920)
PRESET_ENVS: dict[str, dict[str, dict[str, Any]]] = {
    "small": {
        "Meetup": dict(env_overrides=(("distance_reward", "current_target"), ("size", 8)),
                       net=SEEING_SMALL_NET, num_envs=64, rollout_len=32, num_minibatches=2,
                       total_steps=1_000_000, eval_every=81_920, eval_episodes=16,
                       ent_coef=0.005),
        "StagHunt": dict(_TASK, env_overrides=(("size", 8),), total_steps=983_040,
                         eval_every=40_960),
        "ColorGather": dict(_TASK, env_overrides=(("size", 8),), total_steps=491_520,
                            eval_every=40_960),
        "TaskList": _TASKLIST,  # TaskList-Experts' novices too (a variant trains as its base)
    },
}


def preset_settings(name: str, env: str | None = None) -> dict[str, Any]:
    """The settings preset `name` gives for `env` (default: TrainConfig's env; a variant
    without settings of its own gets its base env's)."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}: allowed {', '.join(PRESETS)}")
    env = TrainConfig.env if env is None else env
    per_env = PRESET_ENVS.get(name, {})
    # a variant (StagHunt-NoStag, Meetup-Cluttered, ...) trains as its base env does
    own = per_env.get(env, per_env.get(env.split("-")[0], {}))
    return {**PRESETS[name], **own}


def preset(name: str, **overrides: Any) -> TrainConfig:
    """A TrainConfig from a preset name (and its per-env settings for overrides' env) and
    overrides."""
    settings = preset_settings(name, overrides.get("env"))
    return TrainConfig().replace(**{**settings, **overrides})


def describe(config: TrainConfig) -> str:
    """One line naming the env a run really trains (every env setting, overrides marked) and
    the settings that matter most; the CLI prints it before compiling."""
    env = config.make_env()
    overrides = dict(config.env_overrides)
    settings = " ".join(
        f"{f.name}={getattr(env, f.name)}" + ("*" if f.name in overrides else "")
        for f in dataclasses.fields(env) if f.name != "debug")
    net = config.net
    inputs = [net.image_encoding] + [n for n in ("own_cell_channel", "relative_coords",
                                                 "front_cell", "shared_keys")
                                     if getattr(net, n)] + [f"position/{net.position_scale}"]
    return (f"training {config.env} ({settings}; * = override) with {config.method}, "
            f"{_steps(config)}, {config.num_envs} envs x {config.rollout_len}, "
            f"lr {config.maddpg.lr if config.method == 'maddpg' else config.lr:g}, "
            f"net conv {net.conv_filters} heads {net.num_heads}x"
            f"{net.head_dim} lstm {net.lstm_size} fc {list(net.fc_sizes)}, inputs "
            f"{'+'.join(inputs)}")


def _steps(config: TrainConfig) -> str:
    """The env steps a run trains, saying so where whole chunks round them up."""
    chunk, total = config.steps_per_chunk, config.num_chunks * config.steps_per_chunk
    text = f"{config.total_steps:,} steps"
    if total != config.total_steps:
        text += f" (rounded up to {total:,}: {config.num_chunks} chunk(s) of {chunk:,})"
    elif chunk != config.eval_every:
        text += f" (evaluated every {chunk:,}: whole updates of {config.steps_per_update:,})"
    return text
