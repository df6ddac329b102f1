"""Networks: the paper's attention agent, the conv-LSTM baseline and their building blocks."""

from jaxja.agents.conv import Conv3x3, conv3x3_same, patches3x3
from jaxja.agents.networks import (
    AttentionActorCritic,
    ConvLSTMActorCritic,
    mean_attention,
    scalar_inputs,
)
from jaxja.agents.spatial_basis import spatial_basis
from jaxja.config.net import NetConfig

__all__ = [
    "AttentionActorCritic",
    "Conv3x3",
    "ConvLSTMActorCritic",
    "NetConfig",
    "conv3x3_same",
    "mean_attention",
    "patches3x3",
    "scalar_inputs",
    "spatial_basis",
]
