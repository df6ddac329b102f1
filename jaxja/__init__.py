"""jaxja: joint attention for multi-agent coordination and social learning, in JAX.

The learner side: recurrent visual-attention agents (`jaxja.nets`), the joint-attention bonus
(`jaxja.bonus`), independent recurrent PPO (`jaxja.ppo`), the MADDPG baseline
(`jaxja.maddpg`), and the runner and CLI that drive them (`jaxja.runner`, `jaxja.cli`).
The environments live in the stand-alone package `jaxja_envs`.
"""

from jaxja.config import PRESETS, TrainConfig, preset
from jaxja.nets import NetConfig

__all__ = ["PRESETS", "NetConfig", "TrainConfig", "make_train", "preset"]
__version__ = "0.1.0"


def make_train(config: TrainConfig):
    """`train(key) -> (final state, metrics stacked over evaluation points)`: a whole run as
    one pure, compiled-as-one-program function; `jax.jit(jax.vmap(train))(keys)` runs seeds.
    """
    from jaxja.train import make_train as _make_train

    return _make_train(config)
