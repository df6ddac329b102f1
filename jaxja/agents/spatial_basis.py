"""The fixed 2-D sinusoidal spatial basis appended to the conv features (paper, appendix A).

It lets the attention output keep *where* the attended information was. Design decision: the
appendix's index i is read as 0 .. depth/4 - 1 (the paper writes 1 .. c_s/4, which would skip
the lowest frequency and overflow the channel count for the last i).
"""

from __future__ import annotations

import numpy as np


def spatial_basis(height: int, width: int, depth: int = 8) -> np.ndarray:
    """float32 [height, width, depth]; channels [0, depth/2) encode x (column), the rest y (row).

    For i in 0 .. depth/4 - 1, with f_i = 100 ** (-4 i / depth):
      channel 2i = sin(x f_i),             2i + 1 = cos(x f_i),
      channel 2i + depth/2 = sin(y f_i),   2i + depth/2 + 1 = cos(y f_i).
    """
    if depth <= 0 or depth % 4 != 0:
        raise ValueError(f"spatial basis depth must be a positive multiple of 4, got {depth}")
    if height <= 0 or width <= 0:
        raise ValueError(f"height and width must be positive, got {height}x{width}")
    freqs = 100.0 ** (-4.0 * np.arange(depth // 4) / depth)  # [depth/4]
    x = np.arange(width, dtype=np.float64)[None, :, None] * freqs  # [1, W, depth/4]
    y = np.arange(height, dtype=np.float64)[:, None, None] * freqs  # [H, 1, depth/4]
    shape = (height, width, depth // 4)
    x_enc = np.stack([np.sin(x), np.cos(x)], axis=-1)  # interleave sin, cos
    y_enc = np.stack([np.sin(y), np.cos(y)], axis=-1)
    x_enc = np.broadcast_to(x_enc, shape + (2,)).reshape(height, width, depth // 2)
    y_enc = np.broadcast_to(y_enc, shape + (2,)).reshape(height, width, depth // 2)
    return np.concatenate([x_enc, y_enc], axis=-1).astype(np.float32)
