"""What the env tests share: cheaper compiles, walled rooms from text, jit once per config."""

import functools

import jax

import jaxja_envs

# Cheaper XLA:CPU compiles: the programs are the same, only LLVM's effort is lower.
FAST = ({"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}
        if jax.default_backend() == "cpu" else {})
jit = functools.partial(jax.jit, compiler_options=FAST)


def room(*rows: str):
    """(grid, pos, dirs) of interior rows (two characters a cell) inside a grey wall ring."""
    wall = "WE" * (len(rows[0]) // 2 + 2)
    return jaxja_envs.from_ascii("\n".join([wall, *(f"WE{r}WE" for r in rows), wall]))


@functools.cache
def compiled(env):
    """jit once per configuration (envs are frozen dataclasses: hashable)."""
    return jit(env.reset_to), jit(env.step_in_order), jit(jax.vmap(env.reset))
