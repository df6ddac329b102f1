"""Settings, at the bottom of jaxja: `TrainConfig`, `NetConfig`, the presets and the field helper
that command-line flags are generated from. Nothing here imports the rest of jaxja."""

from jaxja.config.net import NetConfig
from jaxja.config.presets import (
    PRESET_ENVS,
    PRESETS,
    SEEING_SMALL_NET,
    SMALL_NET,
    TASK_SMALL_NET,
    describe,
    preset,
    preset_settings,
)
from jaxja.config.train import (
    AGGREGATIONS,
    DIVERGENCES,
    METHODS,
    TrainConfig,
)

__all__ = ["AGGREGATIONS", "DIVERGENCES", "METHODS", "PRESETS", "PRESET_ENVS", "NetConfig",
           "SEEING_SMALL_NET", "SMALL_NET", "TASK_SMALL_NET", "TrainConfig", "describe",
           "preset", "preset_settings"]
