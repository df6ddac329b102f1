"""One persistent compilation cache for the whole suite: the xdist workers and the CLI
subprocesses the tests start load a program another test compiled (most tests train the same
tiny configs) instead of compiling it again. Every program goes in, however quick to compile:
the env tests' small programs recur across tests (with the product's 1 s floor the env tests
took 250 s of CPU from an empty cache, 217 s without it)."""

import os
import pathlib

import jax

CACHE = pathlib.Path(__file__).resolve().parent.parent / ".pytest_cache" / "jax-compilation-cache"
CACHE.mkdir(parents=True, exist_ok=True)
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(CACHE))  # for subprocesses
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update("jax_persistent_cache_min_compile_time_secs",
                  float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]))

# Most tests compile more than they run: XLA's LLVM backend at -O0 compiles about twice as
# fast, and XLA:CPU's older (non-MLIR) fusion emitters take a third less CPU again (the tiny
# Meetup ja chunk: 14.5 s against 22.1 s, the same run time; at full optimisation they are
# slower, so the product keeps XLA's defaults); for the workers and, through the
# environment, the CLI subprocesses. The learning tests compile their training chunk as users
# do (tests/full_opt.py). JAXJA_TEST_OPT=full runs the whole suite as users run it.
# XLA aborts on a flag it does not know: the emitters' flag only where it was tried (jaxlib
# 0.10; not in the 0.4.35 that the environments' tests also pass on).
if os.environ.get("JAXJA_TEST_OPT") != "full":
    import jaxlib

    from tests.full_opt import OLDER_EMITTERS

    known = tuple(int(p) for p in jaxlib.__version__.split(".")[:2]) >= (0, 10)
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                               + " --xla_backend_optimization_level=0"
                               + (" " + OLDER_EMITTERS if known else "")).strip()

# The costliest modules first (longest processing time first): the xdist workers take tests in
# this order, so the study module's 7-minute fixture and the subprocess-heavy modules start at
# once instead of leaving one worker busy alone at the end. Measured module times with an empty
# compilation cache, in seconds on the 2 cores: study 586, memory 160, env_split 136,
# notebooks 133, experts 126, sweep_faults 124, reliability 123, learning 113, maddpg 112.
COSTLIEST = ("jaxja/test_study.py", "jaxja/test_memory.py", "jaxja/test_env_split.py",
             "test_notebooks.py", "jaxja/test_experts.py", "jaxja/test_sweep_faults.py",
             "jaxja/test_reliability.py", "jaxja/test_learning.py", "jaxja/test_maddpg.py")


def pytest_collection_modifyitems(session, config, items):
    rank = {f"tests/{path}": i for i, path in enumerate(COSTLIEST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(COSTLIEST)))
