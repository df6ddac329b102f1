"""Where the suite's time goes: per test, the seconds JAX spends tracing, lowering and XLA
compiling (in the pytest processes; the CLI subprocesses the tests start are not seen), by
program name, from JAX's own monitoring events.

    python -m pytest -n 2 -q -p tests.compile_profile     # writes .pytest_cache/compile-profile/
    python -m tests.compile_profile                        # the totals and the costliest tests
"""

from __future__ import annotations

import collections
import json
import os
import pathlib
import sys
import time

import pytest
from jax import monitoring

OUT = pathlib.Path(__file__).resolve().parent.parent / ".pytest_cache" / "compile-profile"
EVENTS = {"/jax/core/compile/jaxpr_trace_duration": "trace",
          "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
          "/jax/core/compile/backend_compile_duration": "compile",
          "/jax/compilation_cache/compile_time_saved_sec": "cache_saved"}
_current = {"test": "-"}
_seconds: collections.Counter = collections.Counter()


def _listener(event: str, duration: float, **kwargs: object) -> None:
    if event in EVENTS:
        key = (_current["test"], EVENTS[event], str(kwargs.get("fun_name", "")))
        _seconds[key] += duration
        if key[1] == "compile":  # a count, not seconds: the programs XLA compiled (cache misses)
            _seconds[(key[0], "programs", key[2])] += 1


monitoring.register_event_duration_secs_listener(_listener)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    _current["test"] = item.nodeid
    start = time.perf_counter()
    yield
    _seconds[(item.nodeid, "wall", "")] += time.perf_counter() - start


def pytest_sessionfinish(session):
    OUT.mkdir(parents=True, exist_ok=True)
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    with open(OUT / f"{worker}.jsonl", "w") as f:
        for (test, kind, program), seconds in _seconds.items():
            f.write(json.dumps(dict(test=test, kind=kind, program=program,
                                    seconds=round(seconds, 3))) + "\n")


def summary(path: pathlib.Path = OUT, top: int = 20) -> str:
    rows = [json.loads(line) for f in sorted(path.glob("*.jsonl")) for line in open(f)]
    totals, by_test = collections.Counter(), collections.defaultdict(collections.Counter)
    for r in rows:
        totals[r["kind"]] += r["seconds"]
        by_test[r["test"]][r["kind"]] += r["seconds"]
    lines = ["over all tests: " + ", ".join(
        f"{k} {v:.0f}" + ("" if k == "programs" else " s") for k, v in totals.items())]
    for test, kinds in sorted(by_test.items(), key=lambda kv: -kv[1]["wall"])[:top]:
        lines.append(f"{kinds['wall']:7.1f} s  (trace {kinds['trace']:5.1f}, lower "
                     f"{kinds['lower']:5.1f}, compile {kinds['compile']:6.1f} for "
                     f"{kinds['programs']:3.0f} programs)  {test}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(summary(pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else OUT))
