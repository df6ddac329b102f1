"""Network hyper-parameters (paper, appendix A defaults), validated before anything compiles."""

from __future__ import annotations

import dataclasses

from jaxja.nets.conv import CONV_IMPLS
from jaxja.nets.inputs import IMAGE_ENCODINGS, POSITION_SCALES


@dataclasses.dataclass(frozen=True)
class NetConfig:
    conv_filters: int = 64
    num_heads: int = 4
    head_dim: int = 16
    basis_depth: int = 8
    scalar_fc: int = 5
    lstm_size: int = 64
    fc_sizes: tuple[int, ...] = (64, 64)
    num_actions: int = 7
    conv_impl: str = "patches"
    scan_unroll: int | bool = 1  # the time scan's unroll (True: fully; benchmarks count FLOPs so)
    # Input options (jaxja/nets/inputs.py); the defaults are the paper's / original's inputs.
    image_encoding: str = "raw"  # "raw": codes / 10; "onehot": one-hot type, colour, state
    own_cell_channel: bool = False  # a channel that is 1 on the agent's own cell
    relative_coords: bool = False  # (ahead, right) offset of each cell from the agent / size
    position_scale: str = "ten"  # scalar position / 10 ("ten") or / (grid size - 1) ("grid")

    @property
    def attention_dim(self) -> int:
        return self.num_heads * self.head_dim

    def validate(self) -> NetConfig:
        """Raise ValueError naming the first bad field and its allowed range; return self."""
        for name in ("conv_filters", "num_heads", "head_dim", "scalar_fc", "lstm_size"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"NetConfig.{name} must be an integer >= 1, got {value!r}")
        d = self.basis_depth
        if not isinstance(d, int) or isinstance(d, bool) or d < 4 or d % 4 != 0:
            raise ValueError(f"NetConfig.basis_depth must be a multiple of 4 and >= 4, got {d!r}")
        n = self.num_actions
        if not isinstance(n, int) or isinstance(n, bool) or n < 2:
            raise ValueError(f"NetConfig.num_actions must be an integer >= 2, got {n!r}")
        sizes = self.fc_sizes
        if not isinstance(sizes, tuple) or not all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 1 for s in sizes
        ):
            raise ValueError(
                f"NetConfig.fc_sizes must be a tuple of integers >= 1 (may be empty), got {sizes!r}"
            )
        if self.conv_impl not in CONV_IMPLS:
            raise ValueError(
                f"NetConfig.conv_impl must be one of {CONV_IMPLS}, got {self.conv_impl!r}"
            )
        if self.image_encoding not in IMAGE_ENCODINGS:
            raise ValueError(f"NetConfig.image_encoding must be one of {IMAGE_ENCODINGS}, "
                             f"got {self.image_encoding!r}")
        if self.position_scale not in POSITION_SCALES:
            raise ValueError(f"NetConfig.position_scale must be one of {POSITION_SCALES}, "
                             f"got {self.position_scale!r}")
        for name in ("own_cell_channel", "relative_coords"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"NetConfig.{name} must be True or False, "
                                 f"got {getattr(self, name)!r}")
        return self
