"""The study's attention pictures: one greedy episode of seed 0 of each run (kept as drawn
for a run whose checkpoints were removed)."""

from __future__ import annotations

import pathlib
from collections.abc import Callable

import jax

from jaxja.study.execute import run_dir


def attention_pictures(out: pathlib.Path, names: tuple[str, ...],
                       figure: Callable[[str], pathlib.Path]) -> list[str]:
    """figures/attention-<run>.png for each run; their paths relative to `out`."""
    from jaxja.figures.episode import write_attention
    from jaxja.run.finished import load_run, seed_params

    paths = []
    for name in names:
        file = f"attention-{name}.png"
        if not (run_dir(out, name) / "checkpoints").is_dir():  # measured, then removed
            if figure(file).exists():
                paths.append(f"figures/{file}")
            continue
        run, state = load_run(run_dir(out, name))
        write_attention(run.learner.env, run.learner.agents, seed_params(run, state, 0),
                        jax.random.PRNGKey(0), figure(file), overwrite=True,
                        title=f"{run.config.env}, {run.config.method}, seed 0, greedy")
        paths.append(f"figures/{file}")
    return paths
