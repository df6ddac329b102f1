"""Several processes (hosts) training one run: `jax.distributed` joins them into one device
mesh, each process holds its share of the seeds, and process 0 does all the file work.

Process 0 alone reads and writes the run directory (config, metrics, plots, checkpoints, the
lock): the others get the config and a restored state from it by broadcast, and every chunk's
metrics and state are gathered to it. So the run directory needs no shared filesystem, and
the reliability rules of `jaxja.run.rundir` and `jaxja.run.checkpoints` stay one code path. The
cost is one gather of the state per chunk (parameters, optimiser and env states: megabytes).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Callable
from typing import Any

import jax
import numpy as np
from jax.experimental import multihost_utils

# The coordination service's clocks: a process that sends no heartbeat for HEARTBEAT_TIMEOUT_S
# is dead to the others (JAX then ends them: a hung or unreachable process), and at a normal
# exit a process waits at most SHUTDOWN_TIMEOUT_S for the others to exit too. A process that
# dies outright closes its connections, and the others' next collective fails at once.
HEARTBEAT_TIMEOUT_S = 30
SHUTDOWN_TIMEOUT_S = 30
# The exit status of a process whose peer was lost.
LOST_EXIT_CODE = 3

# The environment variables a launcher can set instead of the flags.
ENV_VARS = {"coordinator": "JAXJA_COORDINATOR", "num_processes": "JAXJA_NUM_PROCESSES",
            "process_id": "JAXJA_PROCESS_ID"}


def settings_from_env(coordinator: str | None, num_processes: int | None,
                      process_id: int | None) -> tuple[str | None, int | None, int | None]:
    """The flags, with the JAXJA_* environment variables filling those not given."""
    def pick(value: Any, name: str, cast: Any) -> Any:
        raw = os.environ.get(ENV_VARS[name])
        if value is not None or raw in (None, ""):
            return value
        try:
            return cast(raw)
        except ValueError:
            raise ValueError(f"{ENV_VARS[name]}={raw!r}: must be {cast.__name__}") from None
    return (pick(coordinator, "coordinator", str), pick(num_processes, "num_processes", int),
            pick(process_id, "process_id", int))


def check_settings(coordinator: str | None, num_processes: int | None,
                   process_id: int | None) -> None:
    """Errors for settings that cannot start (before JAX starts)."""
    if coordinator is None:
        if num_processes is not None or process_id is not None:
            raise ValueError("--num-processes and --process-id need --coordinator HOST:PORT "
                             "(or --coordinator auto on SLURM, Open MPI or Kubernetes)")
        return
    if coordinator == "auto":
        return
    host, _, port = coordinator.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"--coordinator {coordinator!r}: must be HOST:PORT (process 0's "
                         "address, e.g. 10.0.0.1:1234) or auto")
    if num_processes is None or process_id is None:
        raise ValueError("--coordinator HOST:PORT needs --num-processes P and --process-id I "
                         f"(or {ENV_VARS['num_processes']} and {ENV_VARS['process_id']})")
    if num_processes < 1 or not 0 <= process_id < num_processes:
        raise ValueError(f"--num-processes {num_processes} --process-id {process_id}: need "
                         "P >= 1 and 0 <= I < P")


def initialize(coordinator: str | None, num_processes: int | None = None,
               process_id: int | None = None) -> None:
    """Join the processes of a run (nothing without a coordinator). Must run before any JAX
    computation. `coordinator="auto"` lets JAX read the cluster's own variables."""
    check_settings(coordinator, num_processes, process_id)
    if coordinator is None:
        return
    if jax.config.jax_platforms in (None, "", "cpu") or "cpu" in str(jax.config.jax_platforms):
        # CPU devices of different processes talk through gloo (XLA's default has none).
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    clocks = dict(heartbeat_timeout_seconds=HEARTBEAT_TIMEOUT_S,
                  shutdown_timeout_seconds=SHUTDOWN_TIMEOUT_S)
    if coordinator == "auto":
        jax.distributed.initialize(**clocks)
    else:
        jax.distributed.initialize(coordinator, num_processes, process_id, **clocks)


def lost_process_message(err: BaseException) -> str | None:
    """One line for an error that says another process of the run is gone (a collective
    whose connection to it broke: killed, out of memory, its host lost), else None."""
    if "Gloo" not in str(err) or not multi_process():
        return None
    count, me = jax.process_count(), jax.process_index()
    address = re.search(r"\[([^\]\s/]+)\]:\d+", str(err))
    where = f" (at {address.group(1)})" if address else ""
    lost = f"process {1 - me} of 2{where}" if count == 2 else f"a process of {count}{where}"
    return (f"lost {lost}: its connection closed (killed, out of memory or its host gone), "
            f"so process {me} stopped too. The run directory keeps every finished chunk: "
            f"start all {count} processes again with --resume")


def multi_process() -> bool:
    return jax.process_count() > 1


def is_writer() -> bool:
    """Process 0 writes the run directory."""
    return jax.process_index() == 0


def to_host(tree: Any) -> Any:
    """Numpy copies of (global) arrays, whole on every process."""
    if not multi_process():
        return jax.device_get(tree)
    return multihost_utils.process_allgather(tree, tiled=True)


def to_global(tree: Any, sharding: jax.sharding.Sharding) -> Any:
    """Global arrays laid out by `sharding` from host arrays that every process holds whole."""
    if not multi_process():
        return jax.device_put(tree, sharding)
    def put(x: Any) -> jax.Array:
        x = np.asarray(x)
        return jax.make_array_from_callback(x.shape, sharding, lambda index: x[index])
    return jax.tree.map(put, tree)


def from_writer(tree: Any) -> Any:
    """Process 0's value of `tree` (same structure and shapes everywhere) on every process."""
    if not multi_process():
        return tree
    return multihost_utils.broadcast_one_to_all(tree, is_source=is_writer())


def text_from_writer(text: str | None) -> str:
    """Process 0's string on every process (the others pass anything)."""
    if not multi_process():
        return text
    data = np.frombuffer((text or "").encode() if is_writer() else b"", np.uint8)
    size = int(from_writer(np.int64(data.size)))
    padded = np.zeros(size, np.uint8)
    padded[:data.size] = data[:size]
    return bytes(np.asarray(from_writer(padded))).decode()


def on_writer(fn: Callable[[], str | None]) -> str | None:
    """`fn()` on process 0 only; its result (text or None), or its error, reaches every
    process (an error on process 0 alone would leave the others waiting forever)."""
    if not multi_process():
        return fn()
    result, error = None, None
    if is_writer():
        try:
            result = fn()
        except Exception as err:  # re-raised below, on every process
            error = err
    message = {"error": f"{type(error).__name__}: {error}"} if error else {"result": result}
    data = json.loads(text_from_writer(json.dumps(message)))
    if error is not None:
        raise error
    if "error" in data:
        raise RuntimeError(f"process 0 stopped the run: {data['error']}")
    return data["result"]


def check_same_settings(settings: dict[str, Any]) -> None:
    """Every process must train what process 0 trains (one flag different would silently
    split the seeds of two different runs); all processes raise together."""
    if not multi_process():
        return
    text = json.dumps(settings, sort_keys=True)
    digest = np.frombuffer(hashlib.sha256(text.encode()).digest(), np.uint8)
    digests = np.asarray(multihost_utils.process_allgather(digest))
    differ = [i for i in range(len(digests)) if (digests[i] != digests[0]).any()]
    if differ:
        raise ValueError(f"processes {differ} were started with other settings than process "
                         f"0: give every process the same flags (this is process "
                         f"{jax.process_index()}: {text})")
