"""The bonus's dose-response: what a swept bonus setting (beta_max, bonus_grad_coef) does to
the agents' attention and to their task, from a sweep's metrics.csv.

For each value of the setting, one number per seed: the mean of a measure over the last
`last` evaluation points (the end of training), or over all of them (over training). Each
value's seeds give an IQM with its 95% stratified-bootstrap interval (rliable), and each
value is compared with the smallest one (P(value > smallest) and its interval).

    table = dose_table(read_metrics(SWEEP / "metrics.csv"), "beta_max", "Meetup")
    plot_dose(table, rows, "beta_max", path)
"""

from __future__ import annotations

import pathlib
from typing import Any

import numpy as np

from jaxja.study import stats

# The measure of attention (training-time and greedy) and of each task's own success.
ATTENTION = (("divergence", "mean pairwise attention JSD, training"),
             ("eval_divergence", "mean pairwise attention JSD, greedy"),
             ("eval_shared_top_cell", "steps whose maps peak on one cell, greedy"))
TASK = {"Meetup": ("eval_meetings", "meetings per greedy episode"),
        "StagHunt": ("eval_stags_hunted", "stags per greedy episode")}
RETURN = ("eval_return", "greedy return")


def measures(env: str) -> tuple[tuple[str, str], ...]:
    base = env.split("-")[0]
    return ATTENTION + ((TASK[base],) if base in TASK else ()) + (RETURN,)


def by_value(rows: list[dict[str, Any]], setting: str) -> dict[float, list[dict[str, Any]]]:
    out: dict[float, list[dict[str, Any]]] = {}
    for r in rows:
        out.setdefault(float(r[setting]), []).append(r)
    return dict(sorted(out.items()))


def dose_table(rows: list[dict[str, Any]], setting: str, env: str, last: int = 3,
               reps: int = stats.BOOTSTRAP_REPS) -> dict[str, Any]:
    """{measure: [{value, seeds, iqm, vs_smallest} per value]} at the end of training (the
    last `last` evaluation points) and over training (`..._over_training`)."""
    groups = by_value(rows, setting)
    lowest = next(iter(groups))
    table: dict[str, Any] = {"setting": setting, "env": env, "last": last,
                             "env_steps": min(stats.last_step(g) for g in groups.values()),
                             "values": list(groups)}
    for key, _ in measures(env):
        for suffix, pick in (("", dict(last=last)), ("_over_training", {})):
            base = stats.per_seed(groups[lowest], key, **pick)
            entries = []
            for value, group in groups.items():
                x = stats.per_seed(group, key, **pick)
                entry = {"value": value, "seeds": x.tolist(),
                         "iqm": stats.iqm_interval(x, reps)}
                if value != lowest:
                    c = stats.compare(x, base, reps)
                    entry["vs_smallest"] = {"p": c.improvement, "sign": c.sign}
                entries.append(entry)
            table[key + suffix] = entries
    return table


def plot_dose(table: dict[str, Any], rows: list[dict[str, Any]], path: pathlib.Path) -> None:
    """Top: each measure at the end of training against the setting (IQM, 95% interval, the
    seeds as dots). Bottom: the training-time JSD and the task measure over training, one
    line per value."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    setting, env = table["setting"], table["env"]
    keys = measures(env)
    fig, axes = plt.subplots(2, len(keys), figsize=(3.2 * len(keys), 6), dpi=90)
    xs = np.arange(len(table["values"]))
    for ax, (key, label) in zip(axes[0], keys, strict=True):
        entries = table[key]
        iqm = np.array([e["iqm"] for e in entries])
        ax.errorbar(xs, iqm[:, 0], yerr=[iqm[:, 0] - iqm[:, 1], iqm[:, 2] - iqm[:, 0]],
                    marker="o", capsize=3)
        for x, e in zip(xs, entries, strict=True):
            ax.scatter([x] * len(e["seeds"]), e["seeds"], s=8, color="grey", zorder=3)
        ax.set_xticks(xs, [f"{v:g}" for v in table["values"]])
        ax.set_xlabel(setting)
        ax.set_title(label, fontsize=8)
    if "divergence" in dict(keys):
        axes[0][0].axhline(np.log(2), ls="--", color="k", lw=0.8)  # disjoint maps
    curves = [k for k in (keys[0], keys[-2]) if k in keys]
    groups = by_value(rows, setting)
    for ax, (key, label) in zip(axes[1], curves, strict=False):
        for value, group in groups.items():
            steps, band = stats.iqm_curves(group, key, reps=200)
            ax.plot(steps, band[0], label=f"{value:g}")
            ax.fill_between(steps, band[1], band[2], alpha=0.15)
        ax.set_xlabel("env steps")
        ax.set_title(f"{label} (IQM, 95% CI)", fontsize=8)
    axes[1][0].legend(title=setting, fontsize=7)
    for ax in axes[1][len(curves):]:
        ax.axis("off")
    fig.suptitle(f"{env}: {setting} against attention and task, last {table['last']} "
                 f"evaluations, {len(table[keys[0][0]][0]['seeds'])} seeds", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
