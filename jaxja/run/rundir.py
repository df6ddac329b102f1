"""A run directory on disk: creating it, locking it, reading its config, writing its files
so that a crash, a full disk or a second process never damages what was written before.

DIR/config.json, DIR/run.json (seeds), DIR/metrics.csv, DIR/checkpoints/, DIR/.lock (while a
process trains in it: its pid and host).
"""

from __future__ import annotations

import csv
import errno
import json
import os
import pathlib
import shutil
import socket
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from jaxja.config import TrainConfig

LOCK = ".lock"
_HELD: set[pathlib.Path] = set()  # locks this process holds


class RunDirError(RuntimeError):
    """The run directory cannot be used as asked (with what to do instead)."""


class DiskFullError(RunDirError):
    pass


# ----- writing ----------------------------------------------------------------------------------
@contextmanager
def writing(path: pathlib.Path, chunks_done: int | None = None,
            run_dir: pathlib.Path | None = None) -> Iterator[None]:
    """Turn a full disk while writing `path` into one clear DiskFullError (saying what is
    intact when `chunks_done` is given)."""
    try:
        yield
    except OSError as err:
        if err.errno not in (errno.ENOSPC, errno.EDQUOT):
            raise
        kept = "" if chunks_done is None else (
            f"; the run is intact up to chunk {chunks_done}: free some space and continue it "
            f"with `jaxja train --out {run_dir or path.parent} --resume`")
        raise DiskFullError(f"no space left on the device writing {path}{kept}") from err


def replace_text(path: pathlib.Path, text: str) -> None:
    """Write a whole file atomically: a crash leaves the old file or the new one."""
    tmp = path.with_name(path.name + ".tmp")
    with writing(path):
        tmp.write_text(text)
        os.replace(tmp, path)


def append_rows(path: pathlib.Path, fields: list[str], rows: list[dict[str, Any]],
                chunks_done: int) -> None:
    """Append CSV rows (the header first on a new file); on a full disk nothing of them stays.
    A file written by an older version keeps its own columns: metrics added since are left
    out of its rows, so that a resumed old run's metrics.csv stays one table."""
    new = not path.exists()
    size = 0 if new else path.stat().st_size
    if not new:
        fields = read_rows(path)[0] or fields
    try:
        with writing(path, chunks_done), open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerows(rows)
            f.flush()
            os.fsync(f.fileno())
    except DiskFullError:
        with open(path, "r+b") as f:  # drop a half-written row
            f.truncate(size)
        raise


def read_metrics(path: pathlib.Path) -> list[dict[str, float]]:
    """metrics.csv's rows as floats (an empty cell or "nan" reads as NaN)."""
    with open(path, newline="") as f:
        return [{k: float(v) if v not in ("", "nan") else float("nan") for k, v in row.items()}
                for row in csv.DictReader(f)]


def read_rows(path: pathlib.Path) -> tuple[list[str] | None, list[dict[str, str]]]:
    """(header, complete rows) of a metrics.csv; a half-written last row is left out."""
    if not path.exists():
        return None, []
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        rows = [r for r in reader if None not in r.values() and None not in r]
        return reader.fieldnames, rows


def keep_rows_before(path: pathlib.Path, chunks_done: int) -> None:
    """Drop the rows of chunks >= `chunks_done` (they are recomputed), atomically."""
    fields, rows = read_rows(path)
    if fields is None:
        return
    keep = [r for r in rows if r["chunk"].isdigit() and int(r["chunk"]) < chunks_done]
    tmp = path.with_name(path.name + ".tmp")
    with writing(path, chunks_done):
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields)
            w.writeheader()
            w.writerows(keep)
        os.replace(tmp, path)


# ----- the config of a run ----------------------------------------------------------------------
def read_json(path: pathlib.Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise RunDirError(f"{path} is missing: {path.parent} holds no complete run") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise RunDirError(f"{path} is not valid JSON ({err}); fix it by hand or start the run "
                          "afresh with --overwrite") from None
    if not isinstance(data, dict):
        raise RunDirError(f"{path} must hold a JSON object, got {type(data).__name__}")
    return data


def read_config(run_dir: pathlib.Path) -> tuple[TrainConfig, int, int]:
    """(config, num_seeds, first seed) of a run directory, validated; errors name the file,
    the key and the value."""
    path = run_dir / "config.json"
    try:
        config = TrainConfig.from_dict(read_json(path)).validate()
    except (ValueError, TypeError, KeyError) as err:
        raise RunDirError(f"{path}: {err}") from None
    return (config, *read_seeds(run_dir))


def read_seeds(run_dir: pathlib.Path) -> tuple[int, int]:
    """(num_seeds, first seed) that run.json records; errors name the file and key."""
    meta_path = run_dir / "run.json"
    meta = read_json(meta_path)
    for key in ("num_seeds", "seed"):
        value = meta.get(key)
        if not isinstance(value, int) or isinstance(value, bool) or value < (key == "num_seeds"):
            raise RunDirError(f"{meta_path}: {key}={value!r} must be an integer >= "
                              f"{int(key == 'num_seeds')}")
    return meta["num_seeds"], meta["seed"]


def write_config(run_dir: pathlib.Path, config: TrainConfig, num_seeds: int, seed: int,
                 rows: list[dict[str, Any]] | None = None, devices: int | None = None) -> None:
    """config.json, and run.json: the seeds (and a sweep's rows, see `jaxja.run.runner.Run`),
    and the devices the seeds are split over (a `--resume` keeps them)."""
    replace_text(run_dir / "config.json", config.to_json())
    meta = {"num_seeds": num_seeds, "seed": seed, **({"rows": rows} if rows else {}),
            **({"devices": devices} if devices else {})}
    replace_text(run_dir / "run.json", json.dumps(meta))


def read_run_devices(run_dir: pathlib.Path) -> int | None:
    """The seed devices run.json records (None for a run from before they were recorded)."""
    path = run_dir / "run.json"
    return check_devices(read_json(path).get("devices"), path)


def check_devices(devices: Any, path: pathlib.Path) -> int | None:
    """A device count recorded in `path` (run.json, sweep.json): None or an integer >= 1."""
    if devices is not None and (not isinstance(devices, int) or isinstance(devices, bool)
                                or devices < 1):
        raise RunDirError(f"{path}: devices={devices!r} must be an integer >= 1")
    return devices


def tree_bytes(path: pathlib.Path) -> int:
    """The size of the files under `path` (a checkpoint)."""
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def default_rows(seed: int, num_seeds: int) -> list[dict[str, Any]]:
    """A run's rows (the lanes of its vmapped program): one per seed, no settings of its own."""
    return [{"seed": seed + s} for s in range(num_seeds)]


def read_run_rows(run_dir: pathlib.Path) -> list[dict[str, Any]] | None:
    """A sweep's rows from run.json (None for a plain run)."""
    path = run_dir / "run.json"
    rows = read_json(path).get("rows")
    if rows is not None and not (isinstance(rows, list) and all(
            isinstance(r, dict) and isinstance(r.get("seed"), int) for r in rows)):
        raise RunDirError(f"{path}: rows must be a list of objects with an integer seed")
    return rows


# ----- creating and locking ---------------------------------------------------------------------
def prepare(out: pathlib.Path, resume: bool, overwrite: bool) -> None:
    """Check that `out` may be used (never touching a run another process holds); with
    `overwrite`, empty it; create it."""
    if resume:
        if not (out / "config.json").exists():
            raise RunDirError(f"--resume: {out} holds no run (config.json is missing)")
        return
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise RunDirError(f"{out} exists and is not empty: pass --resume to continue the "
                              "run in it or --overwrite to replace it")
        check_unlocked(out)
        shutil.rmtree(out)
    with writing(out):
        out.mkdir(parents=True, exist_ok=True)


def _holder(path: pathlib.Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (json.JSONDecodeError, UnicodeDecodeError):
        return {}  # a lock being written, or garbage: held by someone unknown


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _stale(path: pathlib.Path, holder: dict[str, Any]) -> bool:
    """The lock's holder is a process of this host that is gone (or this process, from a run
    it no longer holds)."""
    if holder.get("host") != socket.gethostname() or not isinstance(holder.get("pid"), int):
        return False
    if holder["pid"] == os.getpid():
        return path.resolve() not in _HELD
    return not _alive(holder["pid"])


def check_unlocked(run_dir: pathlib.Path) -> None:
    path = run_dir / LOCK
    holder = _holder(path)
    if holder is not None and not _stale(path, holder):
        raise RunDirError(
            f"{run_dir} is in use by process {holder.get('pid', '?')} on host "
            f"{holder.get('host', '?')} (since {holder.get('started', '?')}); wait for it to "
            f"finish or stop it. If no such process runs, delete {path}")


def acquire(run_dir: pathlib.Path) -> Callable[[], None]:
    """Take the run directory's lock (a stale one is taken over with a warning); returns the
    function that releases it."""
    path = run_dir / LOCK
    record = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                         "started": time.strftime("%Y-%m-%d %H:%M:%S")})
    for _ in range(3):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            holder = _holder(path) or {}
            check_unlocked(run_dir)  # raises unless the lock is stale
            warnings.warn(f"taking over the stale lock {path} of process {holder.get('pid')} "
                          "(it no longer runs)", stacklevel=2)
            path.unlink(missing_ok=True)
            continue
        with os.fdopen(fd, "w") as f:
            f.write(record)
        _HELD.add(path.resolve())
        return lambda: release(path)
    raise RunDirError(f"could not take the lock {path}: other processes keep taking it")


def release(path: pathlib.Path) -> None:
    if path.resolve() in _HELD:
        _HELD.discard(path.resolve())
        path.unlink(missing_ok=True)


# ----- the run directory as one object -----------------------------------------------------------
class RunDir:
    """One run directory: its files, its lock and the readers of what it records. The runner,
    `jaxja.run.finished`, the study and the CLI read and hold runs through it."""

    def __init__(self, path: str | pathlib.Path):
        self.path = pathlib.Path(path)
        self._lock: pathlib.Path | None = None

    @property
    def metrics_file(self) -> pathlib.Path:
        return self.path / "metrics.csv"

    @property
    def started(self) -> bool:
        """Whether a run was started here (its config is written)."""
        return (self.path / "config.json").exists()

    def prepare(self, resume: bool, overwrite: bool) -> None:
        """Check that the directory may be used as asked; empty it (`overwrite`); create it."""
        prepare(self.path, resume, overwrite)

    def lock(self) -> None:
        """Hold the directory for this process until `release` (a stale lock is taken over)."""
        acquire(self.path)
        self._lock = self.path / LOCK

    def release(self) -> None:
        """Give the lock back (nothing when it is not held)."""
        if self._lock is not None:
            release(self._lock)
            self._lock = None

    def config(self) -> tuple[TrainConfig, int, int]:
        """(config, num_seeds, first seed), validated; errors name the file and key."""
        return read_config(self.path)

    def rows(self) -> list[dict[str, Any]]:
        """The lanes the run trains: a sweep's rows, or one per seed (run.json alone)."""
        num_seeds, seed = read_seeds(self.path)
        return read_run_rows(self.path) or default_rows(seed, num_seeds)

    def devices(self) -> int | None:
        """The seed devices the run was started with (None: not recorded)."""
        return read_run_devices(self.path)

    def record(self) -> dict[str, Any]:
        """What a resume reads, as JSON-ready data (sent from process 0 to the others)."""
        config, num_seeds, seed = self.config()
        return {"config": json.loads(config.to_json()), "num_seeds": num_seeds, "seed": seed,
                "rows": read_run_rows(self.path), "devices": self.devices()}

    def write(self, config: TrainConfig, num_seeds: int, seed: int,
              rows: list[dict[str, Any]] | None = None, devices: int | None = None) -> None:
        write_config(self.path, config, num_seeds, seed, rows, devices)

    def metrics(self) -> list[dict[str, float]]:
        return read_metrics(self.metrics_file)

    def layout(self) -> tuple[int, int, int | None] | None:
        """(seeds, env devices per seed, recorded seed devices), read without validating (the
        CLI needs it before JAX starts); None when the files do not read: the run's own checks
        then name what is wrong."""
        try:
            meta = json.loads((self.path / "run.json").read_text())
            seeds = int(meta["num_seeds"])
            devices = check_devices(meta.get("devices"), self.path / "run.json")
            config = json.loads((self.path / "config.json").read_text())
            return seeds, int(config.get("env_devices", 1)), devices
        except (OSError, ValueError, KeyError, TypeError, AttributeError, RunDirError):
            return None
