"""Gymnasium: one-agent settings of jaxja's environments as `gymnasium.Env`.

    env = jaxja_envs.gymnasium_env("Empty", size=6)        # or any env with num_agents=1
    env = gymnasium.make("jaxja_envs.adapters.gymnasium:jaxja/Empty-8x8-v0")  # registers them
    obs, info = env.reset(seed=0)                          # obs: dict image, direction, ...
    obs, reward, terminated, truncated, info = env.step(2)

The observation is agent 0's part of jaxja's Observation (NumPy), the action an int in 0..6.
Reset and step are compiled once per env configuration; `reset(seed=...)` seeds the env's
NumPy generator (`np_random`), which draws the JAX key of the episode.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from jaxja_envs import registry, spaces
from jaxja_envs.adapters import _host

# gymnasium ids registered at `import jaxja_envs` when gymnasium is installed:
# id -> (registered jaxja name, settings).
GYMNASIUM_IDS: dict[str, tuple[str, dict[str, Any]]] = {
    "jaxja/Empty-5x5-v0": ("Empty", {"size": 5}),
    "jaxja/Empty-6x6-v0": ("Empty", {"size": 6}),
    "jaxja/Empty-8x8-v0": ("Empty", {"size": 8}),
    "jaxja/Empty-16x16-v0": ("Empty", {"size": 16}),
    "jaxja/Meetup-SingleTarget-6x6-v0": ("Meetup-SingleTarget", {"size": 6, "num_agents": 1}),
    "jaxja/Meetup-SingleTarget-12x12-v0": ("Meetup-SingleTarget", {"num_agents": 1}),
    "jaxja/TaskList-8x8-v0": ("TaskList", {"num_agents": 1}),
}


def to_gymnasium(space: spaces.Space) -> gymnasium.spaces.Space:
    """The Gymnasium space of a jaxja space (same bounds, shapes and dtypes)."""
    if isinstance(space, spaces.Box):
        return gymnasium.spaces.Box(space.low.astype(space.dtype), space.high.astype(space.dtype),
                                    space.shape, space.dtype)
    if isinstance(space, spaces.Discrete):
        if space.shape == ():
            return gymnasium.spaces.Discrete(space.n)
        return gymnasium.spaces.MultiDiscrete(np.full(space.shape, space.n), dtype=space.dtype)
    if isinstance(space, spaces.Dict):
        return gymnasium.spaces.Dict({k: to_gymnasium(s) for k, s in space.spaces.items()})
    raise TypeError(f"no Gymnasium space for {space!r}")


class GymnasiumEnv(gymnasium.Env):
    """A one-agent jaxja environment as a `gymnasium.Env` (Dict observations, Discrete(7))."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, name: str = "Empty", render_mode: str | None = None, tile: int = 32,
                 env: Any = None, **overrides: Any):
        name_given = env is None
        env = registry.make(name, **overrides) if env is None else env
        if env.num_agents != 1:
            raise ValueError(
                f"gymnasium_env({name!r}) has num_agents={env.num_agents}: Gymnasium's API is "
                "for one agent; pass num_agents=1 (e.g. gymnasium_env('Meetup-SingleTarget', "
                "num_agents=1)) or use jaxja_envs.pettingzoo_env for several agents")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}: allowed None or 'rgb_array'")
        self.env, self.name, self.render_mode, self.tile = env, name, render_mode, tile
        self.observation_space = to_gymnasium(env.observation_space().agent_space())
        self.action_space = gymnasium.spaces.Discrete(env.num_actions)
        self._reset, self._step = _host.compiled(env)
        self._key = self._state = None
        if self.spec is None and name_given:  # gymnasium.make sets its own
            self.spec = gymnasium.envs.registration.EnvSpec(
                id=f"jaxja/{name}", entry_point=f"{__name__}:GymnasiumEnv",
                kwargs={"name": name, "tile": tile, **overrides})

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._key, obs, self._state = self._reset(_host.new_key(self.np_random))
        return _host.agent_obs(_host.to_numpy(obs), 0), {}

    def step(self, action: Any):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        actions = np.full((1,), int(action), np.int32)
        self._key, obs, self._state, reward, _, info = self._step(self._key, self._state,
                                                                  actions)
        obs, reward, info = _host.to_numpy((obs, reward, info))
        return (_host.agent_obs(obs, 0), float(reward[0]), bool(info["terminated"]),
                bool(info["truncated"]), {"events": _host.events(info)})

    def render(self):
        return _host.render(self.render_mode, self.env, self._state, self.tile)


def register_ids() -> None:
    """Register GYMNASIUM_IDS with gymnasium (skipping ids already there)."""
    for env_id, (name, settings) in GYMNASIUM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=f"{__name__}:GymnasiumEnv",
                               kwargs={"name": name, **settings})


# Importing this module registers the ids (as `gymnasium.make("MODULE:ID")` expects); `import
# jaxja_envs` alone registers nothing.
register_ids()
