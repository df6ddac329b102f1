"""The command line's persistent compilation cache: where it goes, how to move it or turn it
off, and that a user's own JAX setting wins (each case in a fresh interpreter: the cache is
JAX's global configuration)."""

import os
import subprocess
import sys

import pytest

ENABLE = "from jaxja.run import compile_cache; print(compile_cache.enable())"


def enabled(tmp_path, **env_vars) -> str:
    env = {k: v for k, v in os.environ.items()
           if k not in ("JAX_COMPILATION_CACHE_DIR", "JAXJA_CACHE_DIR",
                        "JAXJA_COMPILATION_CACHE")}
    env.update(HOME=str(tmp_path / "home"), **env_vars)
    out = subprocess.run([sys.executable, "-c", ENABLE], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


@pytest.mark.parametrize("env_vars, expected", [
    ({}, "home/.cache/jaxja/xla"),
    ({"JAXJA_CACHE_DIR": "CACHE"}, "CACHE"),
    ({"JAXJA_COMPILATION_CACHE": "0"}, "None"),
    ({"JAX_COMPILATION_CACHE_DIR": "MINE"}, "None"),  # the user's own setting wins
])
def test_where_the_cache_goes(tmp_path, env_vars, expected):
    env_vars = {k: str(tmp_path / v) if v.isupper() else v for k, v in env_vars.items()}
    got = enabled(tmp_path, **env_vars)
    if expected == "None":
        assert got == "None"
    else:
        assert got == str(tmp_path / expected) and os.path.isdir(got)
