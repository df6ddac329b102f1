"""JAX's persistent compilation cache for the command line: a program compiled once (a
chunk of updates, an evaluation) loads from disk in seconds the next time, in any process.

On 2 CPU cores compiling a run's chunk takes 20-60 s; a second run of the same shapes (another
seed count aside, a resume, ja after attention: `jaxja.algos.hparams`) skips it. The cache is keyed
by the program, the JAX version, the devices and the compiler flags, so a stale entry is
never used. Off with JAXJA_COMPILATION_CACHE=0; a JAX_COMPILATION_CACHE_DIR of your own wins.
"""

from __future__ import annotations

import os
import pathlib

import jax

DEFAULT_DIR = pathlib.Path("~/.cache/jaxja/xla").expanduser()


def enable(path: str | os.PathLike | None = None) -> pathlib.Path | None:
    """Turn the cache on (in `path`, $JAXJA_CACHE_DIR or ~/.cache/jaxja/xla); returns the
    directory used, or None when it is off or already set by the user."""
    if os.environ.get("JAXJA_COMPILATION_CACHE", "1").lower() in ("0", "off", "false", "no"):
        return None
    if jax.config.jax_compilation_cache_dir:
        return None
    target = pathlib.Path(path or os.environ.get("JAXJA_CACHE_DIR") or DEFAULT_DIR)
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None  # a read-only home: run without the cache
    jax.config.update("jax_compilation_cache_dir", str(target))
    # Only programs worth it: the chunk, init and evaluation (not every small helper).
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    return target
