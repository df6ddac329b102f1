"""Meeting rate against env steps (mean over seeds) of study runs: greedy solid, stochastic
dashed. python experiments/plot_meetup.py OUT.png LABEL=RUN_DIR ..."""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, __file__.rsplit("/", 1)[0])
import pathlib  # noqa: E402

from meetup_study import summarise  # noqa: E402

out, runs = sys.argv[1], [a.split("=", 1) for a in sys.argv[2:]]
fig, ax = plt.subplots(figsize=(5, 3.2), dpi=90)
for i, (label, path) in enumerate(runs):
    s = summarise(pathlib.Path(path), 1)
    c = f"C{i}"
    x, y = zip(*s["curve_greedy_meetings"], strict=False)
    ax.plot([v / 1e3 for v in x], y, color=c, label=f"{label} greedy")
    if "curve_stoch_meetings" in s:
        x, y = zip(*s["curve_stoch_meetings"], strict=False)
        ax.plot([v / 1e3 for v in x], y, color=c, ls="--", label=f"{label} stochastic")
ax.set_xlabel("env steps (thousands)")
ax.set_ylabel("meeting rate")
ax.set_ylim(0, 1)
ax.grid(alpha=0.3)
ax.legend(fontsize=6)
fig.tight_layout()
fig.savefig(out)
