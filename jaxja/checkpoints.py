"""Orbax checkpoints of the whole training state, one per chunk."""

from __future__ import annotations

import math
import pathlib
from typing import Any

import jax
import jax.numpy as jnp
import orbax.checkpoint as ocp


class Checkpoints:
    """Keeps the last `keep` chunk-end states of a run under DIR/checkpoints."""

    def __init__(self, run_dir: pathlib.Path, keep: int = 2):
        options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=True)
        self.manager = ocp.CheckpointManager((run_dir / "checkpoints").resolve(),
                                             options=options)

    def latest(self) -> int | None:
        return self.manager.latest_step()

    # The state is saved as its flat list of leaves (orbax refuses zero-size arrays, such as
    # an observation's empty `extra`; those are rebuilt from the state's structure on restore).
    def save(self, step: int, state: Any) -> None:
        leaves = jax.tree.leaves(state)
        flat = {f"{i:04d}": x for i, x in enumerate(leaves) if x.size}
        self.manager.save(step, args=ocp.args.StandardSave(flat))
        self.manager.wait_until_finished()

    def restore(self, step: int, like: Any) -> Any:
        leaves, treedef = jax.tree.flatten(like)
        abstract = {f"{i:04d}": jax.ShapeDtypeStruct(x.shape, x.dtype)
                    for i, x in enumerate(leaves) if math.prod(x.shape)}
        flat = self.manager.restore(step, args=ocp.args.StandardRestore(abstract))
        out = [flat[f"{i:04d}"] if math.prod(x.shape) else jnp.zeros(x.shape, x.dtype)
               for i, x in enumerate(leaves)]
        return jax.tree.unflatten(treedef, out)

    def close(self) -> None:
        self.manager.close()
