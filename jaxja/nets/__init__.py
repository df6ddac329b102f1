"""Networks: the paper's attention agent, the conv-LSTM baseline and their building blocks."""

from jaxja.nets.agents import (
    AttentionActorCritic,
    ConvLSTMActorCritic,
    mean_attention,
    scalar_inputs,
)
from jaxja.nets.config import NetConfig
from jaxja.nets.conv import CONV_IMPLS, Conv3x3, conv3x3_same, patches3x3
from jaxja.nets.spatial_basis import spatial_basis

__all__ = [
    "CONV_IMPLS",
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
