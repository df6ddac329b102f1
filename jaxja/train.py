"""`make_train(config) -> train(key)`: a whole run as one pure function (PureJaxRL style).

The runner (`jaxja.runner`) drives the same chunk function from Python to log, checkpoint and
resume between chunks; `train` scans it for users who want a single compiled program.
"""

from __future__ import annotations

from typing import Any

import jax

from jaxja.config import TrainConfig
from jaxja.learner import make_learner


def make_train(config: TrainConfig):
    learner = make_learner(config)

    def train(key: jax.Array) -> tuple[Any, dict[str, jax.Array]]:
        state = learner.init(key)
        return jax.lax.scan(lambda s, _: learner.chunk(s), state, None,
                            length=learner.config.num_chunks)

    return train
