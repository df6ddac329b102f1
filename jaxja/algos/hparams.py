"""Continuous settings as traced inputs: one compiled program serves every value of them.

The runner passes a learner's chunk these settings as float32 arrays (one value per seed row)
instead of baking the config's numbers into the program. So a sweep over learning rates or
bonus weights is one vmapped program (`jaxja.run.sweep`), and runs that differ only in them
(ja and attention: attention is ja with beta_max 0) compile the same program.
"""

from __future__ import annotations

import copy
from typing import Any

import jax
import numpy as np

from jaxja.config import TrainConfig
from jaxja.config.maddpg import maddpg_field

# The settings each learner reads as traced values (everything else shapes the program).
PPO_SETTINGS = ("lr", "gamma", "gae_lambda", "clip_eps", "vf_coef", "ent_coef",
                "max_grad_norm", "beta_max", "beta_warmup_steps")
# MADDPG's by their flat names (maddpg_<field>: config.maddpg.<field>), as flags and sweeps
MADDPG_SETTINGS = ("maddpg_lr", "max_grad_norm", "gamma", "maddpg_tau",
                   "maddpg_gumbel_temperature")

HParams = dict[str, jax.Array]


def traced_settings(method: str) -> tuple[str, ...]:
    return MADDPG_SETTINGS if method == "maddpg" else PPO_SETTINGS


def hparams(config: TrainConfig, rows: int | None = None) -> dict[str, np.ndarray]:
    """The traced settings of `config` as float32 (shape [rows] with `rows`). 'attention' is
    'ja' without the bonus: its beta_max is 0 here, so both compile the same program."""
    values = {k: get_setting(config, k) for k in traced_settings(config.method)}
    if config.method != "ja" and "beta_max" in values:
        values["beta_max"] = 0.0
    shape = () if rows is None else (rows,)
    return {k: np.full(shape, v, np.float32) for k, v in values.items()}


def get_setting(config: TrainConfig, name: str) -> Any:
    """A setting by its flat name: maddpg_<field> reads config.maddpg.<field>."""
    field = maddpg_field(name)
    return getattr(config.maddpg, field) if field else getattr(config, name)


def stack(rows: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Per-row settings (scalars) -> one array per setting [rows]."""
    return {k: np.stack([r[k] for r in rows]).astype(np.float32) for k in rows[0]}


def with_hparams(config: TrainConfig, hp: HParams | None) -> TrainConfig:
    """The config a learner's chunk reads: the traced values in place of its numbers (no
    validation: they are tracers); `hp=None` keeps its own numbers as constants."""
    out, maddpg = copy.copy(config), copy.copy(config.maddpg)
    for k, v in (hp or {}).items():
        field = maddpg_field(k)
        object.__setattr__(maddpg if field else out, field or k, v)
    object.__setattr__(out, "maddpg", maddpg)
    return out


def bonus_beta_max(config: TrainConfig) -> Any:
    """The bonus weight after warm-up: the config's for 'ja', 0 for other methods. A traced
    value is used as it is: `hparams` already gave the other methods 0, so that ja and
    attention share one program."""
    if config.method == "ja" or isinstance(config.beta_max, jax.Array | np.ndarray):
        return config.beta_max
    return 0.0


def check_row_settings(config: TrainConfig, row: dict[str, Any]) -> None:
    """A sweep row may only set traced settings of its method (others reshape the program)."""
    allowed = traced_settings(config.method)
    bad = [k for k in row if k not in allowed]
    if bad:
        raise ValueError(f"{', '.join(bad)} cannot vary inside one {config.method} program: "
                         f"the traced settings are {', '.join(allowed)}")
