"""The per-process program cache: a second run of the same settings reuses the first's
learner and compiled programs, and trains what it trained; other settings, another builder
(a test's patched learner) and learners with experts get programs of their own."""

import csv
from types import SimpleNamespace

import jaxja.run.programs as programs_mod
from jaxja.config import preset
from jaxja.run.devices import seed_sharding
from jaxja.run.runner import Run


def rows(path):
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k != "steps_per_s"} for r in csv.DictReader(f)]


def test_a_second_run_of_the_same_settings_reuses_the_programs_and_trains_the_same(tmp_path):
    cfg = preset("tiny", env="Meetup", method="ja", total_steps=256)
    first = Run(cfg, tmp_path / "a", num_seeds=2, progress=False)
    first.train()
    again = Run(cfg, tmp_path / "b", num_seeds=2, progress=False)
    assert again._chunk is first._chunk and again.learner is first.learner
    again.train()
    assert rows(tmp_path / "a" / "metrics.csv") == rows(tmp_path / "b" / "metrics.csv")
    other = Run(preset("tiny", env="Meetup", method="attention", total_steps=256),
                tmp_path / "c", num_seeds=2, progress=False)
    assert other._chunk is not first._chunk


def test_experts_and_another_builder_get_programs_of_their_own(monkeypatch):
    built = []

    def builder(config, mesh=None, experts=None):
        built.append(experts)
        return SimpleNamespace(init=lambda key: key, chunk=lambda s, hp=None: (s, {}))

    monkeypatch.setattr(programs_mod, "make_learner", builder)
    cfg, sharding = preset("tiny"), seed_sharding(1)
    assert programs_mod.programs(cfg, sharding) is programs_mod.programs(cfg, sharding)
    assert built == [None]  # the real builder's programs are not handed to another one
    experts = object()
    a, b = (programs_mod.programs(cfg, sharding, experts) for _ in range(2))
    assert a is not b and built == [None, experts, experts]
