"""Orbax checkpoints of the whole training state, one per chunk.

Saves are synchronous: a save that fails (a full disk) raises here, in the caller's thread,
and never leaves a half-written checkpoint that orbax would take for a finished one. A
checkpoint that cannot be read back (a crash or a full disk while writing it) is moved to
DIR/checkpoints-damaged/ and the previous one is used.
"""

from __future__ import annotations

import errno
import logging
import math
import pathlib
import shutil
import warnings
from typing import Any

import jax
import jax.numpy as jnp
import orbax.checkpoint as ocp

_MARGIN = 256 * 1024  # orbax's metadata and manifests beside the arrays


class CheckpointMismatch(ValueError):
    """A checkpoint that reads back but holds a state of another shape."""


class Checkpoints:
    """Keeps the last `keep` chunk-end states of a run under DIR/checkpoints."""

    def __init__(self, run_dir: pathlib.Path, keep: int = 2):
        self.dir = (run_dir / "checkpoints").resolve()
        self.keep = keep
        self.damaged_dir = (run_dir / "checkpoints-damaged").resolve()
        # With several processes only process 0 saves and reads (jaxja.run.distributed): orbax
        # must not wait for the others at its barriers.
        me = jax.process_index()
        alone = ocp.options.MultiprocessingOptions(primary_host=me, active_processes={me})
        options = ocp.CheckpointManagerOptions(
            max_to_keep=keep, create=True, enable_async_checkpointing=False,
            multiprocessing_options=alone if jax.process_count() > 1 else
            ocp.options.MultiprocessingOptions())
        self.manager = ocp.CheckpointManager(self.dir, options=options)

    def latest(self) -> int | None:
        return self.manager.latest_step()

    # The state is saved as its flat list of leaves (orbax refuses zero-size arrays, such as
    # an observation's empty `extra`; those are rebuilt from the state's structure on restore).
    def save(self, step: int, state: Any) -> None:
        """Save `state` as checkpoint `step`; OSError(ENOSPC) when the disk cannot hold it
        (checked first: an uncompressed copy must fit, so orbax never starts a write it
        cannot finish)."""
        leaves = jax.tree.leaves(state)
        flat = {f"{i:04d}": x for i, x in enumerate(leaves) if x.size}
        target = str(self.dir / str(step))
        needed = sum(x.nbytes for x in flat.values()) + _MARGIN
        if shutil.disk_usage(self.dir).free < needed:
            raise OSError(errno.ENOSPC, f"No space left on device (a checkpoint needs about "
                          f"{needed // 1024} KiB)", target)
        absl = logging.getLogger("absl")  # orbax's threads log a failed write as errors
        level, absl.level = absl.level, logging.CRITICAL
        try:
            self.manager.save(step, args=ocp.args.StandardSave(flat))
            self.manager.wait_until_finished()
        except Exception as err:
            if _disk_full(err):
                raise OSError(errno.ENOSPC, "No space left on device", target) from err
            raise
        finally:
            absl.setLevel(level)

    def restore(self, step: int, like: Any) -> Any:
        """The state of checkpoint `step`, shaped as `like`. CheckpointMismatch when it reads
        back but holds another state (another config or jaxja version wrote it)."""
        leaves, treedef = jax.tree.flatten(like)
        abstract = {f"{i:04d}": jax.ShapeDtypeStruct(x.shape, x.dtype)
                    for i, x in enumerate(leaves) if math.prod(x.shape)}
        try:
            flat = self.manager.restore(step, args=ocp.args.StandardRestore(abstract))
        except Exception:
            # readable without the target: not damaged, another state
            saved = self.manager.restore(step, args=ocp.args.StandardRestore())
            raise CheckpointMismatch(self._mismatch(step, abstract, saved)) from None
        if any(flat[k].shape != v.shape or flat[k].dtype != v.dtype
               for k, v in abstract.items()):
            raise CheckpointMismatch(self._mismatch(step, abstract, flat))
        out = [flat[f"{i:04d}"] if math.prod(x.shape) else jnp.zeros(x.shape, x.dtype)
               for i, x in enumerate(leaves)]
        return jax.tree.unflatten(treedef, out)

    def _mismatch(self, step: int, expected: dict[str, Any], saved: dict[str, Any]) -> str:
        if set(expected) != set(saved):
            what = f"{len(saved)} arrays where this config's state has {len(expected)}"
        else:
            k = next(k for k, v in expected.items()
                     if (saved[k].shape, saved[k].dtype) != (v.shape, v.dtype))
            what = (f"state array {int(k)} is {saved[k].dtype}{list(saved[k].shape)} where "
                    f"this config's is {expected[k].dtype}{list(expected[k].shape)}")
        return (f"checkpoint {step} in {self.dir} holds another training state ({what}): it "
                f"was written by another config or jaxja version, so it cannot resume here. "
                f"Nothing was changed; train into a new --out (or --overwrite this one)")

    def restore_latest_good(self, like: Any) -> tuple[Any, int] | None:
        """(state, step) of the newest checkpoint that reads back; damaged newer ones are moved
        aside with a warning. None when there is no checkpoint."""
        while (step := self.latest()) is not None:
            try:
                return self.restore(step, like), step
            except CheckpointMismatch:
                raise  # readable, only not this state: nothing is set aside
            except Exception as err:  # orbax raises many kinds on damaged files
                self._set_aside(step, err)
        return None

    def _set_aside(self, step: int, err: Exception) -> None:
        self.damaged_dir.mkdir(parents=True, exist_ok=True)
        target = self.damaged_dir / f"{step}"
        if target.exists():
            shutil.rmtree(target)
        shutil.move(str(self.dir / str(step)), str(target))
        self.manager.reload()
        previous = self.latest()
        fallback = (f"falling back to checkpoint {previous}" if previous is not None
                    else "no earlier checkpoint: starting from scratch")
        warnings.warn(f"checkpoint {step} in {self.dir} is damaged ({type(err).__name__}: "
                      f"{str(err)[:200]}); moved it to {target}, {fallback}", stacklevel=3)

    def close(self) -> None:
        self.manager.close()


def _disk_full(err: BaseException | None) -> bool:
    while err is not None:
        if isinstance(err, OSError) and err.errno in (errno.ENOSPC, errno.EDQUOT):
            return True
        if "No space left on device" in str(err):
            return True
        err = err.__cause__ or err.__context__
    return False
