"""The machine a result came from: recorded by each run (DIR/machines.jsonl, one line per
`train` call) and by every benchmark figure, so a result names where it was measured."""

from __future__ import annotations

import json
import os
import pathlib
import platform
import subprocess
import time
from typing import Any

import jax
import jaxlib
import numpy as np

from jaxja.config import compiler

MACHINES = "machines.jsonl"


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo), or what platform knows where there is none."""
    try:
        with open("/proc/cpuinfo") as fh:
            return next((ln.split(":", 1)[1].strip() for ln in fh
                         if ln.startswith("model name")), platform.processor())
    except OSError:
        return platform.processor()


def usable_cores() -> int:
    """Cores this process may run on (its affinity: `taskset` narrows it)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def code_version() -> str:
    """The jaxja code a result comes from: the installed version, and where the package runs
    from a git checkout its commit ('0.1.0+d7ac10f', '+dirty' with uncommitted changes)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        text = version("jaxja")
    except PackageNotFoundError:
        text = "(not installed)"
    commit = checkout_commit()
    return f"{text}+{commit}" if commit else text


def checkout_commit() -> str | None:
    """The commit of the git checkout the package runs from ('d7ac10f', 'd7ac10f+dirty' with
    uncommitted changes to the code), or None outside one."""
    root = pathlib.Path(__file__).resolve().parents[2]  # the checkout's root, if any
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--show-toplevel",
                               "--short", "HEAD"], capture_output=True, text=True, timeout=10)
        changes = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                  "--untracked-files=no", "--", "jaxja", "jaxja_envs"],
                                 capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):  # no git here
        return None
    lines = head.stdout.split()
    # an installed copy inside some other repository (a venv in a checkout) is not its commit
    if head.returncode or len(lines) != 2 or pathlib.Path(lines[0]).resolve() != root:
        return None
    return lines[1] + ("+dirty" if changes.stdout.strip() else "")


def machine() -> dict[str, Any]:
    dev = jax.devices()[0]
    return {
        "nproc": usable_cores(), "cpu_count": os.cpu_count(), "cpu": cpu_model(),
        "jax": jax.__version__, "jaxlib": jaxlib.__version__,
        "backend": jax.default_backend(), "device": dev.device_kind,
        "num_devices": jax.device_count(), "platform": platform.platform(),
        "python": platform.python_version(), "numpy": np.__version__,
    }


def record_machine(run_dir: pathlib.Path, first_chunk: int,
                   memory_bytes: int | None = None) -> None:
    """Append where the chunks from `first_chunk` on are trained to DIR/machines.jsonl, and
    what their program needs in memory (`jaxja.run.memory`)."""
    m = machine()
    line = {"first_chunk": first_chunk, "started": time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                                                  time.gmtime()),
            "cpu": m["cpu"], "cores": m["nproc"], "device": m["device"],
            "devices": m["num_devices"], "jax": m["jax"], "jaxja": code_version(),
            "xla_flags": os.environ.get("XLA_FLAGS", ""),
            "compiler_options": compiler.COMPILER_OPTIONS,
            **({"memory_bytes": memory_bytes} if memory_bytes is not None else {})}
    with open(run_dir / MACHINES, "a") as fh:
        fh.write(json.dumps(line) + "\n")


def read_machines(run_dir: pathlib.Path) -> list[dict[str, Any]]:
    """The lines of DIR/machines.jsonl, first chunk first ([] for a run without one)."""
    path = run_dir / MACHINES
    if not path.exists():
        return []
    lines = []
    for text in path.read_text().splitlines():
        try:
            lines.append(json.loads(text))
        except json.JSONDecodeError:  # a line cut short by a crash
            continue
    return sorted(lines, key=lambda m: m["first_chunk"])
