"""Loading frozen expert agents from a finished run (`TrainConfig.experts`).

The run's final checkpoint gives the parameters of the agents at `TrainConfig.expert_positions(A)`:
the expert run's agents at the same positions, or its single agent in every expert position when
it trained alone. The learner gets them as data (`jaxja.algos.experts.Experts`).
"""

from __future__ import annotations

import pathlib

import jax
import numpy as np

from jaxja.algos.experts import Experts
from jaxja.config import TrainConfig
from jaxja.run.finished import load_run


def expert_dir(config: TrainConfig, run_dir: pathlib.Path | None = None) -> pathlib.Path:
    """Where `config.experts` is. A relative path is taken from the directory of the run that
    loads them (`run_dir`: a study's runs name their expert as ../NAME, so the study directory
    can move), or from the current directory where that holds no such run (or no run_dir)."""
    path = pathlib.Path(config.experts)
    if run_dir is None or path.is_absolute():
        return path
    beside = run_dir / path
    return beside if (beside / "config.json").exists() or not path.exists() else path


def load_experts(config: TrainConfig, num_agents: int,
                 loader_dir: pathlib.Path | None = None) -> Experts | None:
    """The experts of `config` (None without) for a run of `num_agents` agents in
    `loader_dir`; the learner checks that their parameters fit its agents
    (`jaxja.algos.experts.check_fits`)."""
    if not config.experts:
        return None
    run_dir = expert_dir(config, loader_dir)
    expert_run, state = load_run(run_dir)
    expert_cfg = expert_run.config
    _check_compatible(config, expert_cfg, expert_run.num_seeds, run_dir)
    if expert_run.checkpoints.latest() != expert_cfg.num_chunks:
        raise ValueError(f"experts: {run_dir} has not finished (checkpoint "
                         f"{expert_run.checkpoints.latest()} of {expert_cfg.num_chunks}); "
                         "finish it with jaxja train --resume --out " + str(run_dir))
    params = jax.tree.map(lambda x: np.asarray(x[config.expert_seed]),
                          expert_run.learner.policy_params(state))
    positions = config.expert_positions(num_agents)
    trained = expert_run.learner.env.num_agents
    if trained not in (1, num_agents):
        raise ValueError(f"experts: {run_dir} trained {trained} agents; an expert run needs "
                         f"1 agent (fills any position) or {num_agents} (same positions)")
    source = [0 if trained == 1 else i for i in range(num_agents)]
    frozen = np.isin(np.arange(num_agents), positions)
    rows = [source[i] if frozen[i] else source[positions[0]] for i in range(num_agents)]
    stacked = jax.tree.map(lambda x: x[np.asarray(rows)], params)
    return Experts(frozen=frozen, params=stacked, source=str(run_dir))


def _check_compatible(config: TrainConfig, expert: TrainConfig, seeds: int,
                      run_dir: pathlib.Path) -> None:
    family = lambda m: "ippo" if m == "ippo" else "attention"  # noqa: E731
    if expert.method == "maddpg" or family(expert.method) != family(config.method):
        raise ValueError(f"experts: {run_dir} trained method {expert.method!r}, whose agents "
                         f"cannot act in a {config.method!r} run; ippo experts go with ippo, "
                         "attention or ja experts with attention or ja")
    if expert.net != config.net:
        diff = [k for k in type(config.net).__dataclass_fields__
                if getattr(expert.net, k) != getattr(config.net, k)]
        raise ValueError(f"experts: {run_dir}'s network differs from this run's in {diff}; "
                         "train the novices with the expert's network settings")
    if not 0 <= config.expert_seed < seeds:
        raise ValueError(f"expert_seed={config.expert_seed}: {run_dir} has seeds "
                         f"0..{seeds - 1}")
