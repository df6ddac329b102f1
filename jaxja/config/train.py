"""The training configuration: one typed, frozen dataclass and the checks that run before
anything compiles."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import jaxja_envs
from jaxja.config.flags import check_fields, setting
from jaxja.config.maddpg import PREFIX, MaddpgConfig, split_flat
from jaxja.config.net import REMOVED as NET_REMOVED
from jaxja.config.net import NetConfig

METHODS = ("ippo", "attention", "ja", "maddpg")
DIVERGENCES = ("jsd", "kl", "clipped_jsd")
AGGREGATIONS = ("shared", "per_agent")
CLIP_THRESHOLD = 0.1  # clipped JSD's relative threshold (the paper gives none)


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Every setting of a run. Steps are env steps per seed (one step of every agent)."""

    env: str = setting("Meetup", "any registered env name")
    env_overrides: tuple[tuple[str, Any], ...] = setting((), "env settings, (key, value) pairs")
    method: str = setting("ja", "the learner", METHODS)
    total_steps: int = setting(200_000, "env steps per seed", bound="int>=1")
    num_envs: int = setting(32, "envs stepped in parallel per seed", bound="int>=1")
    rollout_len: int = setting(64, "env steps per env in one update", bound="int>=1")
    env_devices: int = setting(1, "devices each seed's envs are split over (PPO, data-"
                               "parallel: every device steps and learns from its share of "
                               "the envs, gradients averaged)", bound="int>=1")
    # PPO
    num_epochs: int = setting(4, "PPO epochs per update", bound="int>=1")
    num_minibatches: int = setting(4, "minibatches of whole sequences per epoch", bound="int>=1")
    lr: float = setting(1e-4, "PPO learning rate (Adam)", bound=">0")
    gamma: float = setting(0.99, "discount", bound="[0,1]")
    gae_lambda: float = setting(0.95, "GAE lambda", bound="[0,1]")
    clip_eps: float = setting(0.2, "PPO clip range of the ratio and the value", bound=">0")
    vf_coef: float = setting(0.5, "value loss coefficient", bound=">=0")
    ent_coef: float = setting(0.01, "entropy bonus coefficient", bound=">=0")
    max_grad_norm: float = setting(0.5, "global gradient norm clip", bound=">0")
    # joint-attention bonus
    beta_max: float = setting(1e-2, "weight of the joint-attention bonus after warm-up",
                              bound=">=0")
    beta_warmup_steps: int = setting(200_000, "env steps of the linear warm-up of beta from 0",
                                     bound=">=0")
    bonus_grad_coef: float = setting(0.0, "weight of the bonus's divergence as a loss through "
                                     "each agent's own attention (not in the paper, whose bonus "
                                     "is a reward only): agent k descends coef * sum_j D(A^k || "
                                     "A^j) against the others' maps as they were in the rollout;"
                                     " 0: off", bound=">=0")
    divergence: str = setting("jsd", "divergence between attention maps", DIVERGENCES)
    aggregation: str = setting("shared", "bonus over agent pairs: shared sum (the paper) or "
                               "per agent (the released code)", AGGREGATIONS)
    clip_threshold: float = setting(CLIP_THRESHOLD, "threshold of the clipped_jsd divergence",
                                    bound=">=0")
    # evaluation
    eval_every: int = setting(20_000, "env steps between greedy evaluations (chunk length)",
                              bound="int>=1")
    eval_episodes: int = setting(10, "greedy evaluation episodes per seed", bound="int>=1")
    # experts (the paper's section 5.3): frozen agents loaded from another run
    experts: str = setting("", "run directory whose final checkpoint gives frozen expert "
                           "agents ('' for none); they act and attend but never learn")
    expert_agents: tuple[int, ...] = setting((), "agent positions the experts fill "
                                             "(default: all but the last)")
    expert_seed: int = setting(0, "which seed (index) of the expert run to load")
    net: NetConfig = setting(NetConfig(), "the networks")
    maddpg: MaddpgConfig = setting(MaddpgConfig(), "MADDPG's settings (--maddpg-* flags)")

    # ----- derived sizes -------------------------------------------------------------------
    @property
    def steps_per_update(self) -> int:
        return self.num_envs * self.rollout_len

    @property
    def updates_per_chunk(self) -> int:
        return max(1, self.eval_every // self.steps_per_update)

    @property
    def steps_per_chunk(self) -> int:
        return self.updates_per_chunk * self.steps_per_update

    @property
    def num_chunks(self) -> int:
        return max(1, -(-self.total_steps // self.steps_per_chunk))

    def make_env(self) -> Any:
        return jaxja_envs.make(self.env, **dict(self.env_overrides))

    # ----- checks --------------------------------------------------------------------------
    def validate(self) -> TrainConfig:
        """Raise ValueError naming the setting and what is allowed; return self."""
        check_fields(self)
        self.maddpg.validate()
        if self.method != "maddpg" and self.num_envs % self.num_minibatches:
            raise ValueError(
                f"num_envs={self.num_envs} is not divisible into num_minibatches="
                f"{self.num_minibatches} minibatches of whole sequences; choose num_envs a "
                "multiple of num_minibatches")
        self._validate_env_devices()
        if self.eval_every < self.steps_per_update:
            raise ValueError(
                f"eval_every={self.eval_every} is shorter than one update "
                f"(num_envs * rollout_len = {self.steps_per_update} env steps)")
        self.net.validate()
        env = self.make_env()  # unknown names and bad overrides fail here, before compiling
        self._validate_experts(env.num_agents)
        if self.bonus_grad_coef > 0 and self.method != "ja":
            raise ValueError(f"bonus_grad_coef={self.bonus_grad_coef!r} is a term of the "
                             "joint-attention bonus: it needs method 'ja'")
        if self.method == "ja" and env.num_agents < 2:
            raise ValueError("method 'ja' needs at least 2 agents to compare attention")
        return self

    def _validate_env_devices(self) -> None:
        if self.env_devices == 1:
            return
        if self.method == "maddpg":
            raise ValueError(f"env_devices={self.env_devices}: MADDPG does not split its "
                             "envs over devices; use env_devices=1 (seeds still split)")
        share = self.env_devices * self.num_minibatches
        if self.num_envs % share:
            raise ValueError(
                f"num_envs={self.num_envs} does not split over env_devices="
                f"{self.env_devices} into num_minibatches={self.num_minibatches} "
                f"minibatches each: choose num_envs a multiple of {share}")

    def _validate_experts(self, num_agents: int) -> None:
        if not self.experts:
            if self.expert_agents:
                raise ValueError("expert_agents is set but experts (the expert run) is not")
            return
        if self.method == "maddpg":
            raise ValueError("experts: method 'maddpg' cannot hold frozen experts; use ippo, "
                             "attention or ja")
        positions = self.expert_positions(num_agents)
        bad = [i for i in positions if not 0 <= i < num_agents]
        if bad or len(set(positions)) != len(positions):
            raise ValueError(f"expert_agents={list(self.expert_agents)}: must be distinct "
                             f"agent positions in 0..{num_agents - 1}")
        if len(positions) >= num_agents:
            raise ValueError(f"expert_agents={list(positions)}: at least one of the "
                             f"{num_agents} agents must learn")
        if self.expert_seed < 0:
            raise ValueError(f"expert_seed={self.expert_seed}: must be >= 0")

    def expert_positions(self, num_agents: int) -> tuple[int, ...]:
        """The agent positions the experts fill: expert_agents, or all but the last."""
        if not self.experts:
            return ()
        return self.expert_agents or tuple(range(num_agents - 1))

    # ----- (de)serialisation ----------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["env_overrides"] = dict(self.env_overrides)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        """The config of `to_dict`; a wrong key or type raises a ValueError naming it."""
        d, flat_maddpg = split_flat(dict(d))  # older files: flat maddpg_<field> keys
        net, maddpg, overrides = d.pop("net", {}), d.pop("maddpg", {}), d.pop("env_overrides", {})
        if not all(isinstance(x, dict) for x in (net, maddpg, overrides)):
            raise ValueError("net, maddpg and env_overrides must be JSON objects")
        # the nested form goes through the removed options' check too (unknown keys stay, and
        # are refused below)
        unknown, known = split_flat({PREFIX + k: v for k, v in maddpg.items()})
        maddpg = {**flat_maddpg, **known, **{k[len(PREFIX):]: v for k, v in unknown.items()}}
        net = {k: tuple(v) if k == "fc_sizes" and isinstance(v, list) else v
               for k, v in net.items()}
        if isinstance(d.get("expert_agents"), list):
            d["expert_agents"] = tuple(d["expert_agents"])
        for key, off in NET_REMOVED.items():  # older files: removed options, off
            if net.get(key, off) != off:
                raise ValueError(f"net.{key}={net[key]!r}: this option was removed; only "
                                 f"{off!r} is read")
            net.pop(key, None)
        _check_fields(NetConfig, net, "net.")
        _check_fields(MaddpgConfig, maddpg, "maddpg.")
        _check_fields(cls, d)
        return cls(**d, net=NetConfig(**net), maddpg=MaddpgConfig(**maddpg),
                   env_overrides=_freeze(overrides))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    def replace(self, **changes: Any) -> TrainConfig:
        """A copy with `changes`; MADDPG's settings may be given flat (maddpg_lr=...)."""
        changes, maddpg = split_flat(changes)
        if maddpg:
            changes["maddpg"] = dataclasses.replace(changes.get("maddpg", self.maddpg), **maddpg)
        if "env_overrides" in changes and isinstance(changes["env_overrides"], dict):
            changes["env_overrides"] = _freeze(changes["env_overrides"])
        return dataclasses.replace(self, **changes)


_JSON_TYPES = {"int": (int,), "float": (int, float), "str": (str,), "bool": (bool,),
               "int | bool": (int, bool), "tuple[int, ...]": (tuple,)}


def _check_fields(cls: type, values: dict[str, Any], prefix: str = "") -> None:
    """Every key a field of `cls`, every value of the field's type (before validate's ranges)."""
    fields = {f.name: f.type for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ValueError(f"unknown config keys {[prefix + k for k in unknown]}; known: "
                         f"{sorted(prefix + k for k in fields if k not in ('net', 'maddpg'))}")
    for name, value in values.items():
        allowed = _JSON_TYPES.get(str(fields[name]))
        wrong_bool = isinstance(value, bool) and bool not in (allowed or ())
        if allowed and (not isinstance(value, allowed) or wrong_bool):
            raise ValueError(f"{prefix}{name}={value!r}: must be of type {fields[name]}")


def _freeze(overrides: dict[str, Any]) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                        for k, v in overrides.items()))
