"""The paper's experiment matrix: which runs each claim needs, at each budget.

A claim names runs (`RunSpec`); runs are shared between claims (the Meetup ja run serves the
Meetup comparison, the attention maps, generalisation and the divergences), so a study trains
each one once, under DIR/runs/NAME.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from jaxja.config import TrainConfig, preset

# In report order. Each claim's section of REPORT.md says what it asserts.
CLAIMS = ("meetup", "staghunt", "colorgather", "attention", "mechanism", "generalisation",
          "experts", "divergences", "cost")
BASE_ENVS = {"meetup": "Meetup", "staghunt": "StagHunt", "colorgather": "ColorGather"}
METHOD_ORDER = ("ja", "attention", "maddpg", "ippo")
# The tasks of the mechanism's dose-response: where attending together matters.
MECHANISM_ENVS = {"meetup": "Meetup", "staghunt": "StagHunt"}


@dataclasses.dataclass(frozen=True)
class Budget:
    """How much each kind of run trains (env steps per seed) at one budget."""

    name: str
    preset: str
    seeds: int
    steps: dict[str, int]  # meetup, maddpg_meetup, staghunt, maddpg_staghunt, colorgather,
    #                        divergences, expert, novices, mechanism
    eval_every: dict[str, int]  # meetup, other
    generalisation_episodes: int
    attention_episodes: int
    sizes: dict[str, int]  # grid sizes per base env where the preset's do not fit
    cost_repeats: int
    variants: int | None = None  # variants evaluated per env (None: all; smoke: 1)
    bootstrap_reps: int = 2000  # rliable's resamples per interval
    note: str = ""  # what the report says of the budget itself
    betas: tuple[float, ...] = (0.0, 0.01, 0.1, 1.0)  # the mechanism's dose-response
    mechanism_seeds: int | None = None  # seeds per beta there (None: the study's seeds)
    grad_coef: float = 0.1  # the mechanism's gradient arm: bonus_grad_coef, no reward bonus
    claims: tuple[str, ...] = CLAIMS  # the claims this budget answers
    methods: tuple[str, ...] = METHOD_ORDER  # the methods its comparisons train


BUDGETS = {
    "smoke": Budget("smoke", "tiny", seeds=2, steps=dict(
        meetup=256, maddpg_meetup=256, staghunt=256, maddpg_staghunt=256, colorgather=256,
        divergences=256, expert=256, novices=256, mechanism=256),
        eval_every=dict(meetup=128, other=128), generalisation_episodes=2,
        attention_episodes=2, cost_repeats=2, sizes=dict(ColorGather=6, TaskList=6),
        variants=1, bootstrap_reps=100, betas=(0.0, 1.0),
        # 2 betas x 1 seed: the dose-response is the same program as its task's 2-seed ja run
        mechanism_seeds=1,
        note="The smoke budget checks the pipeline in minutes: its runs learn nothing and its "
             "verdicts mean nothing."),
    # Every method of a comparison trains the same env steps (MADDPG too), on the tasks as
    # the `small` preset learns them (docs/learning.md): ja reaches Meetup's meetings by
    # 491,520 steps and ColorGather's return by 81,920; the TaskList expert reaches the goal
    # in half its greedy episodes by 983,040 for one seed, 300k steps later for another: it
    # trains the preset's 1,966,080. StagHunt's stag is not learned. The mechanism's
    # dose-response trains 163,840 steps: where a bonus that dominates the reward held the
    # divergence lowest (docs/joint-attention.md).
    "cpu": Budget("cpu", "small", seeds=3, steps=dict(
        meetup=491_520, maddpg_meetup=491_520, staghunt=491_520, maddpg_staghunt=491_520,
        colorgather=245_760, divergences=491_520, expert=1_966_080, novices=491_520,
        mechanism=163_840),
        eval_every=dict(meetup=40_960, other=40_960), generalisation_episodes=30,
        attention_episodes=16, cost_repeats=5, sizes=dict(TaskList=8),
        note="3 seeds per run (the expert: 1), each method of a comparison at the same env "
             "steps. 3 seeds tell apart only differences larger than the spread between "
             "seeds; the paper's 5 sets of agents at its budget are `--budget paper`."),
    "paper": Budget("paper", "paper", seeds=5, steps=dict(
        meetup=25_000_000, maddpg_meetup=25_000_000, staghunt=25_000_000,
        maddpg_staghunt=25_000_000, colorgather=25_000_000, divergences=25_000_000,
        expert=25_000_000, novices=25_000_000, mechanism=5_000_000),
        eval_every=dict(meetup=500_000, other=500_000), generalisation_episodes=30,
        attention_episodes=30, cost_repeats=10, sizes={}, betas=(0.0, 1e-3, 1e-2, 1e-1)),
    # Where the paper saw the effect: StagHunt's stag, past 3M env steps per run, and Meetup
    # at twice the cpu budget; ja against attention and independent PPO (MADDPG, the slowest
    # to train, is left to the cpu budget); about 9 to 10 hours on 2 cores at the ~1,250
    # env-steps/s of 3 seeds of the `small` preset (bench/README.md).
    "night": Budget("night", "small", seeds=3, steps=dict(
        meetup=983_040, staghunt=3_194_880, mechanism=245_760),
        eval_every=dict(meetup=81_920, other=122_880, mechanism=40_960), generalisation_episodes=30,
        attention_episodes=16, cost_repeats=5, sizes={},
        claims=("meetup", "staghunt", "attention", "mechanism"),
        methods=("ja", "attention", "ippo"),
        note="The night budget answers the claims on the tasks where attending together "
             "matters (Meetup, StagHunt) at the training lengths where the paper saw the "
             "effect begin: 3 seeds, ja, attention and independent PPO at the same env steps "
             "(MADDPG is in the cpu budget)."),
}


@dataclasses.dataclass(frozen=True)
class RunSpec:
    name: str  # the directory under DIR/runs
    config: TrainConfig
    seeds: int
    needs: str | None = None  # a run that must finish first (the experts' run)
    rows: tuple[dict[str, Any], ...] = ()  # a sweep's lanes (seed and traced settings)

    @property
    def lanes(self) -> int:
        """The run's lanes: its rows, or one per seed."""
        return len(self.rows) or self.seeds


def _config(budget: Budget, env: str, method: str, steps: str,
            env_overrides: dict[str, Any] | None = None, **extra: Any) -> TrainConfig:
    """The preset's config, the budget's steps and grid size, then `env_overrides`."""
    every = budget.eval_every.get(steps) or budget.eval_every[
        "meetup" if env == "Meetup" else "other"]
    cfg = preset(budget.preset, env=env, method=method, total_steps=budget.steps[steps],
                 eval_every=every, **extra)
    size = budget.sizes.get(env.split("-")[0])
    overrides = dict(cfg.env_overrides) | ({"size": size} if size else {}) | (
        env_overrides or {})
    return cfg.replace(env_overrides=overrides)


def run_specs(budget: Budget, seeds: int) -> dict[str, RunSpec]:
    """Every run of the study, by name."""
    specs: dict[str, RunSpec] = {}

    def add(name: str, cfg: TrainConfig, n: int = seeds, needs: str | None = None) -> None:
        specs[name] = RunSpec(name, cfg, n, needs)

    for claim, env in BASE_ENVS.items():
        for method in _methods(claim, budget.methods):
            steps = f"maddpg_{claim}" if method == "maddpg" else claim
            if steps in budget.steps:
                add(f"{claim}-{method}", _config(budget, env, method, steps))
    per_beta = budget.mechanism_seeds or seeds
    for task, env in MECHANISM_ENVS.items():  # one program: beta is a traced setting
        rows = tuple({"seed": s, "beta_max": b} for b in budget.betas for s in range(per_beta))
        specs[f"mechanism-{task}"] = RunSpec(f"mechanism-{task}", _config(
            budget, env, "ja", "mechanism"), per_beta, rows=rows)
        # the divergence descended through the attention instead (not the paper's): whether
        # the agents can attend jointly at all, and what that does to the task
        add(f"mechanism-{task}-grad", _config(budget, env, "ja", "mechanism", beta_max=0.0,
                                              bonus_grad_coef=budget.grad_coef))
    if "divergences" in budget.claims:
        for divergence in ("kl", "clipped_jsd"):
            add(f"meetup-ja-{divergence}", _config(budget, "Meetup", "ja", "divergences",
                                                   divergence=divergence))
    if "experts" not in budget.claims:
        return specs
    add("tasklist-expert", _config(budget, "TaskList", "attention", "expert",
                                   env_overrides={"num_agents": 1}), n=1)
    expert_dir = "../tasklist-expert"  # from the novices' run directories (movable)
    for name, method, experts in (("tasklist-novices-ja", "ja", expert_dir),
                                  ("tasklist-novices-attention", "attention", expert_dir),
                                  ("tasklist-alone-ja", "ja", "")):
        cfg = _config(budget, "TaskList-Experts", method, "novices", experts=experts,
                      expert_agents=(0,) if experts else ())
        add(name, cfg, needs="tasklist-expert" if experts else None)
    return specs


def _methods(claim: str, methods: tuple[str, ...]) -> tuple[str, ...]:
    """The methods of a task's comparison, in the paper's order."""
    return tuple(m for m in methods if claim != "colorgather" or m in ("ja", "attention"))


def claim_runs(claim: str, methods: tuple[str, ...] = METHOD_ORDER) -> tuple[str, ...]:
    """The runs a claim reads, when its comparisons train `methods`."""
    if claim in BASE_ENVS:
        return tuple(f"{claim}-{m}" for m in _methods(claim, methods))
    return {
        "attention": ("meetup-ja", "meetup-attention", "staghunt-ja", "staghunt-attention"),
        "mechanism": tuple(f"mechanism-{t}{arm}" for t in MECHANISM_ENVS for arm in ("", "-grad")),
        "generalisation": tuple(f"{c}-{m}" for c in BASE_ENVS for m in _methods(c, methods)),
        "experts": ("tasklist-expert", "tasklist-novices-ja", "tasklist-novices-attention",
                    "tasklist-alone-ja"),
        "divergences": ("meetup-ja", "meetup-ja-kl", "meetup-ja-clipped_jsd"),
        "cost": (),
    }[claim]


def parse_claims(text: str | None, allowed: tuple[str, ...] = CLAIMS) -> tuple[str, ...]:
    """'meetup,cost' -> ('meetup', 'cost'); None -> every claim `allowed` (a budget's).
    Other names raise."""
    if not text:
        return allowed
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    unknown = [n for n in names if n not in allowed]
    if unknown or not names:
        raise ValueError(f"--only {text!r}: unknown claim(s) {unknown}; allowed: "
                         f"{', '.join(allowed)}")
    return tuple(c for c in CLAIMS if c in names)
