"""``core.grid.cells_outline`` against a brute-force oracle: a unit side belongs to the outline
exactly when one of the two unit squares it separates is in the set (the grid's outside
counting as not in it)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopsearch_agent.core.grid import cells_outline


def oracle(cells, shape):
    """Every unit side of the grid, tested one by one: {((x0, y0), (x1, y1))}."""
    h, w = shape
    inside = set(int(q) for q in cells)

    def inn(i, j):
        return 0 <= i < h and 0 <= j < w and i * w + j in inside

    out = set()
    for i in range(h + 1):  # horizontal sides y = i, between rows i - 1 and i
        for j in range(w):
            if inn(i - 1, j) != inn(i, j):
                out.add(((float(j), float(i)), (float(j + 1), float(i))))
    for i in range(h):  # vertical sides x = j, between columns j - 1 and j
        for j in range(w + 1):
            if inn(i, j - 1) != inn(i, j):
                out.add(((float(j), float(i)), (float(j), float(i + 1))))
    return out


@st.composite
def cell_sets(draw):
    h = draw(st.integers(1, 7))
    w = draw(st.integers(1, 7))
    cells = draw(st.lists(st.integers(0, h * w - 1), max_size=2 * h * w))
    return (h, w), np.array(cells, dtype=np.int64)


@settings(max_examples=300, deadline=None)
@given(cell_sets())
def test_the_outline_is_every_side_between_inside_and_outside_once(case):
    shape, cells = case
    got = cells_outline(cells, shape)
    assert got.shape[1:] == (2, 2) and got.dtype == np.float64
    segments = [tuple(map(tuple, s)) for s in got.tolist()]
    assert len(segments) == len(set(segments))  # no side twice
    assert set(segments) == oracle(cells, shape)


def test_one_cell_is_its_square_and_a_full_grid_is_the_border():
    got = {tuple(map(tuple, s)) for s in cells_outline([7], (3, 4)).tolist()}  # (i, j) = (1, 3)
    assert got == {
        ((3.0, 1.0), (4.0, 1.0)),
        ((3.0, 2.0), (4.0, 2.0)),
        ((3.0, 1.0), (3.0, 2.0)),
        ((4.0, 1.0), (4.0, 2.0)),
    }
    assert len(cells_outline(np.arange(12), (3, 4))) == 2 * (3 + 4)
    assert cells_outline([], (3, 4)).shape == (0, 2, 2)


@pytest.mark.parametrize(
    'cells, match',
    [([12], r'cells must lie in the grid, flat indices in \[0, 11\]'), ([[1]], '1-D array')],
)
def test_bad_cells_are_refused_by_name(cells, match):
    with pytest.raises(ValueError, match=match):
        cells_outline(cells, (3, 4))
