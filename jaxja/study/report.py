"""DIR/REPORT.md and DIR/results.json from the claims' sections."""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import pathlib
import platform
from typing import Any

import jax

from jaxja.run import rundir
from jaxja.study.claims import Section
from jaxja.study.matrix import BUDGETS, CLAIMS, Budget, RunSpec, run_specs
from jaxja.study.stats import mean_std, per_seed


def run_table(specs: dict[str, RunSpec], preset: str,
              out: pathlib.Path | None = None) -> list[str]:
    """What was run: one row per run, with the env steps it has trained in `out`."""
    from jaxja.study.execute import chunks_done, run_dir

    lines = ["| run | env | method | seeds | env steps per seed | trained | preset | settings |",
             "|---|---|---|---|---|---|---|---|"]
    for spec in specs.values():
        c = spec.config
        env = ", ".join(f"{k}={v}" for k, v in c.env_overrides)
        done = chunks_done(run_dir(out, spec.name)) if out is not None else c.num_chunks
        trained = ("all" if done >= c.num_chunks else "not started" if not done
                   else f"{done * c.steps_per_chunk:,}")
        extra = [f"divergence={c.divergence}"] if c.method == "ja" else []
        if c.bonus_grad_coef:
            extra.append(f"bonus_grad_coef={c.bonus_grad_coef}, beta_max={c.beta_max}")
        if c.experts:
            extra.append(f"experts at {list(c.expert_positions(3))} from "
                         f"{pathlib.Path(c.experts).name}")
        if spec.rows:  # one program over a traced setting
            swept = [k for k in spec.rows[0] if k != "seed"]
            extra += [f"{k} in {sorted({r[k] for r in spec.rows})} (one program)"
                      for k in swept]
        lines.append(f"| {spec.name} | {c.env} ({env}) | {c.method} | {spec.seeds} | "
                     f"{c.num_chunks * c.steps_per_chunk:,} | {trained} | {preset} | "
                     f"{'; '.join(extra)} |")
    return lines


def verdict_table(claims: dict[str, dict[str, Any]], missing: dict[str, str],
                  report: str = "") -> list[str]:
    """The verdicts' table: a row per claim (its title linking to its section of `report`,
    its verdict and why), or why it was not measured; also the README's, from results.json."""
    lines = ["| claim | verdict | why |", "|---|---|---|"]
    for claim in CLAIMS:
        if claim in claims:
            c = claims[claim]
            lines.append(f"| [{c['title']}]({report}#{claim}) | **{c['verdict']}** | "
                         f"{c['why']} |")
        elif claim in missing:
            lines.append(f"| {claim} | not measured | {missing[claim]} |")
    return lines


def readme_verdicts(results: dict[str, Any], report: str) -> list[str]:
    """A study's verdicts for another page (the README), from its results.json: the claims of
    its budget, each linking to its section of `report`."""
    planned = results["budget"].get("claims", CLAIMS)
    return verdict_table(results["claims"], {c: why for c, why in results.get(
        "missing", {}).items() if c in planned}, report)


def write_report(out: pathlib.Path, budget: Budget, specs: dict[str, RunSpec],
                 sections: dict[str, Section], missing: dict[str, str],
                 seconds: float) -> pathlib.Path:
    """REPORT.md (every claim: its section, or why it is missing) and results.json."""
    lines = [f"# jaxja reproduce: the paper's claims at the `{budget.name}` budget", "",
             _machine(seconds, budget, out, specs), "", "## Verdicts", ""]
    lines += verdict_table({c: dataclasses.asdict(s) for c, s in sections.items()}, missing)
    for claim, s in sections.items():
        lines += ["", f'<a id="{claim}"></a>', f"## {s.title}", "", f"The paper: {s.paper}",
                  "", f"**Verdict: {s.verdict}** ({s.why}).", "",
                  f"Runs: {', '.join(f'`{r}`' for r in s.runs) or 'none'}.", ""]
        lines += [f"![{s.claim}]({f})" for f in s.figures] + [""] + s.lines
    lines += ["", "## What was run", "", f"Preset `{budget.preset}` for every run (its settings "
              "are in each run's config.json); greedy evaluation as in the paper.", ""]
    lines += run_table(specs, budget.preset, out)
    path = out / "REPORT.md"
    rundir.replace_text(path, "\n".join(lines) + "\n")  # a kill leaves the old or the new
    results = {"budget": dataclasses.asdict(budget), "seconds": seconds,
               "claims": {c: _jsonable(dataclasses.asdict(s)) for c, s in sections.items()},
               "missing": missing, "runs": {n: _run_summary(out, s) for n, s in specs.items()}}
    rundir.replace_text(out / "results.json", json.dumps(results, indent=1))
    return path


def _machine(seconds: float, budget: Budget, out: pathlib.Path,
             specs: dict[str, RunSpec]) -> str:
    from jaxja.run.machine import code_version

    return (f"Written {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC by `jaxja "
            f"reproduce --budget {budget.name}` (jaxja {code_version()}) on "
            f"{platform.machine()} with "
            f"{os.cpu_count()} CPU cores ({jax.devices()[0].platform}), jax {jax.__version__}; "
            f"training and measuring took {seconds / 60:.0f} minutes in this invocation, and "
            f"the runs' chunks {_hours_text(_chunk_hours(out, specs))} (every invocation, "
            f"compilation left out); load average {os.getloadavg()[2]:.1f} over "
            f"the 15 minutes before this was written. {_code_text(out, specs)}"
            f"{_memory_text(out, specs)}"
            "Tables of final values give mean ± standard deviation over seeds. Comparisons "
            "use rliable: the IQM of each side with its 95% stratified-bootstrap interval, "
            "and P(first > second) with its interval; a pair "
            "holds (>) when that interval lies above 0.5, is reversed (<) below 0.5, and is "
            "not told apart (~) otherwise. A claimed order is reproduced when every pair of "
            "it holds and not reproduced otherwise; a claimed equality is reproduced when not "
            "told apart on runs that learned; a claim is inconclusive only when a run it "
            "needs did not learn its task or has not finished."
            + (" " + budget.note if budget.note else "")
            + " " + _paper_budget())


# FLOPs per env step of the paper's network on Meetup 12x12 (3 agents, 4 epochs), as
# bench/train_throughput.py counts them (bench/results/train_throughput.json, config `paper`:
# 65.3 GFLOP per PPO update and 90.4 per MADDPG update of 256 env steps)
PAPER_FLOPS_PER_STEP = {"ppo": 255e6, "maddpg": 353e6}
H100_FP32_FLOPS = 67e12  # the H100 SXM's dense fp32 peak, per NVIDIA's data sheet


def _paper_budget() -> str:
    """The `paper` budget's matrix in one sentence, for the accelerator it needs, with the
    time it would take at one GPU's peak (a bound: the fraction of peak is not measured)."""
    specs = run_specs(BUDGETS["paper"], BUDGETS["paper"].seeds)
    steps = sum(s.config.total_steps * s.lanes for s in specs.values())
    flops = sum(s.config.total_steps * s.lanes * PAPER_FLOPS_PER_STEP[
        "maddpg" if s.config.method == "maddpg" else "ppo"] for s in specs.values())
    single = [n for n, s in specs.items() if s.seeds == 1]
    return (f"The `paper` budget trains {len(specs)} runs of {BUDGETS['paper'].seeds} seeds "
            f"({', '.join(single) or 'none'}: 1) at the paper's sizes, {steps / 1e9:.2f} "
            "billion env steps in all. At the FLOPs "
            "per env step that bench/train_throughput.py counts for the paper's network on "
            f"Meetup 12x12 (taken for every env), that is {flops:.1e} FLOP: "
            f"{flops / H100_FP32_FLOPS / 3600:.1f} hours on one H100 at its fp32 peak, and that "
            "time over the fraction of the peak it reaches, which was not measured "
            "(`bench/train_throughput.py --configs paper` measures it on an accelerator).")


def _code_text(out: pathlib.Path, specs: dict[str, RunSpec]) -> str:
    """'The runs' code: jaxja 0.1.0+abc1234 (4 runs), not recorded (2 runs). ' from
    machines.jsonl (the code of each `train` call, recorded since 0.1.0)."""
    from jaxja.run.machine import read_machines
    from jaxja.study.execute import run_dir

    runs: dict[str, set[str]] = {}
    for spec in specs.values():
        for m in read_machines(run_dir(out, spec.name)):
            code = f"jaxja {m['jaxja']}" if "jaxja" in m else "not recorded"
            runs.setdefault(code, set()).add(spec.name)
    if not runs:
        return ""
    parts = [f"{code} ({len(names)} run{'s' if len(names) > 1 else ''})"
             for code, names in sorted(runs.items())]
    return f"The runs' code: {', '.join(parts)}. "


def _memory_text(out: pathlib.Path, specs: dict[str, RunSpec]) -> str:
    """'The largest program, RUN's, needed X GB of memory (XLA's analysis, checked before it
    ran). ' from the runs' machines.jsonl; '' before any run recorded it."""
    from jaxja.run.machine import read_machines
    from jaxja.run.memory import gb
    from jaxja.study.execute import run_dir

    needs = [(m["memory_bytes"], spec.name) for spec in specs.values()
             for m in read_machines(run_dir(out, spec.name)) if "memory_bytes" in m]
    if not needs:
        return ""
    most, name = max(needs)
    return (f"The largest program, {name}'s, needed {gb(most)} of memory (XLA's analysis, "
            "checked against what the machine had before each run trained). ")


def _chunk_hours(out: pathlib.Path, specs: dict[str, RunSpec]) -> dict[str, float]:
    """Hours the study's runs spent in training chunks, from their metrics.csv timings, by
    the machine each chunk ran on (machines.jsonl)."""
    from jaxja.run.machine import read_machines
    from jaxja.run.rundir import RunDir
    from jaxja.study.execute import run_dir

    hours: dict[str, float] = {}
    for spec in specs.values():
        run = RunDir(run_dir(out, spec.name))
        if not run.metrics_file.exists():
            continue
        rate = {int(r["chunk"]): r["steps_per_s"] for r in run.metrics()}
        machines = read_machines(run.path)
        for chunk, steps_per_s in rate.items():
            if steps_per_s > 0:
                label = _machine_label([m for m in machines if m["first_chunk"] <= chunk])
                seconds = spec.config.steps_per_chunk * spec.lanes / steps_per_s
                hours[label] = hours.get(label, 0.0) + seconds / 3600
    return hours


def _machine_label(lines: list[dict[str, Any]]) -> str:
    """The machine of the last `train` call that started at or before a chunk."""
    if not lines:
        return "machine not recorded"
    m = lines[-1]
    return f"{m['cpu']}, {m['cores']} core{'s' if m['cores'] > 1 else ''}"


def _hours_text(hours: dict[str, float]) -> str:
    """'4.20 hours in all: 3.00 on X, 1.20 on Y'."""
    total = f"{sum(hours.values()):.2f} hours in all"
    if len(hours) <= 1:
        return total + "".join(f" ({label})" for label in hours)
    return total + ": " + ", ".join(f"{h:.2f} on {label}" for label, h in
                                     sorted(hours.items(), key=lambda kv: -kv[1]))


def _run_summary(out: pathlib.Path, spec: RunSpec) -> dict[str, Any]:
    from jaxja.run.rundir import RunDir
    from jaxja.study.execute import run_dir

    run = RunDir(run_dir(out, spec.name))
    summary: dict[str, Any] = {"config": spec.config.to_dict(), "seeds": spec.seeds}
    if run.metrics_file.exists():
        rows = run.metrics()
        if not spec.rows:  # a swept run's seeds repeat per setting: its claim summarises it
            summary["final_eval_return"] = mean_std(per_seed(rows, "eval_return", last=3))
        summary["env_steps"] = max(r["env_steps"] for r in rows)
    return summary


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if hasattr(x, "tolist"):
        return x.tolist()
    return x
