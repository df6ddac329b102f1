"""jaxja: joint attention for multi-agent coordination and social learning, in JAX.

The layers, each importing only those below it (a test reads the imports):

* `jaxja.config`: the settings (`TrainConfig`, `NetConfig`, presets);
* `jaxja.agents`: the recurrent visual-attention and conv-LSTM networks, the vmapped agents and
  the joint-attention bonus;
* `jaxja.algos`: the learners (recurrent PPO, MADDPG), GAE, the replay, evaluation;
* `jaxja.run`: the training run (checkpoints, resume, signals, devices, processes), sweeps and
  reading a finished run;
* `jaxja.study`: `jaxja reproduce`; `jaxja.cli`: the `jaxja` command.

The environments live in the stand-alone package `jaxja_envs`.
"""

from typing import Any

from jaxja.config import PRESETS, NetConfig, TrainConfig, preset
from jaxja.config.compiler import COMPILER_OPTIONS, jit

__all__ = ["COMPILER_OPTIONS", "PRESETS", "NetConfig", "TrainConfig", "jit", "make_train",
           "preset"]
__version__ = "0.1.0"


def make_train(config: TrainConfig) -> Any:
    """`train(key) -> (final state, metrics stacked over evaluation points)`: a whole run as
    one pure, compiled-as-one-program function; `jaxja.jit(jax.vmap(train))(keys)` runs seeds
    (`jax.jit` with jaxja's compiler options, `jaxja.config.compiler`).
    The experts of `config.experts` (a finished run) are loaded here.
    """
    from jaxja.algos.train import build_train
    from jaxja.run.expert_runs import load_experts

    return build_train(config, load_experts(config, config.make_env().num_agents))
