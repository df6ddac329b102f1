"""ColorGather: collect coins (balls) of the colour the team collects most.

Coins are picked up (action pickup). The team counts collected coins per colour over the
episode; a collector gets +1 when its coin's colour is (tied for) the most collected after the
count, else 0. A collected coin reappears at once at a random free cell. Colours are drawn each
episode from the five non-red colours. Collections of one step are scored in agent-index order.
"""

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxja_envs import cells, rng, rules
from jaxja_envs import constants as C
from jaxja_envs.engine import MultiGridEnv, check_range

_PALETTE = 5  # green, blue, purple, yellow, grey


class GatherState(NamedTuple):
    collected: jax.Array  # int32[6]: coins collected this episode, by colour code


@dataclasses.dataclass(frozen=True)
class ColorGather(MultiGridEnv):
    """`num_colors_range=(2, 4)` draws the number of colours each episode (RandomColors);
    `coins_per_color_range=(1, 4)` draws each colour's coin count (RandomCoins);
    `random_colors=True` gives each coin a random colour among the drawn ones (the original's
    RandomCounts class)."""

    size: int = 12
    num_agents: int = 3
    max_steps: int = 250
    num_coins: int = 9
    num_colors: int = 3
    num_clutter: int = 0
    exits: bool = False
    random_colors: bool = False
    num_colors_range: tuple[int, int] | None = None
    coins_per_color_range: tuple[int, int] | None = None

    event_names = ("coins_collected", "coins_rewarded")

    def __post_init__(self) -> None:
        for name in ("num_colors_range", "coins_per_color_range"):
            if isinstance(getattr(self, name), list):  # hashable: settings are static
                object.__setattr__(self, name, tuple(getattr(self, name)))
        super().__post_init__()

    def validate(self) -> None:
        check_range("num_colors", self.num_colors, 1, _PALETTE)
        check_range("num_coins", self.num_coins, 1)
        check_range("num_clutter", self.num_clutter, 0)
        for name in ("num_colors_range", "coins_per_color_range"):
            r = getattr(self, name)
            if r is None:
                continue
            if (not isinstance(r, tuple) or len(r) != 2
                    or not all(isinstance(v, int) and not isinstance(v, bool) for v in r)):
                raise TypeError(f"{name} must be None or a (low, high) pair of ints, got {r!r}")
            if r[0] < 1 or r[0] > r[1]:
                raise ValueError(f"{name}={r!r}: expected (low, high) with 1 <= low <= high")
        if self.num_colors_range is not None:
            check_range("num_colors_range[1]", self.num_colors_range[1], 1, _PALETTE)
        super().validate()

    @property
    def max_colors(self) -> int:
        return self.num_colors if self.num_colors_range is None else self.num_colors_range[1]

    @property
    def max_coins(self) -> int:
        if self.coins_per_color_range is not None:
            return self.max_colors * self.coins_per_color_range[1]
        return self.num_coins

    def object_counts(self) -> dict[str, int]:
        return {"num_coins": self.max_coins, "num_clutter": self.num_clutter}

    def _layout(self, seed):
        colors = 1 + rng.permutation(seed, rng.PALETTE, _PALETTE)[: self.max_colors]
        if self.num_colors_range is None:
            n_colors = jnp.int32(self.num_colors)
        else:
            lo, hi = self.num_colors_range
            n_colors = lo + rng.randint(seed, rng.COLOR_COUNT, (), hi - lo + 1)
        slot = jnp.arange(self.max_coins)
        active = jnp.ones((self.max_coins,), bool)
        if self.coins_per_color_range is not None:
            lo, hi = self.coins_per_color_range
            per_color = lo + rng.randint(seed, rng.COINS_PER_COLOR, (self.max_colors,),
                                         hi - lo + 1)
            which = slot // hi
            active = (which < n_colors) & (slot % hi < per_color[which])
        elif self.random_colors:
            noise = rng.noise(seed, rng.COIN_COLORS, (self.max_coins,))
            which = noise % n_colors.astype(jnp.uint32)
        else:
            which = slot % n_colors
        coin_color = colors[which.astype(jnp.int32)]
        coins = jnp.stack([jnp.full_like(coin_color, C.BALL), coin_color,
                           jnp.zeros_like(coin_color)], -1)
        objects = jnp.concatenate([coins.astype(jnp.uint8),
                                   jnp.asarray(np.tile(C.CLUTTER_CELL, (self.num_clutter, 1)))])
        active = jnp.concatenate([active, jnp.ones((self.num_clutter,), bool)])
        return self.place(seed, objects, active)

    def _init_env(self, seed, state):
        return GatherState(collected=jnp.zeros((C.NUM_COLORS,), jnp.int32))

    def _end_step(self, seed, state, reward, counts):
        def collect(carry, i):
            st, rew, cnt = carry
            obj = cells.read(st.carrying, i)
            got = obj[0] != C.UNSEEN
            color = obj[1].astype(jnp.int32)
            collected = st.env.collected + cells.onehot(color, C.NUM_COLORS) * got
            paid = got & (cells.read(collected, color) == collected.max())
            st = self.put_at_free_cell(seed, rng.OBJECT_RESPAWN + i, st, obj, got, occupied)
            st = st._replace(carrying=cells.write(st.carrying, i, jnp.zeros(3, jnp.uint8)),
                             env=GatherState(collected))
            rew = rew + cells.onehot(i, self.num_agents) * paid
            cnt = rules.add_counts(cnt, coins_collected=got, coins_rewarded=paid)
            return (st, rew, cnt), None

        occupied = self.occupancy(state.agent_pos)  # agents do not move during collection
        (state, reward, counts), _ = jax.lax.scan(
            collect, (state, reward, counts), jnp.arange(self.num_agents))
        return state, reward, jnp.bool_(False), counts
