"""The suite compiles with XLA's LLVM backend at -O0 (tests/conftest.py): most tests compile
more than they run. Tests whose time goes into running (the learning tests) compile their
training chunk with full optimisation through `compiled`."""

import os

import jax

FULL_OPT = {"xla_backend_optimization_level": 2}  # XLA's defaults
if "--xla_cpu_use_fusion_emitters=false" in os.environ.get("XLA_FLAGS", ""):  # conftest's
    FULL_OPT["xla_cpu_use_fusion_emitters"] = True


def compiled(fn, *args):
    """`jax.jit(fn)` compiled for `args` at XLA's full optimisation (whatever XLA_FLAGS say)."""
    return jax.jit(fn).lower(*args).compile(compiler_options=FULL_OPT)
