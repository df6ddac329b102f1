"""Continuous settings as traced inputs: one compiled program serves every value of them.

The runner passes a learner's chunk these settings as float32 arrays (one value per seed row)
instead of baking the config's numbers into the program; the learner's functions read them
from one pytree (`PPOSettings`, `MADDPGSettings`) and the program's shape from the config.
So a sweep over learning rates or bonus weights is one vmapped program (`jaxja.run.sweep`),
and runs that differ only in them (ja and attention: attention is ja with beta_max 0)
compile the same program.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import numpy as np

from jaxja.config import TrainConfig
from jaxja.config.maddpg import FIELDS as MADDPG_FIELDS
from jaxja.config.maddpg import PREFIX, maddpg_field


class PPOSettings(NamedTuple):
    """The numbers PPO's loss, GAE, bonus and optimiser read (float32 scalars, traced or
    constant); everything else in the config shapes the program."""

    lr: Any
    gamma: Any
    gae_lambda: Any
    clip_eps: Any
    vf_coef: Any
    ent_coef: Any
    max_grad_norm: Any
    beta_max: Any
    beta_warmup_steps: Any


class MADDPGSettings(NamedTuple):
    """The numbers MADDPG's losses, targets and optimiser read (`MADDPG_SETTINGS`)."""

    lr: Any
    max_grad_norm: Any
    gamma: Any
    tau: Any
    gumbel_temperature: Any


# The settings each learner reads as traced values (everything else shapes the program), by
# their flat names (maddpg_<field>: config.maddpg.<field>), as flags and sweeps name them.
PPO_SETTINGS = PPOSettings._fields
MADDPG_SETTINGS = tuple(PREFIX + f if f in MADDPG_FIELDS else f for f in MADDPGSettings._fields)

HParams = dict[str, jax.Array]


def traced_settings(method: str) -> tuple[str, ...]:
    return MADDPG_SETTINGS if method == "maddpg" else PPO_SETTINGS


def hparams(config: TrainConfig, rows: int | None = None) -> dict[str, np.ndarray]:
    """The traced settings of `config` as float32 (shape [rows] with `rows`). 'attention' is
    'ja' without the bonus: its beta_max is 0 here, so both compile the same program."""
    values = {k: get_setting(config, k) for k in traced_settings(config.method)}
    if config.method != "ja" and "beta_max" in values:  # the one place this rule lives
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


def settings(config: TrainConfig, hp: HParams | None = None) -> PPOSettings | MADDPGSettings:
    """The learner's settings pytree: `hp`'s traced values where given, else the config's
    numbers (`hparams`: 'attention' and 'ippo' get beta_max 0)."""
    values = hparams(config) | dict(hp or {})
    if config.method == "maddpg":
        return MADDPGSettings(**{maddpg_field(k) or k: v for k, v in values.items()})
    return PPOSettings(**values)


def check_row_settings(config: TrainConfig, row: dict[str, Any]) -> None:
    """A sweep row may only set traced settings of its method (others reshape the program)."""
    allowed = traced_settings(config.method)
    bad = [k for k in row if k not in allowed]
    if bad:
        raise ValueError(f"{', '.join(bad)} cannot vary inside one {config.method} program: "
                         f"the traced settings are {', '.join(allowed)}")
