"""Chapter 3 kinematics and swept footprints against brute-force geometry."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopsearch_agent.core.search.motion import MotionModel


def model(**kw):
    args = dict(width=20, height=15, speed=3.0, n_headings=8, turn_steps=1, footprint=2)
    args.update(kw)
    return MotionModel(**args)


def cell_time_sets(m, x0, y0, x1, y1, tol=0.0):
    """Exact oracle: for each cell, the t-interval in [0, 1] during which the snapped block
    covers it.

    The block's lower-left cell is (floor(x - s/2 + 1/2), floor(y - s/2 + 1/2)); it covers
    cell (r, c) while both coordinates stay in a slab, each slab an interval in t.
    Returns {cell: (t_lo, t_hi)} for the cells whose interval meets (0, 1].
    """
    s = m.footprint
    out = {}

    def slab(p0, p1, k):
        # t where floor(p(t) - s/2 + 1/2) is in [k - s + 1, k]
        lo_v, hi_v = k - s + 1 + s / 2 - 0.5 - tol, k + 1 + s / 2 - 0.5 + tol  # p in [lo_v, hi_v)
        d = p1 - p0
        if d == 0:
            return (0.0, 1.0) if lo_v <= p0 < hi_v else None
        a, b = (lo_v - p0) / d, (hi_v - p0) / d
        return (min(a, b), max(a, b))

    for r in range(m.height):
        for c in range(m.width):
            sx, sy = slab(x0, x1, c), slab(y0, y1, r)
            if sx is None or sy is None:
                continue
            lo, hi = max(sx[0], sy[0], 0.0), min(sx[1], sy[1], 1.0)
            if hi >= lo and hi > -tol:
                out[r * m.width + c] = (lo, hi)
    return out


@pytest.mark.parametrize(
    'h,turn,expect_h', [(0, 0, 0), (0, 1, 1), (0, -1, 7), (7, 1, 0), (2, -1, 1)]
)
def test_turns_wrap_headings(h, turn, expect_h):
    m = model()
    _, _, h1 = m.step(5.0, 5.0, h, turn)
    assert int(h1) == expect_h


def test_step_moves_speed_along_new_heading():
    m = model()
    x1, y1, h1 = m.step(5.0, 5.0, 0, 1)  # turn to 45 degrees
    np.testing.assert_allclose(
        [x1, y1], [5 + 3 / np.sqrt(2), 5 + 3 / np.sqrt(2)], rtol=0, atol=1e-12
    )
    assert m.phi == pytest.approx(np.pi / 4)


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(0, 19.99),
    y=st.floats(0, 14.99),
    h=st.integers(0, 7),
    turn=st.sampled_from([-1, 0, 1]),
    s=st.integers(1, 4),
    speed=st.floats(0.3, 5.0),
)
def test_swept_cells_equal_the_exact_sweep(x, y, h, turn, s, speed):
    """Swept = cells covered for a positive time during the step, minus the start block
    (read at the end of the previous step), plus the end block.  Cells the oracle sees only
    for a vanishing time, or within 1e-9 cells of the footprint (rounding), may go either way."""
    m = model(footprint=s, speed=speed)
    x1, y1, _ = m.step(x, y, h, turn)
    x1, y1 = float(x1), float(y1)
    got = set(m.swept_cells(x, y, x1, y1).tolist())
    exact = cell_time_sets(m, x, y, x1, y1)
    start = set(m.footprint_cells(x, y).tolist())
    end = set(m.footprint_cells(x1, y1).tolist())
    sure = ({q for q, (lo, hi) in exact.items() if hi - lo > 1e-9} - start) | end
    possible = (set(cell_time_sets(m, x, y, x1, y1, tol=1e-9)) - start) | end
    assert sure <= got <= possible


def test_swept_cells_are_sorted_and_distinct():
    m = model()
    got = m.swept_cells(3.3, 4.1, 6.2, 7.4)
    assert got.dtype == np.int64 and np.all(np.diff(got) > 0)


def test_footprint_is_clipped_to_grid():
    m = model(footprint=2)
    cells = m.footprint_cells(0.2, 0.2)
    assert cells.tolist() == [0]  # three of the four cells lie outside
    # the 2x2 block whose centre is nearest the point: cols 9-10 (centre 10) and rows 7-8 (centre
    # 8)
    assert m.footprint_cells(10.3, 7.6).tolist() == [
        7 * 20 + 9,
        7 * 20 + 10,
        8 * 20 + 9,
        8 * 20 + 10,
    ]


@pytest.mark.parametrize(
    'kw,match',
    [
        (dict(width=0), 'width'),
        (dict(speed=0.0), 'speed'),
        (dict(speed=float('nan')), 'speed'),
        (dict(n_headings=2), 'n_headings'),
        (dict(turn_steps=8), 'turn_steps'),
        (dict(footprint=0), 'footprint'),
    ],
)
def test_bad_model_parameters_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        model(**kw)
