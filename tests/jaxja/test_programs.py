"""The per-process program cache: a second run of the same program settings reuses the
first's learner and compiled programs, and trains what it trained; settings that shape the
program, another builder (a test's patched learner) and learners with other experts get
programs of their own."""

import csv
import re
from typing import Any, NamedTuple

import jax
import numpy as np
import pytest

import jaxja.run.programs as programs_mod
from jaxja.algos.hparams import hparams
from jaxja.config import preset
from jaxja.run.devices import seed_sharding
from jaxja.run.programs import program_config
from jaxja.run.runner import Run


def rows(path):
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k != "steps_per_s"} for r in csv.DictReader(f)]


def test_a_second_run_of_the_same_settings_reuses_the_programs_and_trains_the_same(tmp_path):
    cfg = preset("tiny", env="Meetup", method="ja", total_steps=256)
    first = Run(cfg, tmp_path / "a", num_seeds=2, progress=False)
    first.train()
    again = Run(cfg, tmp_path / "b", num_seeds=2, progress=False)
    assert again._chunk is first._chunk and again.learner.agents is first.learner.agents
    again.train()
    assert rows(tmp_path / "a" / "metrics.csv") == rows(tmp_path / "b" / "metrics.csv")
    other = Run(preset("tiny", env="Meetup", method="ja", total_steps=256, num_envs=4),
                tmp_path / "c", num_seeds=2, progress=False)
    assert other._chunk is not first._chunk


def test_runs_of_other_traced_settings_and_lengths_share_programs_and_keep_their_config(
        tmp_path):
    cfg = preset("tiny", env="Meetup", method="ja", total_steps=256)
    first = Run(cfg, tmp_path / "a", num_seeds=2, progress=False)
    other = cfg.replace(method="attention", lr=3e-3, total_steps=512, eval_every=130)
    again = Run(other, tmp_path / "b", num_seeds=2, progress=False)
    assert again._chunk is first._chunk and again._init is first._init
    assert again.learner.config == other and first.learner.config == cfg
    assert again.hparams["beta_max"].tolist() == [0.0, 0.0]  # attention: no bonus
    assert again.hparams["lr"].tolist() == pytest.approx([3e-3] * 2)
    assert again.config.num_chunks == 4


def test_what_the_key_leaves_out_does_not_change_the_compiled_programs():
    """The rule the cache relies on, checked on the programs themselves: a config and its
    `program_config` lower to the same text (the traced settings enter as inputs)."""
    cfg = preset("tiny", env="Meetup", method="ja", total_steps=512, lr=3e-3,
                 gamma=0.9, beta_max=0.5, eval_every=130)
    key = program_config(cfg)
    assert (key.method, key.lr, key.total_steps, key.eval_every) == ("attention", 1e-4, 128,
                                                                      128)
    assert program_config(cfg.replace(bonus_grad_coef=0.1)).method == "ja"
    one_agent = preset("tiny", env="TaskList", method="attention", env_overrides={
        "num_agents": 1})
    assert program_config(one_agent).method == "attention"  # ja needs two agents
    sharding = seed_sharding(1)

    def texts(config):
        found = programs_mod._build(programs_mod.make_learner, config, sharding)
        keys = jax.random.split(jax.random.PRNGKey(0), 1)
        state = jax.eval_shape(found.init, keys)
        return [re.sub(r"module @\S+", "", lowered.as_text()) for lowered in
                (found.init.lower(keys), found.chunk.lower(state, hparams(cfg, 1)))]

    assert texts(cfg) == texts(key)
    assert program_config(cfg.replace(num_envs=4)) != key  # what shapes the program stays


class FakeLearner(NamedTuple):
    config: Any
    init: Any
    chunk: Any
    update: Any = None


def test_a_shared_learner_called_without_settings_uses_its_own_configs(monkeypatch):
    def builder(config, mesh=None, experts=None):
        return FakeLearner(config, lambda key: key, lambda s, hp=None: hp,
                           lambda s, hp=None: hp)

    monkeypatch.setattr(programs_mod, "make_learner", builder)
    programs_mod.clear()
    ja = preset("tiny", env="Meetup", method="ja", lr=3e-3, beta_max=0.5)
    sharing = programs_mod.programs(ja, seed_sharding(1)).learner
    assert sharing.chunk(None)["beta_max"] == np.float32(0.5)  # not the key's attention beta
    assert sharing.update(None)["lr"] == np.float32(3e-3)
    assert sharing.chunk(None, {"lr": 1.0}) == {"lr": 1.0}  # given settings pass through
    programs_mod.clear()


def test_experts_share_programs_only_with_the_same_experts_and_builders_never(monkeypatch):
    built = []

    def builder(config, mesh=None, experts=None):
        built.append(experts)
        return FakeLearner(config, lambda key: key, lambda s, hp=None: (s, {}),
                           lambda s, hp=None: (s, {}))

    monkeypatch.setattr(programs_mod, "make_learner", builder)
    cfg, sharding = preset("tiny"), seed_sharding(1)
    first, again = (programs_mod.programs(cfg, sharding) for _ in range(2))
    assert again.chunk is first.chunk and again.learner.config == first.learner.config
    assert built == [None]  # the real builder's programs are not handed to another one
    from jaxja.algos.experts import Experts

    def experts(value, source="a"):
        return Experts(np.array([True, False]), {"w": np.full((2, 3), value, np.float32)}, source)

    a, b = (programs_mod.programs(cfg, sharding, experts(1.0, source)) for source in "ab")
    assert b.chunk is a.chunk and len(built) == 2  # equal to the bit: one program
    c = programs_mod.programs(cfg, sharding, experts(np.nextafter(np.float32(1), 2)))
    d = programs_mod.programs(cfg, sharding, experts(1.0)._replace(frozen=np.array([0, 1],
                                                                                   bool)))
    assert len({id(x.chunk) for x in (a, c, d)}) == 3 and len(built) == 4
    assert built[1].params["w"][0, 0] == 1.0 and built[1].source == "a"
    programs_mod.clear()
