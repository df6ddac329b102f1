"""Learning curves as in the paper's figures: mean and one standard deviation over seeds."""

from __future__ import annotations

import pathlib
from collections import defaultdict

import matplotlib
import numpy as np
from matplotlib.figure import Figure

PANELS = (("eval_return", "greedy evaluation return"), ("train_return", "training return"),
          ("divergence", "mean pairwise attention divergence"), ("entropy", "policy entropy"))


def curves(rows: list[dict[str, float]], key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(env_steps, mean over seeds, std over seeds) of one metric."""
    by_step: dict[float, list[float]] = defaultdict(list)
    for r in rows:
        by_step[r["env_steps"]].append(r.get(key, float("nan")))
    steps = np.array(sorted(by_step))
    vals = [np.array(by_step[s]) for s in steps]
    mean = np.array([np.nanmean(v) if np.isfinite(v).any() else np.nan for v in vals])
    std = np.array([np.nanstd(v) if np.isfinite(v).any() else np.nan for v in vals])
    return steps, mean, std


def plot_runs(runs: dict[str, list[dict[str, float]]], out: pathlib.Path, title: str = "",
              panels: tuple[tuple[str, str], ...] = PANELS,
              baselines: dict[str, float] | None = None, dpi: int = 110) -> None:
    """One panel per metric, one line (mean, +-1 std shaded) per run label; `baselines`
    (metric -> value, e.g. a random policy's) are drawn dashed."""
    fig = Figure(figsize=(4.2 * len(panels), 3.4))
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (key, label) in zip(axes, panels, strict=True):
        if baselines and key in baselines:
            ax.axhline(baselines[key], color="grey", ls="--", lw=1, label="random policy")
        for i, (name, rows) in enumerate(runs.items()):
            steps, mean, std = curves(rows, key)
            if not np.isfinite(mean).any():
                continue  # e.g. no attention divergence for ippo; colours stay per run
            color = colors[i % len(colors)]
            ax.plot(steps, mean, label=name, color=color)
            ax.fill_between(steps, mean - std, mean + std, alpha=0.25, color=color)
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    handles, labels = max((ax.get_legend_handles_labels() for ax in axes),
                          key=lambda hl: len(hl[0]))
    axes[0].legend(handles, labels, fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
