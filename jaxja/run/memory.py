"""Whether a run's compiled programs fit in the memory this process may use, checked before
they run, and what would fit when they do not.

What a program needs is XLA's own account of it (`compiled.memory_analysis()`: its
arguments, outputs and temporaries, per device), times the devices whose memory this process
holds (on CPU every host device lives in the process's memory), plus the host copy of the
state that each chunk saves. What the process may use is the smallest of: the machine's
available memory (MemAvailable), a cgroup limit, the address-space limit (RLIMIT_AS), a
caller's own limit, and on an accelerator the device's free memory. A run is refused unless
what it needs fits in `1 - MARGIN` of that, less `HEADROOM` for what is not XLA's: Python,
the checkpoint writer, threads' stacks.
"""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
import resource
from typing import Any

import jax
import numpy as np

MARGIN = 0.10
HEADROOM = 256 * 2**20
_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


class DoesNotFit(RuntimeError):
    """A run whose programs need more memory than this process may use (with what fits)."""

    def __init__(self, message: str, need: Need, free: int):
        super().__init__(message)
        self.need, self.free = need, free


@dataclasses.dataclass(frozen=True)
class Need:
    """What one program of a run needs, in bytes, over every device of this process."""

    total: int  # arguments + outputs + temporaries - aliased, + the state's host copy
    held: int  # of which already allocated when it is checked (the arguments: the state)
    fixed: int  # the part that does not grow with envs or seeds (parameters and optimiser)
    lanes: int  # seed rows of the program in this process
    num_envs: int  # envs per seed

    def per_lane(self) -> float:
        return self.total / max(self.lanes, 1)

    def per_env(self) -> float:
        return max(self.total - self.fixed, 0) / max(self.lanes * self.num_envs, 1)


def program_need(compiled: Any, state_like: Any, num_envs: int, lanes: int,
                 local_devices: int, host_copy: bool = True) -> Need:
    """The Need of `compiled` (a jax `Compiled`) run on `state_like` ([lanes, ...] leaves;
    leaves [lanes, num_envs, ...] grow with the envs). `local_devices`: the devices of this
    process that the program runs on (its memory analysis is per device)."""
    stats = compiled.memory_analysis()
    per_device = (stats.argument_size_in_bytes + stats.output_size_in_bytes
                  + stats.temp_size_in_bytes - stats.alias_size_in_bytes)
    state = _bytes(state_like)
    local_share = _local_share(state_like)
    held = int(stats.argument_size_in_bytes) * local_devices
    total = int(per_device) * local_devices + (int(state * local_share) if host_copy else 0)
    # parameters and optimiser state: arguments, outputs, gradients and two temporaries
    fixed = 5 * int(_bytes(state_like, lambda s: len(s) < 2 or s[1] != num_envs) * local_share)
    return Need(total=total, held=held, fixed=min(fixed, total), lanes=lanes,
                num_envs=num_envs)


def state_bytes(tree: Any) -> int:
    """Bytes of every leaf of `tree` (arrays or shape-dtype structs)."""
    return _bytes(tree)


def _bytes(tree: Any, keep: Any = lambda shape: True) -> int:
    return sum(int(np.prod(x.shape)) * np.dtype(x.dtype).itemsize
               for x in jax.tree.leaves(tree) if keep(tuple(x.shape)))


def _local_share(tree: Any) -> float:
    """The fraction of a sharded state that lives in this process (1 with one process)."""
    leaves = jax.tree.leaves(tree)
    sharding = getattr(leaves[0], "sharding", None) if leaves else None
    if sharding is None or jax.process_count() == 1:
        return 1.0
    mine = sum(d.process_index == jax.process_index() for d in sharding.device_set)
    return mine / len(sharding.device_set)


# ----- what the process may use --------------------------------------------------------------
def available(limit: int | None = None) -> tuple[int, str]:
    """(bytes this process may still allocate, what sets that bound): the smallest bound."""
    bounds = [(limit, "the run's memory limit")] if limit else []
    if jax.default_backend() != "cpu":
        bounds += _device_bounds()
    else:
        bounds += [(_meminfo("MemAvailable"), "available memory"), (_cgroup_free(), "the "
                   "cgroup's memory limit"), (_address_space_free(), "the address-space "
                   "limit (ulimit -v)")]
    found = [(int(b), name) for b, name in bounds if b is not None]
    if not found:
        return (2**62, "no known bound")
    return min(found)


def _device_bounds() -> list[tuple[int | None, str]]:
    out = []
    for d in jax.local_devices():
        stats = d.memory_stats() if hasattr(d, "memory_stats") else None
        if stats and "bytes_limit" in stats:
            free = stats["bytes_limit"] - stats.get("bytes_in_use", 0)
            out.append((free * len(jax.local_devices()), f"{d.platform} device memory"))
            break  # the devices of one process are alike: the per-device bound times them
    return out


def _meminfo(field: str) -> int | None:
    try:
        for line in pathlib.Path("/proc/meminfo").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _cgroup_free() -> int | None:
    for limit_file, usage_file in (("memory.max", "memory.current"),  # cgroup v2
                                   ("memory/memory.limit_in_bytes",
                                    "memory/memory.usage_in_bytes")):
        root = pathlib.Path("/sys/fs/cgroup")
        try:
            text = (root / limit_file).read_text().strip()
            if text == "max":
                return None
            limit, used = int(text), int((root / usage_file).read_text())
        except (OSError, ValueError):
            continue
        if limit < 2**60:  # cgroup v1 writes a huge number for "no limit"
            return max(limit - used, 0)
    return None


def _address_space_free() -> int | None:
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    try:
        pages = int(pathlib.Path("/proc/self/statm").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None
    return max(soft - pages * _PAGE, 0)


# ----- the verdict -----------------------------------------------------------------------------
def budget(free: int, held: int) -> int:
    """Of what is free now plus what the program already holds, what a run may plan to use."""
    return max(int((free + held) * (1 - MARGIN)) - HEADROOM, 0)


def fits(need: Need, free: int) -> bool:
    return need.total <= budget(free, need.held)


def max_envs(need: Need, free: int, multiple: int = 1) -> int:
    """The most envs per seed that fit (a multiple of `multiple`), by the linear estimate."""
    room = budget(free, need.held) - need.fixed
    if room <= 0 or need.per_env() <= 0:
        return 0
    n = int(room / (need.lanes * need.per_env()))
    return n // multiple * multiple


def max_lanes(need: Need, free: int) -> int:
    """The most seed rows (seeds, a sweep's lanes) that fit at the same envs."""
    return int(budget(free, need.held) / need.per_lane()) if need.per_lane() > 0 else 0


def gb(n: float) -> str:
    """Bytes in GB, MB or kB, whichever reads best."""
    for unit, size in (("GB", 1e9), ("MB", 1e6)):
        if n >= 0.1 * size:
            return f"{n / size:,.1f} {unit}"
    return f"{n / 1e3:,.0f} kB"


def refusal(need: Need, free: int, bound: str, rollout_len: int, multiple: int,
            what: str = "the run") -> str:
    """The one line that says what `what` needs, what there is, and what would fit."""
    line = (f"{what} needs {gb(need.total)} of memory and {gb(budget(free, need.held))} can be "
            f"used ({gb(free + need.held)} free, bound by {bound}, less {MARGIN:.0%} and "
            f"{gb(HEADROOM)} kept for the rest of the process): ")
    envs, lanes = max_envs(need, free, multiple), max_lanes(need, free)
    hints = []
    if envs >= multiple:
        hints.append(f"at most about {envs:,} envs per seed at rollout {rollout_len}")
    if 1 <= lanes < need.lanes:
        hints.append(f"or {lanes} seed(s) at {need.num_envs:,} envs")
    if not hints:
        hints.append("even one seed with the fewest envs does not fit")
    more = ", or add --devices" if jax.default_backend() != "cpu" else ""
    return (line + "; ".join(hints)
            + f". Lower --num-envs, --rollout-len or --seeds{more}")


def check(need: Need, rollout_len: int, multiple: int, limit: int | None = None,
          what: str = "the run") -> None:
    """Raise DoesNotFit (with the line) unless `need` fits now."""
    free, bound = available(limit)
    if not fits(need, free):
        raise DoesNotFit(refusal(need, free, bound, rollout_len, multiple, what), need, free)


def split_lanes(need: Need, free: int, lanes: int, devices: int = 1) -> int:
    """Lanes per part when `lanes` lanes do not fit: as many as fit (a multiple of
    `devices` where the lanes allow), at least 1."""
    per = max(max_lanes(need, free), 1)
    if per >= devices:
        per = per // devices * devices
    return max(1, min(per, lanes))


def parts(lanes: int, per_part: int) -> int:
    return math.ceil(lanes / per_part)
