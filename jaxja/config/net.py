"""Network hyper-parameters (paper, appendix A defaults), validated before anything compiles."""

from __future__ import annotations

import dataclasses

from jaxja.config.flags import check_fields, setting

# The allowed values, here so that the settings need nothing above them (jaxja/agents reads them).
IMAGE_ENCODINGS = ("raw", "onehot")
POSITION_SCALES = ("ten", "grid")
# Options of earlier versions, removed, with the value an older run directory may hold.
REMOVED = {"conv_impl": "patches"}  # "conv" was a reference 20-30x slower in scans


@dataclasses.dataclass(frozen=True)
class NetConfig:
    conv_filters: int = setting(64, "filters of the 3x3 conv", bound="int>=1")
    num_heads: int = setting(4, "attention heads", bound="int>=1")
    head_dim: int = setting(16, "size of each head's keys, values and query", bound="int>=1")
    basis_depth: int = setting(8, "channels of the spatial basis (a multiple of 4)", bound="4k>=4")
    scalar_fc: int = setting(5, "width of the layer on position, direction and extra inputs",
                             bound="int>=1")
    lstm_size: int = setting(64, "LSTM units (policy and value net each)", bound="int>=1")
    fc_sizes: tuple[int, ...] = setting((64, 64), "FC layers after the LSTM, e.g. 64,64",
                                        bound="ints>=1")
    num_actions: int = setting(7, "actions of the policy", bound="int>=2")
    # True: fully unrolled (benchmarks count FLOPs so)
    scan_unroll: int | bool = setting(1, "unroll of the recurrent time scan")
    # Input options (jaxja/agents/inputs.py); the defaults are the paper's / original's inputs.
    image_encoding: str = setting("raw", "image input: raw codes / 10 (the original) or one-hot "
                                  "type, colour and state channels", IMAGE_ENCODINGS)
    own_cell_channel: bool = setting(False, "add a channel that is 1 on the agent's own cell",
                                     bound="bool")
    relative_coords: bool = setting(False, "add each cell's (ahead, right) offset from the "
                                    "agent, / grid size", bound="bool")
    position_scale: str = setting("ten", "scalar position / 10 (ten, the original) or / (grid "
                                  "size - 1)", POSITION_SCALES)
    front_cell: bool = setting(False, "add the cell in front of the agent, in the image's "
                               "encoding, to the scalar inputs", bound="bool")
    shared_keys: bool = setting(False, "keys and values from the grid alone (no channel of "
                                "the agent's own), the agent's scalar inputs joining its "
                                "query: every agent attends over the same keys", bound="bool")

    @property
    def attention_dim(self) -> int:
        return self.num_heads * self.head_dim

    def validate(self) -> NetConfig:
        """Raise ValueError naming the first bad field and its allowed range; return self."""
        check_fields(self, "NetConfig.")
        if self.shared_keys and (self.own_cell_channel or self.relative_coords):
            raise ValueError("NetConfig.shared_keys keeps the agent's own channels out of the "
                             "keys: set own_cell_channel and relative_coords to False with it")
        return self
