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
             ("eval_shared_top_cell", "steps whose maps peak on one cell, greedy"),
             ("attention_entropy", "entropy of one agent's map, training (nats)"))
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
    last `last` evaluation points) and over training (`..._over_training`), for each of
    `measures(env)` that the rows have (runs of older versions lack the newer measures)."""
    groups = by_value(rows, setting)
    lowest = next(iter(groups))
    table: dict[str, Any] = {"setting": setting, "env": env, "last": last,
                             "env_steps": int(min(stats.last_step(g) for g in groups.values())),
                             "values": list(groups)}
    table["measures"] = [k for k in measures(env) if k[0] in rows[0]]
    for key, _ in table["measures"]:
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
    from matplotlib.figure import Figure

    setting, env = table["setting"], table["env"]
    keys = [tuple(k) for k in table["measures"]]
    fig = Figure(figsize=(3.2 * len(keys), 6), dpi=90)
    axes = fig.subplots(2, len(keys))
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
    curves = [keys[0], keys[-2]]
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
    fig.savefig(path, dpi=70)



def section(table: dict[str, Any], name: str, command: str | None = None,
            commit: str | None = None) -> str:
    """The markdown of one sweep's dose-response: a row per value, a column per measure
    (IQM over seeds at the end of training, its 95% interval), and each value against the
    smallest (P(value > smallest) and its interval); the command and commit when given."""
    keys = table["measures"]
    head = "| " + table["setting"] + " | " + " | ".join(label for _, label in keys) + " |"
    steps = f"{table['env_steps']:,} env steps per seed"
    if table["env_steps"] < table.get("total_steps", 0):
        steps += f" of the {table['total_steps']:,} it trains to: a sweep still running"
    lines = [f"**{name}** ({table['env']}, {steps}, "
             f"{len(table[keys[0][0]][0]['seeds'])} seeds; the mean of the last "
             f"{table['last']} evaluations; IQM [95% CI], then P(value > "
             f"{table['values'][0]:g}) [95% CI])."
             + (f" Command at commit {commit}: `{command}`" if command else ""),
             "", head, "|" + "---|" * (len(keys) + 1)]
    for i, value in enumerate(table["values"]):
        cells = []
        for key, _ in keys:
            e = table[key][i]
            text = stats.interval(tuple(e["iqm"]))
            if "vs_smallest" in e:
                text += f"; P {stats.interval(tuple(e['vs_smallest']['p']))}"
            cells.append(text)
        lines.append(f"| {value:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_results(sweep_dirs: list[pathlib.Path], out: pathlib.Path, setting: str,
                  command: str, commit: str, last: int = 3) -> dict[str, Any]:
    """The dose-response of one or more sweeps of the same base config (values of `setting`
    swept apart) into `out`: their metrics.csv and sweep.json files (to redraw every curve),
    dose.json (the table, the command and commit) and dose.png."""
    import csv
    import json
    import shutil

    from jaxja.run.sweep import Sweep

    sweeps = [Sweep(None, None, d, resume=True, progress=False) for d in sweep_dirs]
    rows = [r for s in sweeps for r in s.rows()]  # every evaluation so far (running ones too)
    if not rows:
        raise ValueError(f"{', '.join(map(str, sweep_dirs))}: no finished evaluation yet")
    base = sweeps[0].base
    table = dose_table(rows, setting, base.env, last)
    table.update(command=command, commit=commit, total_steps=base.total_steps)
    out.mkdir(parents=True, exist_ok=True)
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with open(out / "metrics.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    for i, d in enumerate(sweep_dirs):
        shutil.copyfile(d / "sweep.json", out / ("sweep.json" if i == 0 else f"sweep{i}.json"))
    (out / "dose.json").write_text(json.dumps(table, indent=1))
    plot_dose(table, rows, out / "dose.png")
    return table


MARK = "<!-- dose:{name} -->"
END = "<!-- /dose:{name} -->"


def fill_page(text: str, results: pathlib.Path) -> str:
    """`text` with each `<!-- dose:NAME -->...<!-- /dose:NAME -->` block written anew from
    results/NAME/dose.json (and its figure)."""
    import json
    import re

    def block(m: re.Match) -> str:
        name = m.group(1)
        table = json.loads((results / name / "dose.json").read_text())
        body = section(table, name, table["command"], table["commit"])
        figure = f"![{name}](results/dose/{name}/dose.png)\n"
        return f"{MARK.format(name=name)}\n{body}\n{figure}{END.format(name=name)}"

    return re.sub(r"<!-- dose:([\w.-]+) -->.*?<!-- /dose:\1 -->", block, text, flags=re.S)
