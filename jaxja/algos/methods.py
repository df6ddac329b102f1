"""The method-to-learner table: recurrent PPO (ippo, attention, ja) or MADDPG."""

from __future__ import annotations

from typing import Any

from jaxja.algos.experts import Experts
from jaxja.algos.learner import Learner
from jaxja.algos.maddpg import make_maddpg
from jaxja.algos.ppo import make_ppo
from jaxja.config import TrainConfig


def make_learner(config: TrainConfig, mesh: Any = None, experts: Experts | None = None) -> Learner:
    """The learner of `config.method`. `mesh` (seed, env): where a PPO update splits each seed's
    envs (`jaxja.algos.env_split`). `experts`: frozen agents' parameters and positions (the
    paper's section 5.3), loaded by the caller (`jaxja.run.expert_runs.load_experts`)."""
    if config.method == "maddpg":
        return make_maddpg(config)
    return make_ppo(config, mesh, experts)
