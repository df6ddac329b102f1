"""A run's learner and its two jitted programs (init and chunk, vmapped over seeds), kept per
process: a second `Run` of the same settings (a resume, a notebook cell run again, a run read
back for evaluation) reuses them instead of tracing, lowering and compiling again (about 5 s
for the `tiny` preset, more for the larger ones).

The cache is keyed on the learner's builder, the sharding and the config's program settings
(`program_config`): runs that differ only in traced settings (ja and attention, another
learning rate) or in their length share one learner's programs, each run seeing its own config
as `learner.config`. Learners with experts (their parameters live in the program) share
programs only with runs of the same experts, to the bit (the novices of one expert, ja and
attention, and those runs read back). Code that changes
what a name builds in the same process (an env registered again under its old name) calls
`clear()` first.
"""

from __future__ import annotations

import functools
import hashlib
from typing import Any, NamedTuple

import jax
import numpy as np

from jaxja.algos.hparams import get_setting, hparams, traced_settings
from jaxja.algos.methods import make_learner
from jaxja.config import TrainConfig
from jaxja.config.compiler import jit

CACHED = 4  # programs kept per process: each holds its compiled executables


class Programs(NamedTuple):
    learner: Any  # jaxja.algos.learner.Learner
    init: Any  # jit(vmap(learner.init)): seed keys -> state
    chunk: Any  # jit(vmap(learner.chunk)): (state, hparams) -> (state, metrics)


def programs(config: TrainConfig, sharding: Any, experts: Any = None) -> Programs:
    """The learner of `config` and its programs, with every leaf's seed axis on `sharding`."""
    keyed = None if experts is None else _SameExperts(experts)
    found = _cached(make_learner, program_config(config), sharding, keyed)
    return found._replace(learner=_as_own(found.learner, config))


class _SameExperts:
    """Experts as a cache key: equal when their frozen agents and parameters are equal to the
    bit (where they came from is only for error messages, and does not enter the program)."""

    def __init__(self, experts: Any) -> None:
        self.experts = experts
        digest = hashlib.sha256(np.asarray(experts.frozen).tobytes())
        for leaf in jax.tree.leaves(experts.params):
            leaf = np.asarray(leaf)
            digest.update(f"{leaf.dtype}{leaf.shape}".encode())
            digest.update(leaf.tobytes())
        self.key = (str(jax.tree.structure(experts.params)), digest.hexdigest())

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _SameExperts) and self.key == other.key


def _as_own(learner: Any, config: TrainConfig) -> Any:
    """The shared learner with `config`'s own settings: its config, and its traced settings
    where a caller of `update` or `chunk` passes none (the key's are defaults)."""
    def own(fn: Any) -> Any:
        return lambda state, hp=None: fn(state, hparams(config) if hp is None else hp)
    return learner._replace(config=config, update=own(learner.update), chunk=own(learner.chunk))


def program_config(config: TrainConfig) -> TrainConfig:
    """One config for every config that compiles the same programs: the traced settings at
    their defaults (the chunk reads them from its inputs, `jaxja.algos.hparams`), ja as
    attention (attention is ja with beta_max 0; ja's bonus gradient is a program of its own),
    and one chunk's steps (no program reads total_steps)."""
    method = ("attention" if config.method == "ja" and not config.bonus_grad_coef
              else config.method)
    defaults = TrainConfig()
    traced = {name: get_setting(defaults, name) for name in traced_settings(method)}
    return config.replace(method=method, total_steps=config.steps_per_chunk,
                          eval_every=config.steps_per_chunk, **traced)


def clear() -> None:
    """Forget the kept programs (their executables are freed with the last run using them)."""
    _cached.cache_clear()


def _build(build: Any, config: TrainConfig, sharding: Any, experts: Any = None) -> Programs:
    learner = build(config, sharding.mesh, experts)
    return Programs(learner,
                    jit(jax.vmap(learner.init), out_shardings=sharding),
                    jit(jax.vmap(learner.chunk), in_shardings=sharding,
                            out_shardings=sharding))


@functools.lru_cache(maxsize=CACHED)
def _cached(build: Any, config: TrainConfig, sharding: Any,
            experts: _SameExperts | None = None) -> Programs:
    return _build(build, config, sharding, experts and experts.experts)
