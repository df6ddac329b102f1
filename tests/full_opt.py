"""The suite compiles with XLA's LLVM backend at -O0 (tests/conftest.py): most tests compile
more than they run. Tests whose time goes into running (the learning tests) compile their
training chunk with full optimisation through `compiled`."""

import os

import jax

from jaxja.config.compiler import COMPILER_OPTIONS

OLDER_EMITTERS = "--xla_cpu_use_fusion_emitters=false"  # the suite's, beside -O0 (conftest)
FULL_OPT = {"xla_backend_optimization_level": 2}  # XLA's default


def compiled(fn, *args):
    """`jax.jit(fn)` compiled for `args` at XLA's full optimisation (whatever XLA_FLAGS say)."""
    emitters = ({"xla_cpu_use_fusion_emitters": True}
                if OLDER_EMITTERS in os.environ.get("XLA_FLAGS", "") else {})
    return jax.jit(fn).lower(*args).compile(
        compiler_options=COMPILER_OPTIONS | FULL_OPT | emitters)
