"""PettingZoo: every jaxja environment as a `pettingzoo.ParallelEnv`.

    env = jaxja_envs.pettingzoo_env("Meetup", render_mode="rgb_array")
    obs, infos = env.reset(seed=0)                 # {"agent_0": {"image": ..., ...}, ...}
    obs, rewards, terminations, truncations, infos = env.step(
        {a: env.action_space(a).sample() for a in env.agents})
    frame = env.render()                           # uint8[H * tile, W * tile, 3]

Agents are "agent_0" ... "agent_{A-1}"; each observes its own part of jaxja's Observation (the
image is the full grid for everyone) as a dict of NumPy arrays. Episodes end for all agents at
once (terminated or timed out), and then `agents` is empty until the next `reset`. Reset and
step are compiled once per env configuration and shared by every adapter of it; a step is one
dispatch of the compiled program and one transfer of its outputs.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import pettingzoo

from jaxja_envs import registry
from jaxja_envs.adapters import _host
from jaxja_envs.adapters.gymnasium import to_gymnasium


class PettingZooEnv(pettingzoo.ParallelEnv):
    """A jaxja environment as a PettingZoo ParallelEnv (see the module's docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4, "is_parallelizable": True}

    def __init__(self, env: Any, render_mode: str | None = None, name: str | None = None,
                 tile: int = 32, compiler_options: dict[str, Any] | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}: allowed None or 'rgb_array'")
        self.env, self.render_mode, self.tile = env, render_mode, tile
        self.metadata = {**self.metadata, "name": f"jaxja/{name or type(env).__name__}"}
        self.possible_agents = [f"agent_{i}" for i in range(env.num_agents)]
        self.agents: list[str] = []
        agent_space = env.observation_space().agent_space()
        self._observation_spaces = {a: to_gymnasium(agent_space) for a in self.possible_agents}
        self._action_spaces = {a: gymnasium.spaces.Discrete(env.num_actions)
                               for a in self.possible_agents}
        self.state_space = to_gymnasium(agent_space["image"])
        self._reset, self._step = _host.compiled(
            env, tuple(sorted((compiler_options or {}).items())))
        self._rng: np.random.Generator | None = None
        self._key = self._state = self._image = None

    @classmethod
    def from_name(cls, name: str, render_mode: str | None = None, **overrides: Any):
        return cls(registry.make(name, **overrides), render_mode=render_mode, name=name)

    # ----- spaces: the same object every call (PettingZoo seeds them) -------------------------
    def observation_space(self, agent: str) -> gymnasium.spaces.Dict:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Discrete:
        return self._action_spaces[agent]

    # ----- the API -------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        self._key, obs, self._state = self._reset(_host.new_key(self._rng))
        obs = _host.to_numpy(obs)
        self._image = obs.image[0]
        self.agents = self.possible_agents[:]
        return ({a: _host.agent_obs(obs, i) for i, a in enumerate(self.agents)},
                {a: {} for a in self.agents})

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("the episode is over (or reset() was never called): call "
                               "reset() before step()")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for {', '.join(missing)}: every live agent acts")
        joint = np.array([int(actions[a]) for a in self.possible_agents], np.int32)
        if ((joint < 0) | (joint >= self.env.num_actions)).any():
            raise ValueError(f"actions must lie in 0..{self.env.num_actions - 1}; got {actions}")
        self._key, obs, self._state, reward, done, info = self._step(self._key, self._state,
                                                                     joint)
        obs, reward, done, info = _host.to_numpy((obs, reward, done, info))
        self._image = obs.image[0]
        agents = self.agents
        term, trunc, events = bool(info["terminated"]), bool(info["truncated"]), \
            _host.events(info)
        out = ({a: _host.agent_obs(obs, i) for i, a in enumerate(agents)},
               {a: float(reward[i]) for i, a in enumerate(agents)},
               {a: term for a in agents}, {a: trunc for a in agents},
               {a: {"events": dict(events)} for a in agents})
        if done:
            self.agents = []
        return out

    def render(self) -> np.ndarray | None:
        return _host.render(self.render_mode, self.env, self._state, self.tile)

    def state(self) -> np.ndarray:
        """The global state: the full grid image uint8[H, W, 3] (agents drawn in)."""
        if self._image is None:
            raise RuntimeError("call reset() before state()")
        return self._image

    def close(self) -> None:
        pass
