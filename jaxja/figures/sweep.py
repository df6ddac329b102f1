"""A sweep's figure: each swept setting's final greedy return against its values."""

from __future__ import annotations

import pathlib
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from typing import Any

from matplotlib.figure import Figure


def plot_sweep(summary: list[dict[str, Any]], grid: dict[str, list[Any]],
               out: pathlib.Path,
               writing: Callable[[pathlib.Path], AbstractContextManager] = lambda _: nullcontext()
               ) -> None:
    """sweep_NAME.png per swept setting: final greedy return (mean and std over seeds)
    against its values, one line per combination of the other settings. `writing(path)`
    guards each write (the run directory's disk-full handling)."""
    for name, values in grid.items():
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        position = (lambda v: float(v)) if numeric else (
            lambda v, vs=[str(x) for x in values]: float(vs.index(str(v))))
        fig = Figure(figsize=(5, 3.5), dpi=100)
        ax = fig.subplots()
        lines: dict[str, list[dict[str, Any]]] = {}
        for r in summary:
            label = ", ".join(f"{n}={r[n]:g}" if isinstance(r[n], float) else f"{n}={r[n]}"
                              for n in grid if n != name)
            lines.setdefault(label, []).append(r)
        for label, rs in lines.items():
            rs = sorted(rs, key=lambda r: position(r[name]))
            ax.errorbar([position(r[name]) for r in rs], [r["final_return_mean"] for r in rs],
                        yerr=[r["final_return_std"] for r in rs], marker="o", capsize=3,
                        label=label or None)
        if numeric and min(values) > 0 and max(values) / min(values) >= 10:
            ax.set_xscale("log")
        if not numeric:
            ax.set_xticks(range(len(values)), [str(v) for v in values])
        ax.set_xlabel(name)
        ax.set_ylabel("final greedy return")
        ax.set_title(f"{name}: mean and std over seeds", fontsize=10)
        if len(lines) > 1:
            ax.legend(fontsize=7)
        fig.tight_layout()
        with writing(out / f"sweep_{name}.png"):
            fig.savefig(out / f"sweep_{name}.png")
