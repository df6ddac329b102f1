"""How jaxja compiles its programs: XLA options passed with each program, not through the
process's XLA_FLAGS, so importing jaxja changes nothing for the rest of a notebook.

XLA:CPU's concurrency-optimized scheduler deadlocked some of jaxja's compiled training
programs (jax 0.10.2: a 2-agent recurrent PPO rollout hung forever, every thread idle).
Turning it off costs nothing measurable here. Jit jaxja's functions with `jit` (or pass
`compiler_options=COMPILER_OPTIONS` to `jax.jit`) to compile them as jaxja does.
"""

from __future__ import annotations

from typing import Any

import jax

COMPILER_OPTIONS: dict[str, Any] = {"xla_cpu_enable_concurrency_optimized_scheduler": False}


def jit(fn: Any, **kwargs: Any) -> Any:
    """`jax.jit(fn, **kwargs)` with jaxja's compiler options (a caller's own win), for a
    top-level program: JAX refuses compiler options on a jit nested in another."""
    options = COMPILER_OPTIONS | kwargs.pop("compiler_options", {})
    return jax.jit(fn, compiler_options=options, **kwargs)
