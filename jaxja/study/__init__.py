"""`jaxja reproduce`: the paper's study as one resumable command.

    reproduce("smoke", "study/")  # trains what is missing, then writes study/REPORT.md

Each claim trains the runs it needs (once for the whole study, under DIR/runs/NAME), then is
measured and written into DIR/REPORT.md and DIR/results.json; a claim whose runs are all there
is reported even when another invocation (`only`) trained them.
"""

from __future__ import annotations

import pathlib
import time

from tqdm.auto import tqdm

from jaxja.run.interrupts import RunInterrupted
from jaxja.run.rundir import RunDir
from jaxja.study import stats
from jaxja.study.claims import ANALYSES, COST_EVAL, Context, Section
from jaxja.study.execute import check_same_run, run_dir, steps_left, train_runs
from jaxja.study.matrix import BUDGETS, CLAIMS, RunSpec, claim_runs, parse_claims, run_specs
from jaxja.study.report import write_report

__all__ = ["BUDGETS", "CLAIMS", "reproduce"]


def reproduce(budget: str, out: str | pathlib.Path, only: str | None = None,
              seeds: int | None = None, resume: bool = False, progress: bool = True,
              report_only: bool = False) -> pathlib.Path:
    """Train and measure the claims `only` (default: all) at `budget`; returns REPORT.md.
    `report_only` trains nothing: it writes the report of the runs finished in `out` (a study
    still training there is only read)."""
    if budget not in BUDGETS:
        raise ValueError(f"--budget {budget!r}: allowed {', '.join(BUDGETS)}")
    plan = BUDGETS[budget]
    claims = parse_claims(only, plan.claims)
    stats.rliable("metrics")  # the study's extra, before anything trains
    seeds = plan.seeds if seeds is None else seeds
    if seeds < 2:
        raise ValueError(f"--seeds {seeds}: a study needs at least 2 seeds (standard "
                         "deviations and comparisons are over seeds)")
    out = pathlib.Path(out)
    if report_only:
        if not (out / "runs").is_dir():
            raise FileNotFoundError(f"{out} holds no study runs to report on")
        claims = ()
    else:
        _check_out(out, resume)
    specs = run_specs(plan, seeds)
    todo = _ordered(specs, claims, plan.methods)
    for spec in todo:  # a study directory of other settings fails before anything trains
        if RunDir(run_dir(out, spec.name)).started:
            check_same_run(spec, run_dir(out, spec.name))
    ctx, sections, t0 = Context(out, plan, specs), {}, time.perf_counter()
    measured_on: dict[str, tuple[str, ...]] = {}  # the finished runs each section read
    bar = tqdm(total=sum(steps_left(s, out) for s in todo), unit="step", desc="study",
               disable=not progress, dynamic_ncols=True)
    try:
        for claim in claims:
            names = _ordered(specs, (claim,), plan.methods)
            bar.set_description(f"study: {claim}")
            train_runs(names, out, progress=False, on_steps=bar.update)
            if measured_on.get(claim) != ctx.available(claim):  # else measured on these runs
                _measure(ctx, claim, sections, measured_on)
            _write(out, ctx, sections, measured_on, time.perf_counter() - t0)
    except RunInterrupted as stop:
        raise RunInterrupted(f"study stopped: what is finished is kept in {out}; continue "
                             f"with `jaxja reproduce --budget {budget} --out {out} --resume`",
                             stop.signum, stop.busy) from None
    finally:
        bar.close()
    return _write(out, ctx, sections, measured_on, time.perf_counter() - t0)


def _check_out(out: pathlib.Path, resume: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: exists and is not a directory")
    started = out.is_dir() and any(out.iterdir())
    if started and not resume:
        raise FileExistsError(f"{out} holds a study already; pass --resume to continue it "
                              "(finished runs are kept), or choose another --out")
    out.mkdir(parents=True, exist_ok=True)


def _ordered(specs: dict[str, RunSpec], claims: tuple[str, ...],
             methods: tuple[str, ...]) -> list[RunSpec]:
    """The runs of `claims` (comparing `methods`), each once, a run's `needs` before it."""
    names: list[str] = []
    for claim in claims:
        for name in claim_runs(claim, methods):
            for n in (specs[name].needs, name):
                if n is not None and n not in names:
                    names.append(n)
    return [specs[n] for n in names]


# Claims measured on the runs that have finished when some have not: the runs they need.
_PARTIAL = {"meetup": ("meetup-ja",), "staghunt": ("staghunt-ja",), "divergences": ("meetup-ja",),
            "generalisation": (), "mechanism": ()}


def _measurable(ctx: Context, claim: str) -> bool:
    if claim == "cost":  # measured once, when asked for: it times updates
        return (ctx.out / "evals" / COST_EVAL).exists()
    done = ctx.available(claim)
    if len(done) == len(ctx.claim_runs(claim)):
        return True
    least = 1 if claim in ("generalisation", "mechanism") else 2
    return claim in _PARTIAL and len(done) >= least and set(_PARTIAL[claim]) <= set(done)


def _measure(ctx: Context, claim: str, sections: dict[str, Section],
             measured_on: dict[str, tuple[str, ...]]) -> None:
    measured_on[claim] = ctx.available(claim)
    sections[claim] = ANALYSES[claim](ctx)


def _write(out: pathlib.Path, ctx: Context, sections: dict[str, Section],
           measured_on: dict[str, tuple[str, ...]], seconds: float) -> pathlib.Path:
    """The report of the claims measured now, and of those whose runs were trained before."""
    missing = {}
    for claim in CLAIMS:
        if claim in sections:
            continue
        if claim not in ctx.budget.claims:
            missing[claim] = f"not part of the `{ctx.budget.name}` budget"
        elif _measurable(ctx, claim):
            _measure(ctx, claim, sections, measured_on)
        else:
            missing[claim] = "not run yet (`--only " + claim + " --resume`)"
    ordered = {c: sections[c] for c in CLAIMS if c in sections}
    return write_report(out, ctx.budget, ctx.specs, ordered, missing, seconds)
