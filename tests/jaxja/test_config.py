"""Training configurations: presets, (de)serialisation and clear errors before compiling."""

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
