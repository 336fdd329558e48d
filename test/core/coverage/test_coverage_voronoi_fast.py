"""The exact grid path of the discrete Voronoi (per-row intervals, brute force near bisectors).

Everything is checked against the plain double-loop tie rule and cell-by-cell sums: owners bit
for bit, including constructed exact ties; masses, centroids and H to 1e-12 relative; local
cells from heard subsets.  The speed check is a ratio against the general (cKDTree) path in
the same run, so a loaded machine slows both sides.
"""

import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal
from voronoi_oracle import brute_moments, brute_owner

from coopsearch_agent.core.coverage import density as D
from coopsearch_agent.core.coverage import voronoi as V

HYP = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
H_CHOICES = [1.0, 0.5, 10.0, 0.1, 0.3, 7.3]  # binary and non-binary spacings


# ----------------------------------------------------------------------------- oracles


def test_oracle_on_a_hand_example():
    pts = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 0.0]])
    got = brute_owner(pts, np.array([[0.9, 0.0], [1.0, 0.0], [1.1, 0.0], [3.0, 5.0]]))
    assert got.tolist() == [0, 0, 1, 1]  # the tie at x = 1 and the coincident pair: lowest


def assert_same_moments(part, pts, centres, phi, area):
    mass, cent, cost = brute_moments(pts, centres, phi, area, part.owner)
    assert_allclose(part.mass, mass, rtol=1e-12, atol=0)
    assert_array_equal(part.mass == 0.0, mass == 0.0)  # the empty-cell rule sees exact zeros
    assert_allclose(part.centroid, cent, rtol=1e-12, atol=1e-12 * np.abs(centres).max())
    assert part.cost == pytest.approx(cost, rel=1e-12, abs=1e-300)


# ----------------------------------------------------------------------------- strategies

KINDS = ['uniform', 'half-cells', 'cell-centres', 'mirror-point', 'mirror-row', 'coincident']
KINDS += ['tenths', 'one-ulp']


@st.composite
def layouts(draw, max_agents=12, max_side=24):
    """A grid, agents placed to make ties likely (inside and outside the grid), a density."""
    rows, cols = draw(st.integers(1, max_side)), draw(st.integers(1, max_side))
    h = draw(st.sampled_from(H_CHOICES))
    grid = V.GridSpec(rows, cols, h)
    centres = grid.centres()
    n = draw(st.integers(1, max_agents))
    kind = draw(st.sampled_from(KINDS))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    pts = rng.uniform(-2.0 * h, [(cols + 2) * h, (rows + 2) * h], size=(n, 2))
    m = n // 2
    if kind == 'half-cells':
        pts = np.round(pts / (0.5 * h)) * (0.5 * h)
    elif kind == 'cell-centres':
        pts = centres[rng.integers(len(centres), size=n)]
    elif kind == 'mirror-point':  # pairs symmetric about a cell centre: its cell is tied
        q = centres[rng.integers(len(centres))]
        pts[m : 2 * m] = 2.0 * q - pts[:m]
    elif kind == 'mirror-row':  # pairs mirrored about a row of centres: the whole row tied
        y = centres[rng.integers(len(centres)), 1]
        pts[m : 2 * m, 0] = pts[:m, 0]
        pts[m : 2 * m, 1] = 2.0 * y - pts[:m, 1]
    elif kind == 'coincident' and n > 1:
        pts[rng.integers(n, size=m)] = pts[rng.integers(n)]
    elif kind == 'tenths':  # ties exact in real arithmetic, rounded apart in float64
        pts = np.round(pts / (0.1 * h)) * (0.1 * h)
    elif kind == 'one-ulp':  # a hair off the ties
        pts = np.round(pts / (0.5 * h)) * (0.5 * h)
        pts = np.nextafter(pts, pts + rng.choice([-1.0, 1.0], size=pts.shape))
    if draw(st.booleans()):
        phi = rng.random(rows * cols) ** 2
        phi[rng.random(rows * cols) < 0.2] = 0.0
    else:  # Gaussian tails: masses down to 1e-300 beside masses of 1
        phi = np.exp(-rng.uniform(0.0, 690.0, rows * cols))
    return grid, pts, phi


# ----------------------------------------------------------------------------- GridSpec


def test_grid_spec_centres_are_the_density_modules_centres():
    for shape, h in [((1, 1), 1.0), ((3, 5), 0.3), ((7, 2), 10.0)]:
        grid = V.GridSpec(*shape, h)
        assert_array_equal(grid.centres(), D.grid_centres_m(shape, h))
        assert grid.n_cells == shape[0] * shape[1]
        assert V.GridSpec.of(D.grid_centres_m(shape, h)) == grid


def _perturbed(c):
    c = c.copy()
    c[-1, 0] = np.nextafter(c[-1, 0], np.inf)
    return c


NOT_GRIDS = [
    pytest.param(lambda c: c[::-1], id='reversed'),
    pytest.param(lambda c: c[:-1], id='missing-cell'),
    pytest.param(_perturbed, id='one-ulp-off'),
    pytest.param(lambda c: c + 1.0, id='offset-origin'),
    pytest.param(lambda c: c[:, ::-1], id='column-major'),
    pytest.param(lambda c: np.zeros((0, 2)), id='empty'),
]


@pytest.mark.parametrize('change', NOT_GRIDS)
def test_grid_spec_of_rejects_anything_but_the_exact_layout(change):
    assert V.GridSpec.of(change(V.GridSpec(3, 4, 0.3).centres())) is None


# ----------------------------------------------------------------------------- owners


@HYP
@given(layouts())
def test_owners_equal_the_tie_rule_bit_for_bit(layout):
    grid, pts, _ = layout
    centres = grid.centres()
    want = brute_owner(pts, centres)
    assert_array_equal(V.owners(pts, grid), want)
    assert_array_equal(V.owners(pts, centres), want)  # recognised as a grid
    assert_array_equal(V.owners(pts, centres[::-1])[::-1], want)  # the general path
    with pytest.MonkeyPatch.context() as mp:  # few first constraints: the box proof adds
        mp.setattr(V, 'PRUNE_ABOVE', 0)
        mp.setattr(V, 'NEAREST_PAIRS', 2)
        assert_array_equal(V.owners(pts, grid), want)


def _pts(*rows):
    return np.array(rows, dtype=float)


# Eight agents exactly 5 m from the centre (10.5, 10.5) (integer Pythagorean offsets), after
# a far one: more than the two nearest are tied.
RING = np.vstack(
    [[[40.0, 40.0]], [10.5, 10.5] + _pts([5, 0], [0, 5], [-5, 0], [0, -5], [3, 4], [-4, 3])]
)
RING = np.vstack([RING, [10.5, 10.5] + _pts([4, -3], [-3, -4])])

# Each case: a grid and agents placed on ties; checked against the oracle.
TIE_CASES = [
    pytest.param(V.GridSpec(4, 6, 1.0), _pts([1.5, 2.5], [4.5, 2.5]), id='symmetric-pair'),
    pytest.param(V.GridSpec(5, 5, 1.0), _pts([2.5, 4.0], [2.5, 1.0]), id='mirrored-about-row'),
    pytest.param(V.GridSpec(5, 5, 1.0), _pts([2.5, 1.0], [2.5, 4.0]), id='mirrored-reversed'),
    pytest.param(V.GridSpec(3, 7, 2.0), _pts([0.0, 3.0], [2.0, 3.0]), id='centre-on-bisector'),
    pytest.param(
        V.GridSpec(6, 6, 1.0),
        _pts([2.5, 1.5], [4.5, 3.5], [2.5, 5.5], [0.5, 3.5]),
        id='four-way-tie',
    ),
    pytest.param(V.GridSpec(21, 21, 1.0), RING, id='eight-way-tie-pythagorean'),
    pytest.param(V.GridSpec(4, 4, 1.0), _pts([1.5, 1.5], [2.5, 2.5]), id='on-cell-centres'),
    pytest.param(V.GridSpec(4, 4, 1.0), _pts([2.0, 2.0], [2.0, 2.0]), id='coincident'),
    pytest.param(
        V.GridSpec(4, 4, 1.0), _pts([2.0, 2.0], [1.0, 3.0], [2.0, 2.0]), id='coincident-high'
    ),
    pytest.param(V.GridSpec(3, 8, 0.2), _pts([0.2, 0.1], [0.4, 0.1]), id='rounded-tie'),
    pytest.param(
        V.GridSpec(5, 5, 1.0), _pts([-30.0, 2.5], [40.0, 2.5], [2.5, -9.0]), id='all-outside'
    ),
    pytest.param(V.GridSpec(3, 3, 1.0), _pts([1.0, 1.0]), id='one-agent'),
    pytest.param(V.GridSpec(1, 1, 1.0), _pts([0.0, 0.0], [1.0, 1.0], [0.5, 0.5]), id='one-cell'),
    pytest.param(V.GridSpec(1, 9, 1.0), _pts([2.0, 0.5], [5.0, 0.5], [8.0, 3.0]), id='one-row'),
    pytest.param(V.GridSpec(9, 1, 1.0), _pts([0.5, 2.0], [0.5, 5.0], [3.0, 8.0]), id='one-col'),
]


@pytest.mark.parametrize('grid,pts', TIE_CASES)
def test_constructed_ties_follow_the_rule(grid, pts):
    pts = np.asarray(pts, dtype=float)
    centres = grid.centres()
    want = brute_owner(pts, centres)
    assert_array_equal(V.owners(pts, grid), want)
    phi = np.linspace(1.0, 2.0, grid.n_cells)
    part = V.partition(pts, grid, phi, grid.h_m**2)
    assert_array_equal(part.owner, want)
    assert_same_moments(part, pts, centres, phi, grid.h_m**2)


def test_ties_go_to_the_lowest_index_in_the_hand_cases():
    """What the oracle says, stated by hand for three cases."""
    row = V.owners(_pts([2.5, 4.0], [2.5, 1.0]), V.GridSpec(5, 5, 1.0)).reshape(5, 5)
    assert row[2].tolist() == [0] * 5  # y = 2.5 is equidistant from both: all to agent 0
    assert row[1].tolist() == [1] * 5 and row[3].tolist() == [0] * 5
    assert V.owners(_pts([0.4, 0.15], [0.2, 0.15]), V.GridSpec(1, 3, 0.2)).tolist() == [1, 0, 0]
    both = V.owners(_pts([1.0, 3.0], [2.0, 2.0], [2.0, 2.0]), V.GridSpec(4, 4, 1.0))
    assert 2 not in both.tolist()  # a coincident twin with a higher index owns nothing


@pytest.mark.parametrize('k0', [pytest.param(k, id=f'nearest-{k}') for k in (1, 2, 6, 100)])
@pytest.mark.parametrize('seed', [pytest.param(s, id=f'seed{s}') for s in range(3)])
def test_many_agents_whatever_the_first_constraint_set(monkeypatch, k0, seed):
    """40 agents: with few first constraints most must be added by the box proof; with all
    of them none is.  The owners are the rule's every time."""
    monkeypatch.setattr(V, 'NEAREST_PAIRS', k0)
    monkeypatch.setattr(V, 'PRUNE_ABOVE', 0)  # prune on this small grid too
    rng = np.random.default_rng(seed)
    grid = V.GridSpec(30, 34, 1.0)
    pts = rng.uniform(-3.0, 37.0, size=(40, 2))
    pts[:10] = np.round(pts[:10] * 2.0) / 2.0  # some ties as well
    assert_array_equal(V.owners(pts, grid), brute_owner(pts, grid.centres()))


def test_huge_coordinates_fall_back_to_the_general_path_and_still_follow_the_rule():
    grid = V.GridSpec(4, 5, 1.0)
    for pts in (_pts([1e155, 1e155], [1.0, 1.0]), _pts([0.0, 0.0], [5e-324, 1.0], [3.0, 3.0])):
        with np.errstate(over='ignore', invalid='ignore'):
            full = V._squared_distances(grid.centres(), pts)
            least = full.min(axis=1, keepdims=True)
            want = np.argmax(full <= least + V.TIE_RTOL * least, axis=1)
            assert_array_equal(V.owners(pts, grid), want)


# ----------------------------------------------------------------------------- moments


@HYP
@given(layouts())
def test_moments_equal_cell_by_cell_sums(layout):
    grid, pts, phi = layout
    area = grid.h_m**2
    centres = grid.centres()
    part = V.partition(pts, centres, phi, area)
    assert_array_equal(part.owner, brute_owner(pts, centres))
    assert_same_moments(part, pts, centres, phi, area)
    again = V.grid_partition(pts, V.GridDensity(grid, phi.reshape(grid.rows, -1), area))
    assert_array_equal(again.mass, part.mass)
    assert_array_equal(again.centroid, part.centroid)
    assert again.cost == part.cost


def test_a_tail_agent_keeps_a_centroid_up_the_density():
    """A mass of 1e-151 beside 1 in the same rows: the far agent's mass and centroid are
    still exact (a difference of row prefix sums would give rounding noise or 0 there)."""
    grid = V.GridSpec(3, 40, 1.0)
    phi = np.exp(-17.0 * grid.centres()[:, 0])  # a factor e^-17 per column eastwards
    pts = _pts([1.0, 1.5], [38.0, 1.5])  # the bisector x = 19.5 is a column: tied, to agent 0
    part = V.partition(pts, grid, phi, 1.0)
    assert_same_moments(part, pts, grid.centres(), phi, 1.0)
    assert 1e-152 < part.mass[1] < 1e-150  # 3 * e^(-17 * 20.5) / (1 - e^-17)
    assert part.centroid[1, 0] == pytest.approx(20.5 + 1.0 / (np.exp(17.0) - 1.0), rel=1e-14)


def test_an_agent_with_zero_density_cells_gets_its_own_position():
    grid = V.GridSpec(4, 4, 1.0)
    phi = np.ones(16)
    phi[:4] = 0.0
    pts = _pts([2.0, 2.5], [1.5, 0.0], [90.0, 90.0])
    part = V.partition(pts, grid, phi, 1.0)
    assert part.mass[1] == 0.0 and part.mass[2] == 0.0
    assert_array_equal(part.centroid[1:], pts[1:])


def test_grid_results_are_read_only():
    grid = V.GridSpec(3, 3, 1.0)
    dens = V.GridDensity(grid, np.ones(9), 1.0)
    part = V.grid_partition([[1.0, 1.0], [3.0, 2.0]], dens)
    cell = V.grid_local_cell(0, [0, 1], [[1.0, 1.0], [3.0, 2.0]], dens)
    for arr in (part.owner, part.mass, part.centroid, cell.cells, cell.centroid, dens.weights):
        with pytest.raises(ValueError):
            arr[0] = 0


# ----------------------------------------------------------------------------- local cells


@HYP
@given(layouts(), st.integers(0, 2**32 - 1), st.floats(0.0, 30.0))
def test_local_cells_from_heard_subsets_equal_the_rule_on_the_subset(layout, seed, range_h):
    grid, pts, phi = layout
    area = grid.h_m**2
    centres = grid.centres()
    rng = np.random.default_rng(seed)
    ids = rng.choice(1000, size=len(pts), replace=False)  # ids in no particular order
    heard = V.links(pts, range_h * grid.h_m)
    dens = V.GridDensity(grid, phi, area)
    for k in range(len(pts)):
        sub = np.flatnonzero(heard[k] | (np.arange(len(pts)) == k))
        by_id = sub[np.argsort(ids[sub])]  # index order of the rule = id order
        owner = brute_owner(pts[by_id], centres)
        me = int(np.flatnonzero(by_id == k)[0])
        want = np.flatnonzero(owner == me)
        mass, cent, _ = brute_moments(pts[by_id], centres, phi, area, owner)
        shuffled = rng.permutation(sub)
        for cell in (
            V.grid_local_cell(int(ids[k]), ids[shuffled], pts[shuffled], dens),
            V.local_cell(int(ids[k]), ids[shuffled], pts[shuffled], centres, phi, area),
        ):
            assert_array_equal(cell.cells, want)
            assert cell.mass == pytest.approx(mass[me], rel=1e-12, abs=0)
            assert_allclose(cell.centroid, cent[me], rtol=1e-12, atol=1e-12 * grid.h_m)


# ----------------------------------------------------------------------------- validation

SPEC_ERRORS = [
    pytest.param(dict(rows=0), 'rows must be an integer >= 1', id='rows-zero'),
    pytest.param(dict(rows=2.0), 'rows must be an integer >= 1', id='rows-float'),
    pytest.param(dict(cols=True), 'cols must be an integer >= 1', id='cols-bool'),
    pytest.param(dict(cols=-3), 'cols must be an integer >= 1', id='cols-negative'),
    pytest.param(dict(h_m=0.0), r'h_m must be finite and > 0 \[m\]', id='h-zero'),
    pytest.param(dict(h_m=np.inf), r'h_m must be finite and > 0 \[m\]', id='h-inf'),
    pytest.param(dict(h_m='x'), r'h_m must be finite and > 0 \[m\]', id='h-text'),
]


@pytest.mark.parametrize('change,match', SPEC_ERRORS)
def test_grid_spec_rejects_bad_input(change, match):
    with pytest.raises(ValueError, match=match):
        V.GridSpec(**{**dict(rows=2, cols=3, h_m=1.0), **change})


DENSITY_ERRORS = [
    pytest.param(dict(grid=(2, 3)), 'grid must be a GridSpec', id='grid-tuple'),
    pytest.param(dict(phi=np.ones(5)), r'phi must have shape \(6,\) .* or \(2, 3\)', id='len'),
    pytest.param(dict(phi=np.ones((3, 2))), r'phi must have shape \(6,\)', id='transposed'),
    pytest.param(dict(phi=-np.ones(6)), 'phi must be finite and >= 0', id='phi-negative'),
    pytest.param(dict(phi=np.full(6, np.nan)), 'phi must be finite and >= 0', id='phi-nan'),
    pytest.param(dict(cell_area=0.0), 'cell_area must be finite and > 0', id='area-zero'),
]


@pytest.mark.parametrize('change,match', DENSITY_ERRORS)
def test_grid_density_rejects_bad_input(change, match):
    args = {**dict(grid=V.GridSpec(2, 3, 1.0), phi=np.ones(6), cell_area=1.0), **change}
    with pytest.raises(ValueError, match=match):
        V.GridDensity(**args)


def test_grid_entry_points_reject_bad_input():
    dens = V.GridDensity(V.GridSpec(2, 3, 1.0), np.ones(6), 1.0)
    with pytest.raises(ValueError, match='density must be a GridDensity'):
        V.grid_partition([[0.0, 0.0]], np.ones(6))
    with pytest.raises(ValueError, match='points must be an'):
        V.grid_partition(np.zeros((0, 2)), dens)
    with pytest.raises(ValueError, match='agent_id must be one of ids'):
        V.grid_local_cell(4, [0, 1], [[0.0, 0.0], [1.0, 1.0]], dens)
    with pytest.raises(ValueError, match='ids must be distinct'):
        V.grid_local_cell(0, [0, 0], [[0.0, 0.0], [1.0, 1.0]], dens)
    with pytest.raises(ValueError, match='density must be a GridDensity'):
        V.grid_local_cell(0, [0], [[0.0, 0.0]], None)
    with pytest.raises(ValueError, match=r'phi must have shape \(6,\)'):
        V.partition([[0.0, 0.0]], V.GridSpec(2, 3, 1.0), np.ones(5), 1.0)


# ----------------------------------------------------------------------------- speed


def test_grid_path_is_at_least_three_times_faster_than_the_general_path():
    """100 x 100 cells, 10 agents, as every control tick of chapter 4: ``partition`` on the
    grid's centres (the callers' call: grid recognised, density set up inside) against the
    general cKDTree path on the same input, in the same run, interleaved, median of 9.
    About 15x on an idle machine; 3x leaves room for a loaded one."""
    rng = np.random.default_rng(0)
    centres = V.GridSpec(100, 100, 10.0).centres()
    phi = D.exact_density(centres, rng.uniform(0, 1000, (3, 2)), 70.0)
    pts = rng.uniform(0, 1000, (10, 2))
    weights = phi * 100.0
    assert V.GridSpec.of(centres) is not None
    assert_array_equal(
        V.partition(pts, centres, phi, 100.0).owner, V._partition(pts, centres, weights).owner
    )  # the same work, done two ways
    new_s, old_s = [], []
    for _ in range(9):
        t0 = time.perf_counter()
        _ = V.partition(pts, centres, phi, 100.0).cost
        t1 = time.perf_counter()
        _ = V._partition(pts, centres, weights).cost
        t2 = time.perf_counter()
        new_s.append(t1 - t0)
        old_s.append(t2 - t1)
    ratio = np.median(old_s) / np.median(new_s)
    assert ratio >= 3.0, f'grid path only {ratio:.1f}x faster ({1e3 * np.median(new_s):.2f} ms)'
