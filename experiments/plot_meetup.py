"""Meeting rate against env steps of training runs: mean over seeds, shaded from the lowest
to the highest seed; greedy solid, stochastic dashed.

    python experiments/plot_meetup.py OUT.png LABEL=RUN_DIR ...
"""

import csv
import pathlib
import sys

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def per_seed(run: pathlib.Path, column: str) -> tuple[np.ndarray, np.ndarray]:
    """(env steps [P], values [seeds, P]) of one metrics.csv column."""
    rows = list(csv.DictReader(open(run / "metrics.csv")))
    steps = sorted({int(r["env_steps"]) for r in rows})
    seeds = sorted({int(r["seed"]) for r in rows})
    table = {(int(r["seed"]), int(r["env_steps"])): float(r[column]) for r in rows}
    values = np.array([[table.get((s, x), np.nan) for x in steps] for s in seeds])
    return np.array(steps), values


def main(out: str, runs: list[tuple[str, str]]) -> None:
    fig, ax = plt.subplots(figsize=(5, 3.2), dpi=90)
    for i, (label, path) in enumerate(runs):
        for column, style, mode in (("eval_meetings", "-", "greedy"),
                                    ("eval_stoch_meetings", "--", "stochastic")):
            steps, v = per_seed(pathlib.Path(path), column)
            ax.plot(steps / 1e3, np.nanmean(v, 0), color=f"C{i}", ls=style, marker=".",
                    label=f"{label} {mode} ({v.shape[0]} seeds)")
            ax.fill_between(steps / 1e3, np.nanmin(v, 0), np.nanmax(v, 0), color=f"C{i}",
                            alpha=0.15)
    ax.set_xlabel("env steps (thousands)")
    ax.set_ylabel("meeting rate")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out)


if __name__ == "__main__":
    # `--help` (or no LABEL=RUN_DIR) prints the usage instead of writing a figure named after it
    if len(sys.argv) < 3 or sys.argv[1].startswith("-") or not all("=" in a for a in sys.argv[2:]):
        sys.exit(__doc__)
    main(sys.argv[1], [tuple(a.split("=", 1)) for a in sys.argv[2:]])
