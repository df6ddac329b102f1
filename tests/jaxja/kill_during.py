"""`python kill_during.py WHAT N JAXJA-ARGS...`: the jaxja CLI, killed by SIGKILL in the middle
of the N-th write of WHAT, as a power cut or the OOM killer would:

- metrics: a chunk's rows, torn half-way through (appended, then cut mid-row);
- checkpoint: a chunk's state, while orbax writes its temporary directory;
- tables: a sweep's tables, after metrics.csv and before summary.csv.
"""

import os
import pathlib
import signal
import sys
import threading
import time

from jaxja.cli.commands import main
from jaxja.run import rundir, sweep
from jaxja.run.checkpoints import Checkpoints


def die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def counted(n, fn):
    """fn, made to run its kill on the n-th call (calls before pass through)."""
    calls = [0]

    def wrapper(original, *args, **kwargs):
        calls[0] += 1
        if calls[0] < n:
            return original(*args, **kwargs)
        return fn(original, *args, **kwargs)
    return wrapper


def torn_rows(original, path, *args, **kwargs):
    size = path.stat().st_size if path.exists() else 0
    original(path, *args, **kwargs)
    with open(path, "r+b") as f:
        f.truncate(size + (path.stat().st_size - size) // 2)
    die()


def mid_save(original, self, step, state):
    def watch():  # orbax writes into a temporary directory, renamed when complete
        while True:
            if any("tmp" in p.name for p in pathlib.Path(self.dir).iterdir()):
                die()
            time.sleep(0.0005)
    threading.Thread(target=watch, daemon=True).start()
    original(self, step, state)
    die()  # the save was too quick to catch: die right after it, before the next write


def between_tables(original, *args, **kwargs):
    die()


def patch(owner, name, fn):
    original = getattr(owner, name)
    setattr(owner, name, lambda *a, **k: fn(original, *a, **k))


if __name__ == "__main__":
    what, n, argv = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
    if what == "metrics":
        patch(rundir, "append_rows", counted(n, torn_rows))
    elif what == "checkpoint":
        patch(Checkpoints, "save", counted(n, mid_save))
    elif what == "tables":
        patch(sweep, "summarize", counted(n, between_tables))
    else:
        raise SystemExit(f"WHAT={what!r}: allowed metrics, checkpoint, tables")
    sys.exit(main(argv))
