"""Training configurations: presets, (de)serialisation and clear errors before compiling."""

import re

import pytest

from jaxja.config import PRESETS, TrainConfig, preset


def test_presets_validate_and_round_trip_through_json():
    import json

    for name in PRESETS:
        cfg = preset(name)
        cfg.validate()
        again = TrainConfig.from_dict(json.loads(cfg.to_json()))
        assert again == cfg


@pytest.mark.parametrize("change, message", [
    (dict(method="ppo"), "method='ppo'"),
    (dict(divergence="l2"), "divergence='l2'"),
    (dict(aggregation="sum"), "aggregation='sum'"),
    (dict(num_envs=6, num_minibatches=4), "not divisible"),
    (dict(total_steps=0), "total_steps=0"),
    (dict(num_envs=-3), "num_envs=-3"),
    (dict(lr=0.0), "lr=0.0"),
    (dict(gamma=1.5), "gamma=1.5"),
    (dict(eval_every=10), "shorter than one update"),
    (dict(env="Meetpu"), "Did you mean"),
    (dict(env_overrides=(("size", 2),)), "size=2"),
])
def test_bad_settings_fail_with_the_setting_named(change, message):
    with pytest.raises((ValueError, TypeError), match=message.replace("(", r"\(")):
        TrainConfig().replace(**change).validate()


def test_ja_needs_two_agents():
    with pytest.raises(ValueError, match="at least 2 agents"):
        TrainConfig(env="Empty", method="ja").validate()


def test_unknown_preset():
    with pytest.raises(ValueError, match="unknown preset"):
        preset("huge")


def test_a_variant_trains_with_its_base_envs_preset_settings():
    base = preset("small", env="StagHunt", method="ja")
    for variant in ("StagHunt-AllStags", "StagHunt-Cluttered"):
        cfg = preset("small", env=variant, method="ja").validate()
        assert cfg.replace(env="StagHunt") == base
    # an env with settings of its own keeps them
    assert preset("small", env="TaskList-Experts").total_steps == 1_966_080
    assert not preset("small", env="MultiGrid-StagHunt-v0").net.front_cell  # no base env


@pytest.mark.parametrize("field, bad, what", [
    ("num_envs", 0, "an integer >= 1"), ("num_envs", 2.5, "an integer >= 1"),
    ("lr", 0.0, "> 0"), ("gamma", 1.5, r"in \[0, 1\]"), ("beta_max", -1.0, ">= 0"),
    ("lr", "fast", "> 0"), ("method", "sac", "allowed ippo, attention, ja, maddpg")])
def test_a_setting_outside_its_declared_bound_is_named(field, bad, what):
    """Each bound is declared with its setting and checked by one function; the error names
    the setting, its value and what is allowed, for the run, the network and MADDPG alike."""
    from jaxja.config import TrainConfig

    message = rf"^{field}={re.escape(repr(bad))}: (must be )?{what}$"
    with pytest.raises(ValueError, match=message):
        TrainConfig(**{field: bad}).validate()


@pytest.mark.parametrize("field, bad, what", [
    ("basis_depth", 6, "a multiple of 4 and >= 4"), ("num_actions", 1, "an integer >= 2"),
    ("fc_sizes", (64, 0), r"a tuple of integers >= 1 \(may be empty\)"),
    ("front_cell", 1, "True or False"), ("image_encoding", "png", "allowed raw, onehot")])
def test_a_network_setting_outside_its_bound_is_named(field, bad, what):
    from jaxja.config import NetConfig

    message = rf"^NetConfig\.{field}={re.escape(repr(bad))}: (must be )?{what}$"
    with pytest.raises(ValueError, match=message):
        NetConfig(**{field: bad}).validate()


def test_every_bound_names_a_known_rule():
    from jaxja.config.flags import setting

    with pytest.raises(KeyError, match="bound 'positive'"):
        setting(1, "a setting", bound="positive")
