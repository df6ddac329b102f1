"""Timing one jitted program the benches' way (shared by the bench scripts)."""

import time

import jax
import numpy as np

from jaxja.config.compiler import jit


def time_program(run, args: tuple, repeats: int) -> dict:
    """Compile `run` on `args` (timed apart), one first run, then `repeats` timed runs:
    compile_s, first_run_s, times_s, best_s (the figure quoted) and median_s."""
    t0 = time.perf_counter()
    compiled = jit(run).lower(*args).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(compiled(*args))
    first_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        times.append(time.perf_counter() - t0)
    return {"compile_s": compile_s, "first_run_s": first_s, "times_s": times,
            "best_s": min(times), "median_s": float(np.median(times))}
