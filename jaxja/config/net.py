"""Network hyper-parameters (paper, appendix A defaults), validated before anything compiles."""

from __future__ import annotations

import dataclasses

from jaxja.config.flags import setting

# The allowed values, here so that the settings need nothing above them (jaxja/agents reads them).
CONV_IMPLS: tuple[str, ...] = ("patches", "conv")
IMAGE_ENCODINGS = ("raw", "onehot")
POSITION_SCALES = ("ten", "grid")


@dataclasses.dataclass(frozen=True)
class NetConfig:
    conv_filters: int = setting(64, "filters of the 3x3 conv")
    num_heads: int = setting(4, "attention heads")
    head_dim: int = setting(16, "size of each head's keys, values and query")
    basis_depth: int = setting(8, "channels of the spatial basis (a multiple of 4)")
    scalar_fc: int = setting(5, "width of the layer on position, direction and extra inputs")
    lstm_size: int = setting(64, "LSTM units (policy and value net each)")
    fc_sizes: tuple[int, ...] = setting((64, 64), "FC layers after the LSTM, e.g. 64,64")
    num_actions: int = setting(7, "actions of the policy")
    conv_impl: str = setting("patches", "conv formulation (patches: fast inside scans on CPU)",
                             CONV_IMPLS)
    # True: fully unrolled (benchmarks count FLOPs so)
    scan_unroll: int | bool = setting(1, "unroll of the recurrent time scan")
    # Input options (jaxja/agents/inputs.py); the defaults are the paper's / original's inputs.
    image_encoding: str = setting("raw", "image input: raw codes / 10 (the original) or one-hot "
                                  "type, colour and state channels", IMAGE_ENCODINGS)
    own_cell_channel: bool = setting(False, "add a channel that is 1 on the agent's own cell")
    relative_coords: bool = setting(False, "add each cell's (ahead, right) offset from the "
                                    "agent, / grid size")
    position_scale: str = setting("ten", "scalar position / 10 (ten, the original) or / (grid "
                                  "size - 1)", POSITION_SCALES)
    front_cell: bool = setting(False, "add the cell in front of the agent, in the image's "
                               "encoding, to the scalar inputs")
    shared_keys: bool = setting(False, "keys and values from the grid alone (no channel of "
                                "the agent's own), the agent's scalar inputs joining its "
                                "query: every agent attends over the same keys")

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
        for name in ("own_cell_channel", "relative_coords", "front_cell", "shared_keys"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"NetConfig.{name} must be True or False, "
                                 f"got {getattr(self, name)!r}")
        if self.shared_keys and (self.own_cell_channel or self.relative_coords):
            raise ValueError("NetConfig.shared_keys keeps the agent's own channels out of the "
                             "keys: set own_cell_channel and relative_coords to False with it")
        return self
