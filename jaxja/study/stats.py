"""Numbers over seeds and plain verdicts, with rliable's statistics (Agarwal et al., 2021).

A comparison of two methods uses one number per seed (a curve's mean, or its last points):
the interquartile mean (IQM) of each, with 95% stratified-bootstrap confidence intervals, and
the probability of improvement P(a > b) with its interval. A pair: a is above b when the
interval of P(a > b) lies above 0.5, below when it lies under 0.5, not told apart otherwise.
A claimed order is reproduced when every pair of it is above, and not reproduced otherwise;
a claim is inconclusive only when a run it needs did not learn its task (or has not finished).
The bootstrap's seed is fixed, so a report is reproducible to the digit.
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from typing import Any

import numpy as np

ABOVE, BELOW, SAME = ">", "<", "~"


def rliable(module: str) -> Any:
    """rliable's `module`, or an error that says how to install the study's extra."""
    import importlib

    try:
        return importlib.import_module(f"rliable.{module}")
    except ModuleNotFoundError:
        raise RuntimeError("the study's statistics need rliable: install the `study` extra, "
                           "`python3 -m pip install -e \".[study]\"` from a checkout") from None
REPRODUCED, NOT_REPRODUCED, INCONCLUSIVE = "reproduced", "not reproduced", "inconclusive"


def seed_curves(rows: list[dict[str, float]], key: str,
                upto: float | None = None) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """seed -> (env_steps, values) of one metric, in step order, steps <= upto."""
    by_seed: dict[int, list[tuple[float, float]]] = defaultdict(list)
    for r in rows:
        if upto is None or r["env_steps"] <= upto:
            by_seed[int(r["seed"])].append((r["env_steps"], r.get(key, float("nan"))))
    return {s: tuple(np.array(v) for v in zip(*sorted(pts), strict=True))
            for s, pts in by_seed.items()}


def per_seed(rows: list[dict[str, float]], key: str, upto: float | None = None,
             last: int | None = None) -> np.ndarray:
    """One number per seed: the mean of the curve up to `upto` (over training), or of its
    `last` points (the end of training)."""
    out = []
    for _, (_, values) in sorted(seed_curves(rows, key, upto).items()):
        out.append(np.nanmean(values[-last:] if last else values))
    return np.array(out)


def last_step(rows: list[dict[str, float]]) -> float:
    return max(r["env_steps"] for r in rows)


BOOTSTRAP_REPS = 2000
CONFIDENCE = 0.95


@dataclasses.dataclass(frozen=True)
class Comparison:
    """a against b over seeds: each one's IQM and P(a > b), each with its 95% interval."""

    sign: str  # ABOVE, BELOW or SAME
    iqm_a: tuple[float, float, float]  # point, low, high
    iqm_b: tuple[float, float, float]
    improvement: tuple[float, float, float]  # P(a > b): point, low, high

    def text(self, digits: int = 2) -> str:
        return (f"IQM {interval(self.iqm_a, digits)} vs {interval(self.iqm_b, digits)}, "
                f"P(first > second) {interval(self.improvement)} ({self.sign})")


def interval(x: tuple[float, float, float], digits: int = 2) -> str:
    """'point [low, high]'."""
    return f"{x[0]:.{digits}f} [{x[1]:.{digits}f}, {x[2]:.{digits}f}]"


def _estimates(scores: dict[str, Any], fn: Any, reps: int) -> tuple[dict, dict]:
    import warnings

    rly = rliable("library")

    # rliable draws its resamples from NumPy's global generator (not from `random_state`):
    # seeded here and put back after, for the same digits on every call
    state = np.random.get_state()  # noqa: NPY002
    np.random.seed(0)  # noqa: NPY002
    try:
        with warnings.catch_warnings():  # arch's notice on the RandomState rliable passes
            warnings.simplefilter("ignore", FutureWarning)
            return rly.get_interval_estimates(scores, fn, reps=reps,
                                              confidence_interval_size=CONFIDENCE,
                                              random_state=np.random.RandomState(0))
    finally:
        np.random.set_state(state)  # noqa: NPY002


def iqm(scores: np.ndarray, axis: int | None = None) -> np.ndarray:
    """rliable's `aggregate_iqm` (scipy's 25% `trim_mean`) over all of `scores`, or along
    `axis`: the same partition and mean, so the same digits, without scipy's per-call
    argument handling (a bootstrap calls it 2,000 times per interval, and that handling was
    most of a report's time)."""
    a = np.asarray(scores, float)
    if axis is None:
        a, axis = a.ravel(), 0
    elif a.ndim > 1 and np.isnan(a).any():
        return np.apply_along_axis(iqm, axis, a)  # as scipy: then slice by slice
    n = a.shape[axis]
    if n == 0:
        return np.full(a.shape[:axis] + a.shape[axis + 1:], np.nan)[()]
    cut = int(0.25 * n)
    kept = [slice(None)] * a.ndim
    kept[axis] = slice(cut, n - cut)
    mean = np.mean(np.partition(a, (cut, n - cut - 1), axis)[tuple(kept)], axis=axis)
    return np.where(np.isnan(a).any(axis), np.nan, mean)[()]  # scipy propagates NaN


def improvement(x: np.ndarray, y: np.ndarray) -> float:
    """rliable's `probability_of_improvement` of runs x tasks scores: per task the
    Mann-Whitney U of x over y (pairs x > y, ties counting half) over the pairs, 0.5 where
    the two are equal; averaged over tasks. Counted pairwise: the same numbers as scipy's
    ranks, exactly, at a fraction of the cost."""
    probs = []
    for a, b in zip(np.asarray(x, float).T, np.asarray(y, float).T, strict=True):
        if np.array_equal(a, b):
            probs.append(0.5)
        elif np.isnan(a).any() or np.isnan(b).any():
            probs.append(np.nan)  # scipy propagates NaN
        else:
            above = (a[:, None] > b[None, :]).sum()
            ties = (a[:, None] == b[None, :]).sum()
            probs.append((above + 0.5 * ties) / (len(a) * len(b)))
    return float(np.mean(probs))


_IQM_INTERVALS: dict[tuple, tuple[float, float, float]] = {}


def iqm_interval(x: np.ndarray, reps: int = BOOTSTRAP_REPS) -> tuple[float, float, float]:
    """The IQM of one number per seed, with its stratified-bootstrap interval (the bootstrap
    is seeded, so each distinct input is computed once per process)."""
    x = np.asarray(x, float).reshape(-1, 1)  # runs x tasks (one task)
    key = (x.tobytes(), reps)
    if key not in _IQM_INTERVALS:
        point, ci = _estimates({"x": x}, lambda s: np.array([iqm(s)]), reps)
        _IQM_INTERVALS[key] = (float(point["x"][0]), float(ci["x"][0, 0]),
                               float(ci["x"][1, 0]))
    return _IQM_INTERVALS[key]


def compare(a: np.ndarray, b: np.ndarray, reps: int = BOOTSTRAP_REPS) -> Comparison:
    """a against b: IQMs and P(a > b) with intervals; the sign from P(a > b)'s interval."""
    a, b = (np.asarray(v, float).reshape(-1, 1) for v in (a, b))
    point, ci = _estimates({"p": (a, b)}, lambda x, y: np.array([improvement(x, y)]), reps)
    p_better = (float(point["p"][0]), float(ci["p"][0, 0]), float(ci["p"][1, 0]))
    sign = ABOVE if p_better[1] > 0.5 else BELOW if p_better[2] < 0.5 else SAME
    if len(a) < 2 or len(b) < 2:
        sign = SAME  # one seed tells nothing apart
    return Comparison(sign, iqm_interval(a, reps), iqm_interval(b, reps), p_better)


def iqm_curves(rows: list[dict[str, float]], key: str,
               reps: int = BOOTSTRAP_REPS) -> tuple[np.ndarray, np.ndarray]:
    """(env steps, [3, steps]: IQM over seeds at each evaluation point, its interval's low and
    high); the seeds' curves are cut to the steps all of them reached."""
    curves = seed_curves(rows, key)
    n = min(len(v) for _, v in curves.values())
    steps = next(iter(curves.values()))[0][:n]
    scores = np.stack([v[:n] for _, v in curves.values()])[:, None, :]  # runs x task x steps
    point, ci = _estimates({"x": scores}, iqm_per_step, reps)
    return steps, np.stack([point["x"], ci["x"][0], ci["x"][1]])


def iqm_per_step(scores: np.ndarray) -> np.ndarray:
    """rliable's `aggregate_iqm` of each evaluation point of `scores` [runs, tasks, steps] in
    one call (a call per point and resample cost most of a report's time)."""
    return iqm(scores.reshape(-1, scores.shape[-1]), axis=0)


def ordered_verdict(signs: list[str]) -> str:
    """A claim that each pair is ABOVE: reproduced when every pair is, not reproduced when a
    pair is reversed or not told apart from the seeds' spread (the claimed gain not shown)."""
    if not signs:
        return INCONCLUSIVE  # nothing measured
    return REPRODUCED if all(s == ABOVE for s in signs) else NOT_REPRODUCED


def pair_words(claimed: str, c: Comparison) -> str:
    """'ja > attention holds (P 0.89 [0.56, 1.00])', '... reversed (...)', '... not shown
    (...)': the claimed order, what the interval of P(first > second) says, and the interval."""
    state = {ABOVE: "holds", BELOW: "reversed", SAME: "not shown"}[c.sign]
    return f"{claimed} {state} (P {interval(c.improvement)})"


def mean_std(x: np.ndarray) -> dict[str, float]:
    x = np.asarray(x, float)
    return {"mean": float(np.nanmean(x)), "std": float(np.nanstd(x)), "seeds": int(len(x))}


def fmt(x: np.ndarray, digits: int = 2) -> str:
    """'mean ± std' over seeds."""
    m = mean_std(x)
    return f"{m['mean']:.{digits}f} ± {m['std']:.{digits}f}"
