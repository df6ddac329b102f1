"""The training configuration: one typed, frozen dataclass and the checks that run before
anything compiles."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import jaxja_envs
from jaxja.config.flags import setting
from jaxja.config.net import NetConfig

METHODS = ("ippo", "attention", "ja", "maddpg")
MADDPG_CRITICS = ("action_input", "per_action")
MADDPG_TARGET_ACTIONS = ("sample", "greedy", "critic_max")
MADDPG_EXPLORATIONS = ("gumbel", "epsilon_greedy")
MADDPG_ACTOR_OBJECTIVES = ("gumbel", "expected")
DIVERGENCES = ("jsd", "kl", "clipped_jsd")
AGGREGATIONS = ("shared", "per_agent")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Every setting of a run. Steps are env steps per seed (one step of every agent)."""

    env: str = setting("Meetup", "any registered env name")
    env_overrides: tuple[tuple[str, Any], ...] = setting((), "env settings, (key, value) pairs")
    method: str = setting("ja", "the learner", METHODS)
    total_steps: int = setting(200_000, "env steps per seed")
    num_envs: int = setting(32, "envs stepped in parallel per seed")
    rollout_len: int = setting(64, "env steps per env in one update")
    env_devices: int = setting(1, "devices each seed's envs are split over (PPO, data-"
                               "parallel: every device steps and learns from its share of "
                               "the envs, gradients averaged)")
    # PPO
    num_epochs: int = setting(4, "PPO epochs per update")
    num_minibatches: int = setting(4, "minibatches of whole sequences per epoch")
    lr: float = setting(1e-4, "PPO learning rate (Adam)")
    gamma: float = setting(0.99, "discount")
    gae_lambda: float = setting(0.95, "GAE lambda")
    clip_eps: float = setting(0.2, "PPO clip range of the ratio and the value")
    vf_coef: float = setting(0.5, "value loss coefficient")
    ent_coef: float = setting(0.01, "entropy bonus coefficient")
    max_grad_norm: float = setting(0.5, "global gradient norm clip")
    # joint-attention bonus
    beta_max: float = setting(1e-2, "weight of the joint-attention bonus after warm-up")
    beta_warmup_steps: int = setting(200_000, "env steps of the linear warm-up of beta from 0")
    divergence: str = setting("jsd", "divergence between attention maps", DIVERGENCES)
    aggregation: str = setting("shared", "bonus over agent pairs: shared sum (the paper) or "
                               "per agent (the released code)", AGGREGATIONS)
    clip_threshold: float = setting(0.1, "threshold of the clipped_jsd divergence")
    # evaluation
    eval_every: int = setting(20_000, "env steps between greedy evaluations (chunk length)")
    eval_episodes: int = setting(10, "greedy evaluation episodes per seed")
    # MADDPG (the paper's settings; see jaxja/algos/maddpg.py)
    maddpg_lr: float = setting(1e-2, "MADDPG learning rate (actors and critics)")
    maddpg_buffer_episodes: int = setting(1024, "MADDPG replay size, in episodes")
    maddpg_batch_size: int = setting(1024, "MADDPG gradient batch size")
    maddpg_train_every: int = setting(100, "env steps per MADDPG gradient step")
    # target = (1 - tau) target + tau online: the paper's 0.99 Polyak
    maddpg_tau: float = setting(0.01, "MADDPG Polyak rate of the targets")
    maddpg_gumbel_temperature: float = setting(1.0, "MADDPG Gumbel-softmax temperature")
    maddpg_critic: str = setting("action_input", "MADDPG critics: every agent's action an "
                                 "input (openai/maddpg) or a value per own action "
                                 "(per_action)", MADDPG_CRITICS)
    maddpg_target_actions: str = setting("sample", "MADDPG critic targets' next actions: "
                                         "Gumbel-softmax samples of the target actors "
                                         "(openai/maddpg), their argmax (greedy, as "
                                         "DDPG's deterministic target policy), or "
                                         "critic_max (the others' argmax, the own action "
                                         "the target critic values most, as Q-learning; "
                                         "per_action critics)", MADDPG_TARGET_ACTIONS)
    maddpg_exploration: str = setting("gumbel", "MADDPG acting while training: Gumbel-softmax "
                                      "samples of the actors (openai/maddpg) or "
                                      "epsilon_greedy (their argmax, a uniform action with "
                                      "probability maddpg_epsilon)", MADDPG_EXPLORATIONS)
    maddpg_epsilon: float = setting(0.1, "MADDPG epsilon of epsilon_greedy exploration")
    maddpg_n_step: int = setting(1, "MADDPG critic targets' return length: n-step returns of "
                                 "the replay's own actions, uncorrected (1: one step, "
                                 "openai/maddpg)")
    maddpg_actor_objective: str = setting("gumbel", "MADDPG actors' objective: the critic at "
                                          "a straight-through Gumbel-softmax sample "
                                          "(openai/maddpg) or expected (the policy's mean of "
                                          "the per_action critic's values, no sampling)",
                                          MADDPG_ACTOR_OBJECTIVES)
    maddpg_ent_coef: float = setting(0.0, "MADDPG actors' entropy bonus (0: none, as "
                                     "openai/maddpg)")
    maddpg_critic_scale: int = setting(1, "MADDPG critics' width: their image embedding "
                                       "(num_heads x head_dim) and fc layers are this many "
                                       "times the actors' (1: the same, as openai/maddpg)")
    maddpg_advantage_alpha: float = setting(0.0, "MADDPG advantage learning (Bellemare et al. "
                                            "2016; needs per_action critics): the critics' "
                                            "targets less alpha times the own action's gap "
                                            "to the best action, widening the gaps "
                                            "1 / (1 - alpha) times (0: off, openai/maddpg)")
    # experts (the paper's section 5.3): frozen agents loaded from another run
    experts: str = setting("", "run directory whose final checkpoint gives frozen expert "
                           "agents ('' for none); they act and attend but never learn")
    expert_agents: tuple[int, ...] = setting((), "agent positions the experts fill "
                                             "(default: all but the last)")
    expert_seed: int = setting(0, "which seed (index) of the expert run to load")
    net: NetConfig = setting(NetConfig(), "the networks")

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
        for name, allowed in (("method", METHODS), ("divergence", DIVERGENCES),
                              ("maddpg_critic", MADDPG_CRITICS),
                              ("maddpg_target_actions", MADDPG_TARGET_ACTIONS),
                              ("maddpg_exploration", MADDPG_EXPLORATIONS),
                              ("maddpg_actor_objective", MADDPG_ACTOR_OBJECTIVES),
                              ("aggregation", AGGREGATIONS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name}={getattr(self, name)!r}: allowed {', '.join(allowed)}")
        for name in ("total_steps", "num_envs", "rollout_len", "env_devices", "num_epochs",
                     "num_minibatches",
                     "eval_every", "eval_episodes", "maddpg_buffer_episodes",
                     "maddpg_batch_size", "maddpg_train_every", "maddpg_n_step",
                     "maddpg_critic_scale"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name}={value!r}: must be an integer >= 1")
        for name in ("lr", "maddpg_lr", "max_grad_norm", "clip_eps", "maddpg_gumbel_temperature"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r}: must be > 0")
        for name in ("gamma", "gae_lambda", "maddpg_tau", "maddpg_epsilon"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name}={getattr(self, name)!r}: must be in [0, 1]")
        for name in ("vf_coef", "ent_coef", "maddpg_ent_coef", "beta_max", "beta_warmup_steps",
                     "clip_threshold"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}={getattr(self, name)!r}: must be >= 0")
        if not 0 <= self.maddpg_advantage_alpha < 1:
            raise ValueError(f"maddpg_advantage_alpha={self.maddpg_advantage_alpha!r}: must be "
                             "in [0, 1) (0: off)")
        # the options that read a value per own action
        for setting_text, used, why in (
                ("maddpg_target_actions='critic_max'", self.maddpg_target_actions == "critic_max",
                 "to take the best of"),
                ("maddpg_advantage_alpha > 0", self.maddpg_advantage_alpha > 0,
                 "to take the best of"),
                ("maddpg_actor_objective='expected'", self.maddpg_actor_objective == "expected",
                 "to average")):
            if used and self.maddpg_critic != "per_action":
                raise ValueError(f"{setting_text} needs maddpg_critic='per_action' (a value per "
                                 f"own action {why}); got maddpg_critic={self.maddpg_critic!r}")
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
        self._validate_n_step(env.max_steps)
        if self.method in ("attention", "ja") and env.num_agents < 2 and self.method == "ja":
            raise ValueError("method 'ja' needs at least 2 agents to compare attention")
        return self

    def _validate_n_step(self, max_steps: int) -> None:
        capacity = self.maddpg_buffer_episodes * max_steps
        if self.method == "maddpg" and (self.maddpg_n_step - 1) * self.num_envs >= capacity:
            raise ValueError(
                f"maddpg_n_step={self.maddpg_n_step}: an n-step window of num_envs="
                f"{self.num_envs} envs spans {(self.maddpg_n_step - 1) * self.num_envs + 1} "
                f"replay slots, more than its capacity {capacity} (maddpg_buffer_episodes x "
                "max_steps); choose a smaller n or a larger buffer")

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
        d = dict(d)
        net = d.pop("net", {})
        overrides = d.pop("env_overrides", {})
        if not isinstance(net, dict) or not isinstance(overrides, dict):
            raise ValueError("net and env_overrides must be JSON objects")
        net = {k: tuple(v) if k == "fc_sizes" and isinstance(v, list) else v
               for k, v in net.items()}
        if isinstance(d.get("expert_agents"), list):
            d["expert_agents"] = tuple(d["expert_agents"])
        _check_fields(NetConfig, net, "net.")
        _check_fields(cls, d)
        return cls(**d, net=NetConfig(**net), env_overrides=_freeze(overrides))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    def replace(self, **changes: Any) -> TrainConfig:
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
                         f"{sorted(prefix + k for k in fields if k not in ('net',))}")
    for name, value in values.items():
        allowed = _JSON_TYPES.get(str(fields[name]))
        wrong_bool = isinstance(value, bool) and bool not in (allowed or ())
        if allowed and (not isinstance(value, allowed) or wrong_bool):
            raise ValueError(f"{prefix}{name}={value!r}: must be of type {fields[name]}")


def _freeze(overrides: dict[str, Any]) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                        for k, v in overrides.items()))
