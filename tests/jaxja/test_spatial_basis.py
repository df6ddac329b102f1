import math

import numpy as np
import pytest

from jaxja.agents.spatial_basis import spatial_basis


def _reference(height: int, width: int, depth: int) -> np.ndarray:
    """The appendix equations, one cell and one channel at a time (i read from 0)."""
    out = np.zeros((height, width, depth), np.float64)
    half = depth // 2
    for y in range(height):
        for x in range(width):
            for i in range(depth // 4):
                f = 100.0 ** (4 * i / depth)
                out[y, x, 2 * i] = math.sin(x / f)
                out[y, x, 2 * i + 1] = math.cos(x / f)
                out[y, x, 2 * i + half] = math.sin(y / f)
                out[y, x, 2 * i + half + 1] = math.cos(y / f)
    return out


@pytest.mark.parametrize("height,width,depth", [(6, 6, 8), (5, 9, 8), (12, 7, 16), (3, 4, 4)])
def test_matches_equations(height: int, width: int, depth: int) -> None:
    basis = spatial_basis(height, width, depth)
    assert basis.shape == (height, width, depth)
    assert basis.dtype == np.float32
    np.testing.assert_allclose(basis, _reference(height, width, depth), atol=1e-6)


def test_x_is_column_and_y_is_row() -> None:
    basis = spatial_basis(4, 7, 8)
    # x channels vary along columns only, y channels along rows only
    np.testing.assert_array_equal(basis[0, :, :4], basis[3, :, :4])
    np.testing.assert_array_equal(basis[:, 0, 4:], basis[:, 6, 4:])
    assert not np.allclose(basis[0, 0, :4], basis[0, 1, :4])
    assert not np.allclose(basis[0, 0, 4:], basis[1, 0, 4:])
    # i = 0 is the highest frequency, 1 / 100^0: sin(x) itself
    np.testing.assert_allclose(basis[0, :, 0], np.sin(np.arange(7)), atol=1e-6)


def test_default_depth_is_8() -> None:
    assert spatial_basis(3, 3).shape == (3, 3, 8)


@pytest.mark.parametrize("depth", [0, 2, 6, 10, -4])
def test_bad_depth_raises(depth: int) -> None:
    with pytest.raises(ValueError, match="multiple of 4"):
        spatial_basis(4, 4, depth)
