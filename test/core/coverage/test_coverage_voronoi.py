"""Discrete Voronoi (thesis 4.2, eqs. 4-3 to 4-6) against brute-force oracles; the comm rule."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal
from voronoi_oracle import brute_moments, brute_owner, grid

from coopsearch_agent.core.coverage import voronoi as V

HYP = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ----------------------------------------------------------------------------- oracles


# Row-major grid centres take the exact grid path; the same cells listed in reverse are not a
# grid and take the general (cKDTree) path.  Both must satisfy every oracle.
PATHS = [pytest.param(False, id='grid-path'), pytest.param(True, id='general-path')]


def listed(reverse, *arrays):
    """The arrays as given, or with their cells in reverse order."""
    return [a[::-1] if reverse else a for a in arrays]


@st.composite
def layouts(draw, max_agents=7, snap=True):
    """A grid of centres, agents (optionally snapped to half-cells to create ties), a density."""
    rows, cols = draw(st.integers(1, 12)), draw(st.integers(1, 12))
    h = draw(st.sampled_from([1.0, 0.5, 10.0]))
    n = draw(st.integers(1, max_agents))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    pts = rng.uniform(-1.0, [cols * h + 1.0, rows * h + 1.0], size=(n, 2))
    if snap and draw(st.booleans()):
        pts = np.round(pts / (0.5 * h)) * (0.5 * h)  # many exact ties
    phi = rng.random(rows * cols) ** 2
    phi[rng.random(rows * cols) < 0.2] = 0.0
    return pts, grid(rows, cols, h), phi, h * h


def test_the_two_listings_take_the_grid_and_the_general_path():
    centres = grid(3, 4, 0.5)
    assert V.GridSpec.of(centres) == V.GridSpec(3, 4, 0.5)
    assert V.GridSpec.of(listed(True, centres)[0]) is None


def test_brute_owner_oracle_on_a_hand_example():
    pts = np.array([[0.0, 0.0], [2.0, 0.0]])
    got = brute_owner(pts, np.array([[0.9, 0.0], [1.0, 0.0], [1.1, 0.0], [3.0, 5.0]]))
    assert got.tolist() == [0, 0, 1, 1]


# ----------------------------------------------------------------------------- owners


@pytest.mark.parametrize('reverse', PATHS)
@HYP
@given(layouts(max_agents=9))
def test_owners_equal_brute_force(reverse, layout):
    pts, centres, _, _ = layout
    (centres,) = listed(reverse, centres)
    assert_array_equal(V.owners(pts, centres), brute_owner(pts, centres))


PERMS = [
    pytest.param(p, id='order-' + ''.join(map(str, p)))
    for p in ([0, 1, 2, 3], [3, 2, 1, 0], [2, 0, 3, 1])
]


@pytest.mark.parametrize('perm', PERMS)
def test_a_four_way_exact_tie_goes_to_the_lowest_index(perm):
    square = np.array([[4.0, 5.0], [6.0, 5.0], [5.0, 4.0], [5.0, 6.0]])[perm]
    far = np.array([[50.0, 50.0]])
    centre = np.array([[5.0, 5.0]])
    assert V.owners(square, centre).tolist() == [0]
    assert V.owners(np.vstack([far, square]), centre).tolist() == [1]


def test_a_tie_of_more_than_two_agents_is_resolved_beyond_the_two_nearest():
    """Eight agents at exactly 5 m (integer Pythagorean points): the k=2 query alone cannot see
    them all; the lowest of the eight must win whatever order the tree returns."""
    ring = np.array([[5, 0], [-5, 0], [0, 5], [0, -5], [3, 4], [4, 3], [-3, -4], [-4, 3]], float)
    centre = np.array([[10.0, 10.0]])
    for seed in range(5):
        order = np.random.default_rng(seed).permutation(8)
        pts = np.vstack([[[100.0, 100.0]], ring[order] + 10.0])
        assert V.owners(pts, centre).tolist() == [1]


def test_a_tie_lost_to_rounding_still_goes_to_the_lowest_index():
    """0.3 lies midway between 0.2 and 0.4 in real arithmetic but not in float64: the plain
    argmin picks agent 1; the tie band gives it to agent 0."""
    pts = np.array([[0.4, 0.0], [0.2, 0.0]])
    centre = np.array([[0.3, 0.0]])
    d2 = ((centre - pts) ** 2).sum(axis=1)
    assert d2[0] != d2[1] and int(np.argmin(d2)) == 1
    assert V.owners(pts, centre).tolist() == [0]


@pytest.mark.parametrize('reverse', PATHS)
@HYP
@given(layouts())
def test_every_cell_has_exactly_one_owner(reverse, layout):
    pts, centres, phi, area = layout
    centres, phi = listed(reverse, centres, phi)
    owner = V.owners(pts, centres)
    assert owner.shape == (len(centres),) and owner.dtype == np.int64
    assert np.all((owner >= 0) & (owner < len(pts)))
    ids = np.arange(len(pts))
    cells = np.concatenate([V.local_cell(i, ids, pts, centres, phi, area).cells for i in ids])
    assert_array_equal(np.sort(cells), np.arange(len(centres)))  # disjoint and covering


def test_single_agent_and_empty_grid():
    assert V.owners([[3.0, 4.0]], grid(2, 3)).tolist() == [0] * 6
    assert V.owners([[3.0, 4.0], [0.0, 0.0]], np.zeros((0, 2))).shape == (0,)
    part = V.partition([[3.0, 4.0], [1.0, 1.0]], np.zeros((0, 2)), np.zeros(0), 1.0)
    assert_array_equal(part.mass, [0.0, 0.0])
    assert_array_equal(part.centroid, [[3.0, 4.0], [1.0, 1.0]])
    assert part.cost == 0.0


# ----------------------------------------------------------------------------- moments


@pytest.mark.parametrize('reverse', PATHS)
@HYP
@given(layouts())
def test_mass_centroid_and_cost_equal_brute_force_sums(reverse, layout):
    pts, centres, phi, area = layout
    centres, phi = listed(reverse, centres, phi)
    part = V.partition(pts, centres, phi, area)
    assert_array_equal(part.owner, brute_owner(pts, centres))
    mass, cent, cost = brute_moments(pts, centres, phi, area, part.owner)
    assert_allclose(part.mass, mass, rtol=1e-12, atol=0)
    assert_allclose(part.centroid, cent, rtol=1e-12, atol=1e-12 * area)
    assert part.cost == pytest.approx(cost, rel=1e-12, abs=1e-300)


def test_an_empty_cell_has_zero_mass_and_the_agent_as_its_centroid():
    centres = grid(4, 4)
    phi = np.ones(16)
    phi[:4] = 0.0  # the bottom row carries no density
    pts = np.array([[2.0, 2.5], [1.5, 0.0], [90.0, 90.0]])  # agent 2 owns nothing at all
    part = V.partition(pts, centres, phi, 1.0)
    assert_array_equal(np.flatnonzero(part.owner == 1), [0, 1, 2, 3])  # only row 0
    assert part.mass[1] == 0.0 and part.mass[2] == 0.0
    assert_array_equal(part.centroid[1:], pts[1:])
    assert part.mass[0] == 12.0


def test_results_are_read_only():
    part = V.partition([[1.0, 1.0], [3.0, 2.0]], grid(3, 3), np.ones(9), 1.0)
    for arr in (part.owner, part.mass, part.centroid):
        with pytest.raises(ValueError):
            arr[0] = 0


# ----------------------------------------------------------------------------- gradient (4-6)


@HYP
@given(st.integers(0, 2**32 - 1), st.integers(1, 6))
def test_fd_gradient_of_discrete_H_equals_minus_M_C_minus_p(seed, n):
    rng = np.random.default_rng(seed)
    h = 10.0
    centres = grid(15, 12, h)
    phi = rng.random(len(centres))
    pts = rng.uniform(0.0, [120.0, 150.0], size=(n, 2))
    area, step = h * h, 1e-3
    part = V.partition(pts, centres, phi, area)
    fd = np.zeros((n, 2))
    for i in range(n):
        for d in range(2):
            costs = []
            for sgn in (1.0, -1.0):
                q = pts.copy()
                q[i, d] += sgn * step
                moved = V.partition(q, centres, phi, area)
                assume(np.array_equal(moved.owner, part.owner))  # away from ties
                costs.append(moved.cost)
            fd[i, d] = (costs[0] - costs[1]) / (2.0 * step)
    grad = -part.mass[:, None] * (part.centroid - pts)
    assert np.linalg.norm(fd - grad) <= 1e-8 * np.linalg.norm(grad)


# ----------------------------------------------------------------------------- Lloyd


@HYP
@given(layouts(max_agents=6, snap=False))
def test_discrete_lloyd_never_increases_H(layout):
    """Each half-step minimises H: reassigning to the nearest agent (the Voronoi partition is
    optimal for fixed points) and moving each agent to its centroid (optimal for fixed cells)."""
    pts, centres, phi, area = layout
    part = V.partition(pts, centres, phi, area)
    for _ in range(15):
        new = np.array(part.centroid)
        _, _, mid = brute_moments(new, centres, phi, area, part.owner)  # old cells, new points
        nxt = V.partition(new, centres, phi, area)
        slack = 1e-12 * max(part.cost, 1e-300)
        assert mid <= part.cost + slack
        assert nxt.cost <= mid + slack
        pts, part = new, nxt


@pytest.mark.parametrize('seed', [pytest.param(s, id=f'seed{s}') for s in range(4)])
def test_discrete_lloyd_fixed_point_has_agents_at_their_centroids(seed):
    rng = np.random.default_rng(seed)
    centres = grid(20, 20, 10.0)
    phi = np.exp(-((centres - rng.uniform(0, 200, 2)) ** 2).sum(axis=1) / 2e3) + 0.05
    pts = rng.uniform(0, 200, size=(6, 2))
    costs = []
    for _ in range(500):
        part = V.partition(pts, centres, phi, 100.0)
        costs.append(part.cost)
        if np.array_equal(part.centroid, pts):
            break
        pts = np.array(part.centroid)
    else:
        pytest.fail('Lloyd did not reach a fixed point in 500 iterations')
    again = V.partition(pts, centres, phi, 100.0)
    assert_array_equal(again.centroid, pts)  # p_i == C_i exactly
    assert_array_equal(again.owner, part.owner)
    assert np.all(np.diff(costs) <= 1e-12 * costs[0])
    assert costs[-1] < costs[0]


# ----------------------------------------------------------------------------- links (O4-6)

LINK_CASES = [
    pytest.param(5.0, [[0, 1, 0], [1, 0, 0], [0, 0, 0]], id='disc-boundary-inclusive'),
    pytest.param(4.999, [[0, 0, 0], [0, 0, 0], [0, 0, 0]], id='disc-just-short'),
    pytest.param(np.inf, [[0, 1, 1], [1, 0, 1], [1, 1, 0]], id='no-limit'),
    pytest.param(0.0, [[0, 0, 0], [0, 0, 0], [0, 0, 0]], id='zero-range'),
    pytest.param([100.0, 5.0, 100.0], [[0, 1, 1], [1, 0, 0], [1, 0, 0]], id='hetero-min-rule'),
    pytest.param([4.0, 100.0, 100.0], [[0, 0, 0], [0, 0, 1], [0, 1, 0]], id='hetero-short-i'),
]


@pytest.mark.parametrize('range_m,expect', LINK_CASES)
def test_links(range_m, expect):
    pts = np.array([[0.0, 0.0], [3.0, 4.0], [30.0, 40.0]])  # d01 = 5, d02 = 50, d12 = 45
    got = V.links(pts, range_m)
    assert_array_equal(got, np.array(expect, dtype=bool))


@HYP
@given(st.integers(0, 2**32 - 1), st.integers(1, 8))
def test_heterogeneous_links_equal_the_pairwise_min_rule(seed, n):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 300, size=(n, 2))
    r = rng.uniform(75, 200, size=n)
    got = V.links(pts, r)
    for i in range(n):
        for j in range(n):
            want = i != j and np.hypot(*(pts[i] - pts[j])) <= min(r[i], r[j])
            assert got[i, j] == want
    assert_array_equal(got, got.T)


# ----------------------------------------------------------------------------- local cell


@pytest.mark.parametrize('reverse', PATHS)
@HYP
@given(layouts(), st.integers(0, 2**32 - 1))
def test_local_cell_equals_global_when_everyone_is_heard(reverse, layout, seed):
    pts, centres, phi, area = layout
    centres, phi = listed(reverse, centres, phi)
    rng = np.random.default_rng(seed)
    ids = np.sort(rng.choice(1000, size=len(pts), replace=False))  # non-contiguous ids
    part = V.partition(pts, centres, phi, area)
    perm = rng.permutation(len(pts))  # any listing order
    for k in range(len(pts)):
        cell = V.local_cell(int(ids[k]), ids[perm], pts[perm], centres, phi, area)
        assert_array_equal(cell.cells, np.flatnonzero(part.owner == k))
        assert cell.mass == pytest.approx(part.mass[k], rel=1e-12, abs=0)
        assert_allclose(cell.centroid, part.centroid[k], rtol=1e-12, atol=1e-12)


def test_local_cell_from_heard_neighbours_differs_from_the_global_cell():
    """On a line: agent 1 (x = 2) hears agent 0 (x = 0) but not agent 2 (x = 10, R = 5), so
    its local cell runs to the east edge, past the global bisector at x = 6."""
    centres = grid(1, 12)  # x = 0.5 .. 11.5
    phi = np.ones(12)
    pts = np.array([[0.0, 0.5], [2.0, 0.5], [10.0, 0.5]])
    heard = V.links(pts, 5.0)
    assert heard[1].tolist() == [True, False, False]
    ids = np.flatnonzero(heard[1] | (np.arange(3) == 1))
    loc = V.local_cell(1, ids, pts[ids], centres, phi, 1.0)
    glob = V.partition(pts, centres, phi, 1.0)
    assert_array_equal(np.flatnonzero(glob.owner == 1), np.arange(1, 6))  # x = 1.5 .. 5.5
    assert_array_equal(loc.cells, np.arange(1, 12))  # x = 1.5 .. 11.5
    assert loc.mass == 11.0 and glob.mass[1] == 5.0
    assert_allclose(loc.centroid, [6.5, 0.5], rtol=0, atol=1e-12)


def test_local_cell_ties_go_to_the_lowest_id_not_the_first_listed():
    centres = np.array([[1.0, 0.0]])
    pts = np.array([[2.0, 0.0], [0.0, 0.0]])  # equidistant
    assert V.local_cell(7, [9, 7], pts, centres, [1.0], 1.0).cells.tolist() == [0]
    assert V.local_cell(9, [9, 7], pts, centres, [1.0], 1.0).cells.tolist() == []
    empty = V.local_cell(9, [9, 7], pts, centres, [1.0], 1.0)
    assert empty.mass == 0.0 and empty.centroid.tolist() == [2.0, 0.0]


# ----------------------------------------------------------------------------- validation

GOOD = dict(points=[[0.0, 0.0], [1.0, 1.0]], centres=grid(2, 2), phi=np.ones(4), cell_area=1.0)

PARTITION_ERRORS = [
    pytest.param(dict(points=[[0.0, 0.0, 0.0]]), 'points must be an', id='points-3-cols'),
    pytest.param(dict(points=np.zeros((0, 2))), 'points must be an', id='points-empty'),
    pytest.param(dict(points=[[np.nan, 0.0]]), 'points must be finite', id='points-nan'),
    pytest.param(dict(centres=[1.0, 2.0]), 'centres must be an', id='centres-1d'),
    pytest.param(dict(centres=[[np.inf, 0.0]] * 4), 'centres must be finite', id='centres-inf'),
    pytest.param(dict(phi=np.ones(3)), r'phi must have shape \(4,\)', id='phi-length'),
    pytest.param(dict(phi=[1.0, -1.0, 1.0, 1.0]), 'phi must be finite and >= 0', id='phi-neg'),
    pytest.param(dict(phi=[1.0, np.nan, 1.0, 1.0]), 'phi must be finite', id='phi-nan'),
    pytest.param(dict(cell_area=0.0), 'cell_area must be finite and > 0', id='area-zero'),
    pytest.param(dict(cell_area=np.inf), 'cell_area must be finite and > 0', id='area-inf'),
]


@pytest.mark.parametrize('change,match', PARTITION_ERRORS)
def test_partition_rejects_bad_input(change, match):
    with pytest.raises(ValueError, match=match):
        V.partition(**{**GOOD, **change})


@pytest.mark.parametrize('change,match', PARTITION_ERRORS[:5])
def test_owners_rejects_bad_input(change, match):
    args = {**GOOD, **change}
    with pytest.raises(ValueError, match=match):
        V.owners(args['points'], args['centres'])


@pytest.mark.parametrize(
    'range_m,match',
    [
        pytest.param(-1.0, 'range_m must be >= 0', id='negative'),
        pytest.param(np.nan, 'range_m must be >= 0', id='nan'),
        pytest.param(
            [1.0, 2.0, 3.0], r'range_m must be a scalar or have shape \(2,\)', id='length'
        ),
    ],
)
def test_links_rejects_bad_ranges(range_m, match):
    with pytest.raises(ValueError, match=match):
        V.links(GOOD['points'], range_m)


@pytest.mark.parametrize(
    'agent_id,ids,match',
    [
        pytest.param(5, [0, 1], 'agent_id must be one of ids', id='not-listed'),
        pytest.param(True, [0, 1], 'agent_id must be one of ids', id='bool-id'),
        pytest.param(0, [0, 0], 'ids must be distinct', id='duplicate'),
        pytest.param(0, [0], r'ids must be \(2,\) integers', id='length'),
        pytest.param(0, [0.0, 1.0], r'ids must be \(2,\) integers', id='float-ids'),
    ],
)
def test_local_cell_rejects_bad_ids(agent_id, ids, match):
    with pytest.raises(ValueError, match=match):
        V.local_cell(agent_id, ids, GOOD['points'], GOOD['centres'], GOOD['phi'], 1.0)
