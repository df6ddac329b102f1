"""XLA:CPU settings the project needs, applied before the first computation.

XLA:CPU's concurrency-optimized scheduler deadlocks on some of our compiled training programs
(seen with jax 0.10.2: the rollout of a 2-agent recurrent PPO update hangs forever, every
thread idle). Turning it off costs nothing measurable here and the programs then run. The flag
must be in XLA_FLAGS before the CPU backend starts, so this module runs at import time of
`jaxja_envs` (and so of `jaxja`).
"""

import os
import warnings

FLAGS = ("--xla_cpu_enable_concurrency_optimized_scheduler=false",)


def backend_started(default: bool) -> bool:
    """Whether a JAX backend has started (after that, flags and device counts are fixed);
    `default` when JAX's private registry of backends moves."""
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge._backends)
    except Exception:
        return default


def apply() -> None:
    current = os.environ.get("XLA_FLAGS", "")
    missing = [f for f in FLAGS if f.split("=")[0] not in current]
    if not missing:
        return
    # first: XLA stops reading its flags at a token it does not parse (the common recipe
    # "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" has one)
    os.environ["XLA_FLAGS"] = " ".join([*missing, current]).strip()
    if backend_started(default=False):
        warnings.warn(
            "jaxja: the JAX CPU backend started before jaxja_envs was imported, so "
            f"XLA_FLAGS={' '.join(missing)} could not be applied; some compiled training "
            "programs can then hang on XLA:CPU. Import jaxja (or jaxja_envs) first, or set "
            "XLA_FLAGS yourself.", RuntimeWarning, stacklevel=3)


apply()
