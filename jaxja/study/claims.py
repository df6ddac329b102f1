"""One function per claim of the paper: read the study's runs, measure, draw, and say whether
the claim holds at this budget (`Section`)."""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Any

import numpy as np

from jaxja.figures.curves import plot_runs
from jaxja.run.rundir import RunDir
from jaxja.study import measures, stats
from jaxja.study.execute import chunks_done, run_dir
from jaxja.study.matrix import BASE_ENVS, MECHANISM_ENVS, Budget, RunSpec, claim_runs


@dataclasses.dataclass
class Section:
    claim: str
    title: str
    paper: str  # what the paper claims
    runs: list[str]  # the runs it reads
    lines: list[str]  # the section's numbers and tables (markdown)
    verdict: str
    why: str
    figures: list[str] = dataclasses.field(default_factory=list)
    numbers: dict[str, Any] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class Context:
    out: pathlib.Path
    budget: Budget
    specs: dict[str, RunSpec]
    _rows: dict[str, list[dict[str, float]]] = dataclasses.field(default_factory=dict)

    def rows(self, name: str) -> list[dict[str, float]]:
        if name not in self._rows:
            self._rows[name] = RunDir(run_dir(self.out, name)).metrics()
        return self._rows[name]

    def finished(self, name: str) -> bool:
        path = run_dir(self.out, name)
        return RunDir(path).started and chunks_done(path) >= self.specs[name].config.num_chunks

    def claim_runs(self, claim: str) -> tuple[str, ...]:
        """The runs a claim reads at this budget."""
        return claim_runs(claim, self.budget.methods)

    def available(self, claim: str) -> tuple[str, ...]:
        """The claim's runs that have finished (a partial claim is measured on them)."""
        return tuple(n for n in self.claim_runs(claim) if self.finished(n))

    def random(self, name: str) -> float:
        cfg = self.specs[name].config
        return measures.cached(self.out / "evals" / f"random-{cfg.env}-{name}.json",
                               lambda: {"return": measures.random_return(cfg)})["return"]

    def compare(self, a: np.ndarray, b: np.ndarray) -> stats.Comparison:
        return stats.compare(a, b, reps=self.budget.bootstrap_reps)

    def figure(self, name: str) -> pathlib.Path:
        (self.out / "figures").mkdir(parents=True, exist_ok=True)
        return self.out / "figures" / name


def _label(name: str) -> str:
    return name.split("-", 1)[1]


def _curves(ctx: Context, names: tuple[str, ...], panels: tuple[tuple[str, str], ...],
            file: str, title: str, baseline: str | None = None) -> str:
    runs = {_label(n): ctx.rows(n) for n in names}
    base = {"eval_return": ctx.random(baseline)} if baseline else None
    plot_runs(runs, ctx.figure(file), title=title, panels=panels, baselines=base, dpi=80)
    return f"figures/{file}"


def _iqm_figure(ctx: Context, names: tuple[str, ...], key: str, label: str, file: str,
                title: str) -> str:
    """Sample-efficiency curves: the IQM over seeds at each evaluation point, with its 95%
    stratified-bootstrap interval (rliable)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5, 3.5), dpi=80)
    ax = fig.subplots()
    for n in names:
        steps, (iqm, low, high) = stats.iqm_curves(ctx.rows(n), key, ctx.budget.bootstrap_reps)
        line, = ax.plot(steps, iqm, label=_label(n))
        ax.fill_between(steps, low, high, color=line.get_color(), alpha=0.2)
    ax.set_xlabel("env steps")
    ax.set_ylabel(f"IQM {label}")
    ax.set_title(f"{title}: IQM over {ctx.specs[names[0]].seeds} seeds, 95% CI", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(ctx.figure(file))
    return f"figures/{file}"


def _pairs(ctx: Context, names: tuple[str, ...], key: str,
           last: int | None = None) -> tuple[list[str], list[str], list[str]]:
    """Each consecutive pair compared up to the last step both reached: (signs, words for
    the verdict's why, table lines)."""
    signs, words, lines = [], [], []
    for a, b in zip(names, names[1:], strict=False):
        upto = min(stats.last_step(ctx.rows(a)), stats.last_step(ctx.rows(b)))
        va = stats.per_seed(ctx.rows(a), key, upto, last)
        vb = stats.per_seed(ctx.rows(b), key, upto, last)
        c = ctx.compare(va, vb)
        signs.append(c.sign)
        words.append(stats.pair_words(f"{_label(a)} > {_label(b)}", c))
        lines.append(f"| {_label(a)} vs {_label(b)} | {upto:,.0f} | {stats.interval(c.iqm_a)} | "
                     f"{stats.interval(c.iqm_b)} | {stats.interval(c.improvement)} | {c.sign} |")
    head = ["| pair | up to step | first: IQM [95% CI] | second: IQM [95% CI] | "
            "P(first > second) [95% CI] | result |", "|---|---|---|---|---|---|"]
    return signs, words, head + lines


def _finals(ctx: Context, names: tuple[str, ...], keys: tuple[str, ...]) -> list[str]:
    """A table: each run's last 3 evaluation points, per metric, mean ± std over seeds."""
    lines = ["| run | steps | " + " | ".join(keys) + " |", "|---" * (len(keys) + 2) + "|"]
    for n in names:
        rows = ctx.rows(n)
        vals = [stats.fmt(stats.per_seed(rows, k, last=3)) for k in keys]
        lines.append(f"| {_label(n)} | {stats.last_step(rows):,.0f} | " + " | ".join(vals) + " |")
    return lines


def _section(ctx: Context, claim: str, title: str, paper: str, lines: list[str], verdict: str,
             why: str, figures: list[str], numbers: dict | None = None) -> Section:
    """A claim measured on fewer runs than it needs is inconclusive."""
    missing = [n for n in ctx.claim_runs(claim) if not ctx.finished(n)]
    if missing:
        why += f"; not finished yet: {', '.join(missing)}"
        lines = [f"**Partial:** {', '.join(missing)} not finished yet; measured on the "
                 "others.", ""] + lines
        verdict = stats.INCONCLUSIVE
    return Section(claim, title, paper, list(ctx.claim_runs(claim)), lines, verdict, why,
                   figures, numbers or {})


def meetup(ctx: Context) -> Section:
    names = ctx.available("meetup")
    # the sampled policy's meetings too: MADDPG's greedy actors stall where agents block each
    # other, and openai/maddpg (the paper's MADDPG) acts by sampling
    panels = (("eval_return", "greedy return"), ("eval_meetings", "meetings per episode"),
              ("eval_length", "episode length"), ("eval_stoch_return", "stochastic return"),
              ("eval_stoch_meetings", "meetings (stochastic)"))
    fig = _curves(ctx, names, panels, "meetup.png", "Meetup", baseline=names[0])
    iqm = _iqm_figure(ctx, names, "eval_meetings", "meetings per episode", "meetup-iqm.png",
                      "Meetup")
    signs, words, pairs = _pairs(ctx, names, "eval_return")
    meet_signs, _, meet_pairs = _pairs(ctx, names, "eval_meetings")
    lines = _finals(ctx, names, ("eval_return", "eval_meetings", "eval_length",
                                 "eval_stoch_return", "eval_stoch_meetings")) + [
        "", f"Random policy: {ctx.random(names[0]):.2f}.", "",
        "Greedy return (the paper's measure) averaged over the evaluation points up to the "
        "last step both runs of a pair reached (over training):", ""] + pairs + [
        "", "The same for the meetings per episode (the task's own success measure):",
        ""] + meet_pairs
    verdict = stats.ordered_verdict(signs)
    return _section(ctx, "meetup", "Meetup: ja > attention > MADDPG > ippo (5.1, Figure 3)",
                    "ja learns fastest, then attention without the bonus, then MADDPG, then "
                    "independent PPO.", lines, verdict,
                    f"greedy return over training: {'; '.join(words)}; meetings, the same "
                    f"pairs: {' '.join(meet_signs)}", [fig, iqm])


def staghunt(ctx: Context) -> Section:
    names = ctx.available("staghunt")
    panels = (("eval_stags_hunted", "stags hunted per episode"),
              ("eval_return", "greedy return"), ("eval_stoch_stags_hunted", "stags (stochastic)"))
    fig = _curves(ctx, names, panels, "staghunt.png", "StagHunt", baseline=names[0])
    iqm = _iqm_figure(ctx, names, "eval_stags_hunted", "stags per episode",
                      "staghunt-iqm.png", "StagHunt")
    ja = stats.per_seed(ctx.rows(names[0]), "eval_stags_hunted", last=3)
    signs, words, lines = [], [], _finals(ctx, names, ("eval_stags_hunted", "eval_return",
                                                       "eval_stoch_stags_hunted")) + [""]
    for other in names[1:]:
        c = ctx.compare(ja, stats.per_seed(ctx.rows(other), "eval_stags_hunted", last=3))
        signs.append(c.sign)
        words.append(stats.pair_words(f"ja > {_label(other)}", c))
        lines.append(f"- ja vs {_label(other)}, stags: {c.text()}")
    verdict = stats.ordered_verdict(signs)
    why = (f"stags per greedy episode, last 3 evaluations: ja hunts {np.mean(ja):.2f}; "
           + "; ".join(words))
    return _section(ctx, "staghunt", "StagHunt: only ja learns to hunt the stag (5.1)",
                    "only agents with the joint-attention bonus learn to hunt the stag "
                    "together.", lines, verdict, why, [fig, iqm])


def colorgather(ctx: Context) -> Section:
    names = ctx.claim_runs("colorgather")
    panels = (("eval_return", "greedy return"), ("eval_coins_collected", "coins collected"))
    fig = _curves(ctx, names, panels, "colorgather.png", "ColorGather", baseline=names[0])
    iqm = _iqm_figure(ctx, names, "eval_return", "greedy return", "colorgather-iqm.png",
                      "ColorGather")
    ja, att = (stats.per_seed(ctx.rows(n), "eval_return", last=3) for n in names)
    c = ctx.compare(ja, att)
    rnd = ctx.random(names[0])
    learned = min(np.mean(ja), np.mean(att)) > rnd
    lines = _finals(ctx, names, ("eval_return", "eval_coins_collected")) + [
        "", f"Random policy: {rnd:.2f}. ja vs attention: {c.text()}."]
    if c.sign != stats.SAME:
        verdict, why = stats.NOT_REPRODUCED, "ja and attention differ beyond seed noise"
    elif not learned:
        verdict, why = stats.INCONCLUSIVE, "not told apart, but not above the random policy"
    else:
        verdict, why = stats.REPRODUCED, "not told apart, both above the random policy"
    return _section(ctx, "colorgather", "ColorGather: ja about equal to attention (5.1)",
                    "the bonus neither helps nor hurts much in ColorGather.", lines, verdict,
                    why, [fig, iqm])


def attention(ctx: Context) -> Section:
    """On the tasks where attending together matters (Meetup, StagHunt): ja against
    attention, by the steps where all agents' top cell is one cell and by the mean pairwise
    JSD of their maps."""
    from jaxja.study.pictures import attention_pictures

    names = ctx.claim_runs("attention")
    episodes = ctx.budget.attention_episodes
    got = {n: measures.cached(ctx.out / "evals" / f"mutual-{n}.json",
                              lambda n=n: measures.mutual_attention(run_dir(ctx.out, n),
                                                                    episodes))
           for n in names}
    lines = ["| run | steps where all agents' top cell is the same | mean pairwise JSD |",
             "|---|---|---|"] + [
        f"| {n} | {stats.fmt(np.array(got[n]['shared_top_cell']))} | "
        f"{stats.fmt(np.array(got[n]['jsd']), 3)} |" for n in names] + [
        "", f"Over {episodes} greedy episodes per seed.", ""]
    signs, words = [], []
    for ja, att in zip(names[::2], names[1::2], strict=True):
        top = ctx.compare(np.array(got[ja]["shared_top_cell"]),
                          np.array(got[att]["shared_top_cell"]))
        jsd = ctx.compare(np.array(got[att]["jsd"]), np.array(got[ja]["jsd"]))
        signs += [top.sign, jsd.sign]
        env = ja.split("-")[0]
        words += [stats.pair_words(f"{env}: ja shares its top cell more", top),
                  stats.pair_words(f"{env}: ja's JSD < attention's", jsd)]
        lines += [f"- {env}, ja vs attention, shared top cell: {top.text(3)}",
                  f"- {env}, attention vs ja, JSD: {jsd.text(3)}"]
    figures = attention_pictures(ctx.out, names, ctx.figure)
    return _section(ctx, "attention", "Attention maps: ja agents attend to the same cells "
                    "(Figure 4)", "agents trained with the bonus attend to the same elements "
                    "more than agents with attention alone (Meetup and StagHunt).", lines,
                    stats.ordered_verdict(signs),
                    "; ".join(words), figures, {"mutual": got})


def mechanism(ctx: Context) -> Section:
    """The bonus's dose-response: one ja program per task, beta_max swept as a traced setting;
    each beta's training-time JSD against beta 0's, at the end of training and over it. Beside
    it, the gradient arm (the divergence descended through the attention, no reward bonus)
    against beta 0: whether the agents can attend jointly at all, and what it does to the
    task. The verdict is the paper's mechanism's, the reward's."""
    from jaxja.study import dose

    lines, signs, words, figures, numbers = [], [], [], [], {}
    for task, env in MECHANISM_ENVS.items():
        name = f"mechanism-{task}"
        if not ctx.finished(name):
            continue
        rows = ctx.rows(name)
        table = dose.dose_table(rows, "beta_max", env, reps=ctx.budget.bootstrap_reps)
        numbers[env] = table
        dose.plot_dose(table, rows, ctx.figure(f"{name}.png"))
        figures.append(f"figures/{name}.png")
        held = [e["value"] for e, over in zip(table["divergence"][1:],
                                              table["divergence_over_training"][1:], strict=True)
                if e["vs_smallest"]["sign"] == over["vs_smallest"]["sign"] == stats.BELOW]
        signs.append(stats.ABOVE if held else stats.SAME)
        words.append(f"{env}: " + (f"lower JSD than beta 0 at the end and over training at "
                                   f"beta {', '.join(f'{b:g}' for b in held)}" if held else
                                   "no beta lowers the JSD below beta 0's at the end and over "
                                   "training"))
        lines += [dose.section(table, name), ""]
        if ctx.finished(f"{name}-grad"):
            grad_lines, grad_words = _gradient_arm(ctx, name, env, rows)
            lines += grad_lines + [""]
            words.append(grad_words)
    lines += ["The bonus makes attention joint on a task when some beta's training-time JSD "
              "is lower than beta 0's beyond seed noise (P(value > 0) below 0.5) both at the "
              "end of training and averaged over it. The task's own measure at each beta says "
              "what the bonus costs. The gradient arm is not the paper's mechanism: it tells "
              "whether the agents can make their attention joint when a signal reaches it, and "
              "whether joint attention then helps the task."]
    return _section(ctx, "mechanism", "The mechanism: the bonus makes attention joint (4.2)",
                    "the joint-attention bonus lowers the divergence between the agents' "
                    "attention maps, the more so the larger its weight.", lines,
                    stats.ordered_verdict(signs), "; ".join(words), figures, numbers)


def _gradient_arm(ctx: Context, name: str, env: str,
                  dose_rows: list[dict[str, float]]) -> tuple[list[str], str]:
    """The gradient arm against beta 0 of the dose program, up to the steps both reached,
    on the last 3 evaluations: table lines and the verdict's words."""
    from jaxja.study import dose

    base = [r for r in dose_rows if r["beta_max"] == 0]
    grad = ctx.rows(f"{name}-grad")
    upto = min(stats.last_step(base), stats.last_step(grad))
    coef = ctx.specs[f"{name}-grad"].config.bonus_grad_coef
    lines = [f"**{name}-grad**: bonus_grad_coef {coef:g} and no reward bonus, against beta 0 "
             f"above, the last 3 evaluations up to step {upto:,.0f} (IQM [95% CI]; "
             "P(gradient arm > beta 0) [95% CI]):", "",
             "| measure | beta 0 | gradient arm | P(gradient arm > beta 0) | result |",
             "|---|---|---|---|---|"]
    told = []
    for key, label in dose.measures(env):
        if key not in grad[0] or key not in base[0]:
            continue
        c = ctx.compare(stats.per_seed(grad, key, upto, 3), stats.per_seed(base, key, upto, 3))
        lines.append(f"| {label} | {stats.interval(c.iqm_b)} | {stats.interval(c.iqm_a)} | "
                     f"{stats.interval(c.improvement)} | {c.sign} |")
        if key in ("divergence", "eval_shared_top_cell") or key == dose.TASK.get(env, ("",))[0]:
            told.append(f"{label.split(',')[0]} {c.sign}")
    return lines, f"{env}, gradient arm against beta 0: {', '.join(told)}"


def generalisation(ctx: Context) -> Section:
    episodes = ctx.budget.generalisation_episodes
    lines, signs, words, numbers = [], [], [], {}
    for claim, env in BASE_ENVS.items():
        names = tuple(n for n in ctx.available("generalisation") if n.startswith(claim + "-"))
        if not names:
            continue
        table = {n: {v: measures.cached(
            ctx.out / "evals" / f"{n}@{v}.json",
            lambda n=n, v=v: measures.generalisation(run_dir(ctx.out, n), v, episodes))
            for v in measures.variants(env)[:ctx.budget.variants]} for n in names}
        numbers[env] = table
        lines += _variant_table(env, table) + [""]
        ja = _mean_over_variants(table[names[0]])
        for other in names[1:]:
            theirs = _mean_over_variants(table[other])
            if ja is not None and theirs is not None:
                c = ctx.compare(ja, theirs)
                signs.append(c.sign)
                words.append(stats.pair_words(f"{env}: ja > {_label(other)}", c))
                lines.append(f"- {env}, ja vs {_label(other)} over the variants: {c.text()}")
        lines.append("")
    return _section(ctx, "generalisation", "Generalisation: zero-shot on the variants (5.2)",
                    f"ja agents do better than the others on unseen variants ({episodes} "
                    "greedy episodes per variant and seed).", lines,
                    stats.ordered_verdict(signs), "mean return over the variants: "
                    + "; ".join(words), [], numbers)


def _variant_table(env: str, table: dict[str, dict[str, dict]]) -> list[str]:
    variants = list(next(iter(table.values())))
    lines = [f"**{env}**", "", "| method | " + " | ".join(variants) + " |",
             "|---" * (len(variants) + 1) + "|"]
    for name, row in table.items():
        cells = [stats.fmt(np.array(r["eval_return"])) if "error" not in r else "n/a"
                 for r in row.values()]
        lines.append(f"| {_label(name)} | " + " | ".join(cells) + " |")
    errors = {r["env"]: r["error"] for row in table.values() for r in row.values()
              if "error" in r}
    return lines + [f"- n/a on {v}: {e}" for v, e in errors.items()]


def _mean_over_variants(row: dict[str, dict]) -> np.ndarray | None:
    values = [np.array(r["eval_return"]) for r in row.values() if "error" not in r]
    return np.mean(values, axis=0) if values else None


# The expert has learned the task when its greedy policy reaches the goal in half its
# episodes (docs/learning.md's target).
EXPERT_GOAL = 0.5


def experts(ctx: Context) -> Section:
    expert, *novices = ctx.claim_runs("experts")
    for rows in (ctx.rows(n) for n in novices):
        for r in rows:  # the novices are agents 1 and 2 (the expert fills position 0)
            r["novice_return"] = (r["eval_return_agent1"] + r["eval_return_agent2"]) / 2
    panels = (("novice_return", "novices' greedy return (per agent)"),
              ("eval_stoch_return", "all agents, stochastic"))
    fig = _curves(ctx, tuple(novices), panels, "experts.png", "TaskList-Experts")
    signs, words, pairs = _pairs(ctx, tuple(novices), "novice_return")
    rows = ctx.rows(expert)
    goal, sampled = (stats.per_seed(rows, k, last=3)
                     for k in ("eval_goals_reached", "eval_stoch_goals_reached"))
    lines = [f"The expert (TaskList alone, attention, 1 seed, "
             f"{ctx.budget.steps['expert']:,} steps) reaches the goal (after all five tasks) "
             f"in {stats.fmt(goal)} of its greedy episodes and {stats.fmt(sampled)} of its "
             f"sampled ones (it samples beside the novices), over its last 3 evaluations; "
             f"greedy return {stats.fmt(stats.per_seed(rows, 'eval_return', last=3))}.",
             ""] + _finals(
        ctx, tuple(novices), ("novice_return", "eval_tasks_completed")) + [
        "", "Novices' return averaged over training:", ""] + pairs
    verdict = stats.ordered_verdict(signs)
    why = "novices' return over training: " + "; ".join(words)
    if np.mean(goal) < EXPERT_GOAL:
        verdict, why = stats.INCONCLUSIVE, f"the expert did not learn the task ({why})"
    return _section(ctx, "experts", "Social learning with an expert: TaskList (5.3)",
                    "novices beside a frozen expert learn faster with the bonus than without "
                    "it, and both faster than alone.", lines, verdict, why, [fig])


def divergences(ctx: Context) -> Section:
    names = ctx.available("divergences")
    upto = min(stats.last_step(ctx.rows(n)) for n in names)
    rows = {("jsd" if n == "meetup-ja" else n.rsplit("-", 1)[1]): [
        r for r in ctx.rows(n) if r["env_steps"] <= upto] for n in names}
    plot_runs(rows, ctx.figure("divergences.png"), "Meetup: the bonus's divergence",
              panels=(("eval_return", "greedy return"), ("eval_meetings", "meetings")),
              baselines={"eval_return": ctx.random(names[0])}, dpi=80)
    values = {k: stats.per_seed(v, "eval_return") for k, v in rows.items()}
    signs, words = [], []
    lines = [f"Greedy return averaged over training up to step {upto:,.0f}:", ""]
    for k, v in values.items():
        lines.append(f"- {k}: {stats.fmt(v)}")
    for other in (k for k in values if k != "jsd"):
        c = ctx.compare(values["jsd"], values[other])
        signs.append(c.sign)
        words.append(f"jsd vs {other} {c.sign} (P {stats.interval(c.improvement)})")
        lines.append(f"- jsd vs {other}: {c.text()}")
    learned = np.mean(values["jsd"]) > ctx.random(names[0])
    pairs = "; ".join(words)
    if any(s != stats.SAME for s in signs):
        verdict, why = stats.NOT_REPRODUCED, f"a divergence differs beyond seed noise: {pairs}"
    else:
        verdict = stats.REPRODUCED if learned else stats.INCONCLUSIVE
        why = f"no divergence told apart: {pairs}" + ("" if learned else ", none above random")
    return _section(ctx, "divergences", "Divergences: KL, JSD and clipped JSD (appendix)",
                    "no significant difference between the three divergences in Meetup.",
                    lines, verdict, why, ["figures/divergences.png"])


COST_EVAL = "cost.json"  # under DIR/evals: measured once, when the cost claim is asked for


def cost(ctx: Context) -> Section:
    got = measures.cached(ctx.out / "evals" / COST_EVAL, lambda: measures.update_costs(
        {m: ctx.specs[f"meetup-{m}"].config for m in ("attention", "ja")},
        ctx.budget.cost_repeats))
    flops = got["ja"]["flops"] / got["attention"]["flops"]
    time = got["ja"]["seconds"] / got["attention"]["seconds"]
    lines = ["| method | GFLOP, XLA's count (loop bodies once) | seconds per update | "
             "agent-steps/s |",
             "|---|---|---|---|"] + [
        f"| {m} | {g['flops'] / 1e9:.2f} | {g['seconds']:.3f} | {g['agent_steps_per_s']:,.0f} |"
        for m, g in got.items()] + [
        "", f"ja / attention: {flops:.3f} in FLOPs, {time:.3f} in time (median of "
        f"{ctx.budget.cost_repeats} updates of one seed each, the two methods timed in turn "
        "in the study's process; other load on the machine is not controlled). The claim "
        "holds when the FLOPs agree within 2% and ja takes at most 10% longer. XLA counts "
        "each loop body once, whatever its trip count, so the GFLOP are not the update's "
        "total (bench/train_throughput.py counts that); both methods run the same loops, so "
        "their ratio shows any extra network pass."]
    ok = abs(flops - 1) < 0.02 and time <= 1.10
    return _section(ctx, "cost", "Cost: the bonus adds no network pass (4.2)",
                    "the joint-attention bonus reuses the attention maps of the forward pass.",
                    lines, stats.REPRODUCED if ok else stats.NOT_REPRODUCED,
                    f"FLOPs ratio {flops:.3f} (within 2%: {abs(flops - 1) < 0.02}), time ratio "
                    f"{time:.3f} (at most 1.10: {time <= 1.10})", [], got)


ANALYSES = {"meetup": meetup, "staghunt": staghunt, "colorgather": colorgather,
            "attention": attention, "mechanism": mechanism, "generalisation": generalisation,
            "experts": experts, "divergences": divergences, "cost": cost}
