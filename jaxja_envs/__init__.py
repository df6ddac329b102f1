"""jaxja_envs: multi-agent, fully observed MiniGrid worlds as pure JAX functions.

    import jax, jaxja_envs
    env = jaxja_envs.make("Meetup")
    obs, state = env.reset(jax.random.key(0))
    obs, state, reward, done, info = env.step(key, state, actions)
"""
from jaxja_envs import constants, spaces
from jaxja_envs.adapters import gymnasium_env, jaxmarl_env, pettingzoo_env
from jaxja_envs.engine import MultiGridEnv
from jaxja_envs.envs import ColorGather, Empty, Meetup, StagHunt, TaskList
from jaxja_envs.layout import from_ascii
from jaxja_envs.registry import make, register, registered
from jaxja_envs.types import EnvState, Observation
from jaxja_envs.wrappers import AutoReset, EpisodeStats

__all__ = ["AutoReset", "ColorGather", "Empty", "EnvState", "EpisodeStats", "Meetup",
           "MultiGridEnv", "Observation", "StagHunt", "TaskList", "constants", "from_ascii",
           "gymnasium_env", "jaxmarl_env", "make", "pettingzoo_env", "register", "registered",
           "spaces"]

from jaxja_envs import render  # noqa: E402  (NumPy renderer; imageio loads on the first GIF)

__all__ += ["render"]
