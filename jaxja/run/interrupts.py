"""Stopping a run cleanly on Ctrl-C (SIGINT) or SIGTERM (what cluster schedulers send).

While a `StopOnSignal` is active, a signal only records itself. Compiling and running a chunk
happen in a worker thread the main thread waits on, so a signal there drops the chunk in
progress at once; during the writes between chunks it waits until they are done. Either way
the run stops with `RunInterrupted` at a point `--resume` continues from exactly.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from typing import Any

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class RunInterrupted(Exception):
    """The run stopped on a signal; `busy` says a compiled call was abandoned mid-way (the
    process should then exit without waiting for it)."""

    def __init__(self, message: str, signum: int, busy: bool):
        super().__init__(message)
        self.signum, self.busy = signum, busy

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class StopOnSignal:
    """Context manager: records SIGINT and SIGTERM instead of raising (main thread only)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        self.signum = signum

    def __enter__(self) -> StopOnSignal:
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in _SIGNALS}
        return self

    def __exit__(self, *exc: Any) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)

    def call(self, fn: Callable[[], Any], poll_s: float = 0.1) -> Any:
        """fn() in a worker thread; returns its result, or None if a signal came first."""
        out: dict[str, Any] = {}

        def work() -> None:
            try:
                out["value"] = fn()
            except BaseException as err:  # re-raised in the caller's thread
                out["error"] = err

        worker = threading.Thread(target=work, daemon=True, name="jaxja-chunk")
        worker.start()
        while worker.is_alive():
            worker.join(poll_s)
            if self.signum is not None and worker.is_alive():
                return None
        if "error" in out:
            raise out["error"]
        return out["value"]


class NoSignals:
    """The same interface without handling signals (library use, notebooks)."""

    signum = None

    def __enter__(self) -> NoSignals:
        return self

    def __exit__(self, *exc: Any) -> None:
        pass

    @staticmethod
    def call(fn: Callable[[], Any]) -> Any:
        return fn()
