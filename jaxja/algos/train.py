"""`build_train(config, experts) -> train(key)`: a whole run as one pure function (PureJaxRL
style); `jaxja.make_train(config)` is it with the config's experts loaded.

The runner (`jaxja.run.runner`) drives the same chunk function from Python to log, checkpoint and
resume between chunks; `train` scans it for users who want a single compiled program.
"""

from __future__ import annotations

from typing import Any

import jax

from jaxja.algos.experts import Experts
from jaxja.algos.methods import make_learner
from jaxja.config import TrainConfig


def build_train(config: TrainConfig, experts: Experts | None = None):
    """`train(key)`; `experts`: the frozen agents of `config.experts`, already loaded."""
    learner = make_learner(config, experts=experts)

    def train(key: jax.Array) -> tuple[Any, dict[str, jax.Array]]:
        state = learner.init(key)
        return jax.lax.scan(lambda s, _: learner.chunk(s), state, None,
                            length=learner.config.num_chunks)

    return train
