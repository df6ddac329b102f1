"""Numbers over seeds and plain verdicts.

A comparison of two methods uses one number per seed (a curve's mean, or its last points):
a is above b when the difference of the means exceeds twice its standard error, below when
it is under minus twice that, and not told apart otherwise. With 2 seeds such a test is weak:
the report says how many seeds each number has.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

ABOVE, BELOW, SAME = ">", "<", "~"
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


def compare(a: np.ndarray, b: np.ndarray) -> tuple[str, float, float]:
    """(ABOVE, BELOW or SAME, mean difference, its standard error)."""
    diff = float(np.mean(a) - np.mean(b))
    if len(a) < 2 or len(b) < 2:
        return SAME, diff, float("nan")
    se = float(np.sqrt(np.var(a, ddof=1) / len(a) + np.var(b, ddof=1) / len(b)))
    if diff > 2 * se:
        return ABOVE, diff, se
    if diff < -2 * se:
        return BELOW, diff, se
    return SAME, diff, se


def ordered_verdict(signs: list[str]) -> str:
    """A claim that each pair is ABOVE: reproduced when all are, not when any is BELOW."""
    if all(s == ABOVE for s in signs):
        return REPRODUCED
    if any(s == BELOW for s in signs):
        return NOT_REPRODUCED
    return INCONCLUSIVE


def mean_std(x: np.ndarray) -> dict[str, float]:
    x = np.asarray(x, float)
    return {"mean": float(np.nanmean(x)), "std": float(np.nanstd(x)), "seeds": int(len(x))}


def fmt(x: np.ndarray, digits: int = 2) -> str:
    """'mean ± std' over seeds."""
    m = mean_std(x)
    return f"{m['mean']:.{digits}f} ± {m['std']:.{digits}f}"
