"""Limited-range Voronoi cells of chapter 6 (V_i, V'_i, V''_i, M', C', e', e'', q*) against a
cell-by-cell pure-Python oracle, with exact ties."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.core.vorsearch import geometry as G

HYP = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ----------------------------------------------------------------------------- the oracle


def oracle_cells(grid, pts, phi, r_gamma, phi_star, mass_scale):
    """Cell by cell in plain Python floats: the owner (smallest squared distance, lowest index
    on exact ties) and every aggregate of (6-15)-(6-28)."""
    h, area = grid.h_m, grid.h_m * grid.h_m
    out = []
    owner = []
    for r in range(grid.rows):
        for c in range(grid.cols):
            x, y = (c + 0.5) * h, (r + 0.5) * h
            d2 = [(x - px) * (x - px) + (y - py) * (y - py) for px, py in pts]
            owner.append(min(range(len(pts)), key=lambda j: (d2[j], j)))
    for k, (px, py) in enumerate(pts):
        inner, outer = [], []
        raw = fx = fy = e_in = e_out = 0.0
        for idx, o in enumerate(owner):
            if o != k:
                continue
            r, c = divmod(idx, grid.cols)
            x, y = (c + 0.5) * h, (r + 0.5) * h
            d2 = (x - px) * (x - px) + (y - py) * (y - py)
            v = float(phi.flat[idx])
            e = max(0.0, v - phi_star)
            if d2 <= r_gamma * r_gamma:
                inner.append(idx)
                raw += v * area
                fx += v * area * x
                fy += v * area * y
                e_in += e * area
            elif e > 0.0:
                outer.append((idx, d2, v))
                e_out += e * area
        ranked = [i for i, _, _ in sorted(outer, key=lambda t: (-t[2], t[1], t[0]))]
        q = None
        if ranked:
            r, c = divmod(ranked[0], grid.cols)
            q = ((c + 0.5) * h, (r + 0.5) * h)
        out.append(
            dict(
                inner=inner,
                mass=mass_scale * raw,
                centroid=(fx / raw, fy / raw) if raw > 0 else (px, py),
                e_in=e_in,
                outer=sorted(i for i, _, _ in outer),
                e_out=e_out,
                ranked=ranked,
                q=q,
            )
        )
    return owner, out


def test_the_oracle_on_a_hand_example():
    # 1 x 4 cells of 1 m (centres x = 0.5 .. 3.5); agents at x = 1 and x = 3: the cell at
    # x = 2 is equidistant and goes to agent 0; r_gamma = 0.6 holds x = 0.5, 1.5 for agent 0
    grid = GridSpec(1, 4, 1.0)
    phi = np.array([[1.0, 2.0, 3.0, 4.0]])
    owner, cells = oracle_cells(grid, [(1.0, 0.5), (3.0, 0.5)], phi, 0.6, 0.5, 1.0)
    assert owner == [0, 0, 1, 1]
    assert cells[0]['inner'] == [0, 1] and cells[0]['mass'] == 3.0
    assert cells[0]['centroid'] == ((0.5 + 3.0) / 3.0, 0.5)
    assert cells[1]['inner'] == [2, 3] and cells[1]['outer'] == []


@st.composite
def layouts(draw):
    rows, cols = draw(st.integers(1, 14)), draw(st.integers(1, 14))
    h = draw(st.sampled_from([0.1, 0.25, 1.0]))
    n = draw(st.integers(1, 6))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    pts = rng.uniform(-0.5, [cols * h + 0.5, rows * h + 0.5], size=(n, 2))
    if draw(st.booleans()):
        pts = np.round(pts / (0.5 * h)) * (0.5 * h)  # centres and bisectors on cells: ties
    if n > 1 and draw(st.booleans()):
        pts[1] = pts[0]  # coincident agents
    phi = rng.random((rows, cols)) * draw(st.sampled_from([0.5, 2.0]))
    phi[rng.random((rows, cols)) < 0.3] = draw(st.sampled_from([0.0, 1.0]))  # equal maxima
    r_gamma = draw(st.sampled_from([0.5, 1.0, 2.5])) * h * 3
    return GridSpec(rows, cols, h), pts, phi, r_gamma


# ----------------------------------------------------------------------------- owners


@HYP
@given(layouts())
def test_owners_are_the_nearest_agent_lowest_index_on_ties(layout):
    grid, pts, phi, _ = layout
    owner, _ = oracle_cells(grid, [tuple(p) for p in pts], phi, 1.0, 0.0, 1.0)
    assert_array_equal(G.owners(pts, grid), owner)


@HYP
@given(layouts(), st.sampled_from([0, 1 << 30]))
def test_both_ways_of_finding_owners_agree_with_the_oracle(layout, broadcast):
    # 0: one pass per agent (a large grid's way), 2^30: one broadcast argmin (a small one's)
    grid, pts, phi, _ = layout
    owner, _ = oracle_cells(grid, [tuple(p) for p in pts], phi, 1.0, 0.0, 1.0)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(G, 'BROADCAST_FLOATS', broadcast)
        assert_array_equal(G.owners(pts, grid), owner)
        tied = np.repeat(pts[:1], 2, axis=0)  # two agents on one point: every tie to index 0
        assert (G.owners(tied, grid) == 0).all()


def test_an_exact_tie_goes_to_the_lower_index():
    grid = GridSpec(1, 3, 1.0)  # centres at x = 0.5, 1.5, 2.5
    assert G.owners([[2.5, 0.5], [0.5, 0.5]], grid).tolist() == [1, 0, 0]
    assert G.owners([[0.5, 0.5], [2.5, 0.5]], grid).tolist() == [0, 0, 1]


# ----------------------------------------------------------------------------- cells


@HYP
@given(layouts(), st.sampled_from([0.0, 0.3]), st.sampled_from([1.0, 10.0]))
def test_limited_cells_match_the_oracle(layout, phi_star, mass_scale):
    grid, pts, phi, rg = layout
    _, want = oracle_cells(grid, [tuple(p) for p in pts], phi, rg, phi_star, mass_scale)
    got = G.limited_cells(pts, phi, grid, rg, phi_star, mass_scale)
    for cell, w in zip(got, want):
        assert cell.inner.tolist() == w['inner']
        assert_allclose(cell.mass, w['mass'], rtol=1e-12, atol=1e-300)
        assert_allclose(cell.centroid, w['centroid'], rtol=1e-12, atol=1e-12)
        assert_allclose(cell.error_inner, w['e_in'], rtol=1e-12, atol=1e-300)
        assert cell.outer.tolist() == w['outer']
        assert_allclose(cell.error_outer, w['e_out'], rtol=1e-12, atol=1e-300)
        assert_allclose(cell.error_total, w['e_in'] + w['e_out'], rtol=1e-12, atol=1e-300)
        assert cell.ranked.tolist() == w['ranked']
        if w['q'] is None:
            assert cell.q_star is None
        else:
            assert cell.q_star.tolist() == list(w['q'])


@HYP
@given(layouts())
def test_the_cells_partition_the_grid(layout):
    # every cell with e > 0 is in exactly one V'_i or V''_i; V' cells are within r_gamma
    grid, pts, phi, rg = layout
    cells = G.limited_cells(pts, phi, grid, rg, 0.2)
    dirty = set(np.flatnonzero(phi.ravel() > 0.2).tolist())
    seen = []
    for c in cells:
        seen += [i for i in c.inner.tolist() if i in dirty] + c.outer.tolist()
    assert sorted(seen) == sorted(dirty)
    centres = grid.centres()
    for c in cells:
        d = np.hypot(*(centres[c.inner] - c.position).T)
        assert np.all(d <= rg * (1 + 1e-12))


def test_mass_scale_scales_the_mass_not_the_centroid():
    grid = GridSpec(20, 20, 0.1)
    phi = np.random.default_rng(1).random((20, 20))
    a = G.limited_cell(0, [[0.9, 1.1], [1.6, 1.0]], phi, grid, 0.7, 0.1, 1.0)
    b = G.limited_cell(0, [[0.9, 1.1], [1.6, 1.0]], phi, grid, 0.7, 0.1, 10.0)
    assert_allclose(b.mass, 10.0 * a.mass, rtol=1e-15)
    assert_array_equal(a.centroid, b.centroid)
    assert a.error_inner == b.error_inner


def test_a_uniform_disc_has_the_agent_as_centroid_and_pi_r2_mass():
    # phi = 1 on a fine grid: M' -> pi r^2 (cell-centre rule), C' = p by symmetry
    grid = GridSpec(400, 400, 0.01)
    cell = G.limited_cell(0, [[2.0, 2.0]], np.ones((400, 400)), grid, 1.0, 0.0)
    assert_allclose(cell.mass, math.pi, rtol=2e-3)
    assert_allclose(cell.centroid, [2.0, 2.0], atol=1e-12)


def test_an_agent_outside_the_grid_has_an_empty_disc_and_its_own_position():
    grid = GridSpec(10, 10, 0.1)
    cell = G.limited_cell(1, [[0.5, 0.5], [5.0, 5.0]], np.ones((10, 10)), grid, 1.0, 0.1)
    assert cell.inner.size == 0 and cell.mass == 0.0 and cell.error_inner == 0.0
    assert cell.centroid.tolist() == [5.0, 5.0]
    assert cell.q_star is None and cell.error_total == 0.0


def test_q_star_is_the_nearest_of_equal_maxima_then_the_lowest_index():
    # phi = 1 everywhere outside the disc: the nearest cells beyond r_gamma win; of the four
    # at the same distance (symmetric agent) the lowest flat index
    grid = GridSpec(11, 11, 1.0)
    phi = np.ones((11, 11))
    cell = G.limited_cell(0, [[5.5, 5.5]], phi, grid, 1.0, 0.5)
    # cells at distance 1 (inside, d <= r_gamma) are V'; the nearest outside are the four
    # diagonal ones at sqrt(2): (4.5, 4.5) has the lowest index
    assert cell.q_star.tolist() == [4.5, 4.5]
    phi[8, 9] = 1.5  # a strict maximum anywhere wins over nearness
    cell = G.limited_cell(0, [[5.5, 5.5]], phi, grid, 1.0, 0.5)
    assert cell.q_star.tolist() == [9.5, 8.5]


def test_the_lazy_parts_do_not_see_later_changes_of_the_callers_array():
    grid = GridSpec(10, 10, 0.1)
    phi = np.ones((10, 10))
    cell = G.limited_cell(0, [[0.2, 0.2]], phi, grid, 0.3, 0.5)
    phi[:] = 0.0
    assert cell.error_outer > 0.0 and cell.q_star is not None


@pytest.mark.parametrize(
    'kwargs, match',
    [
        pytest.param(dict(agent=2), 'agent must be an index in', id='agent-range'),
        pytest.param(dict(agent=True), 'agent must be an index in', id='agent-bool'),
        pytest.param(dict(points=[[0.0, np.nan]]), 'points must be finite', id='points-nan'),
        pytest.param(dict(points=[1.0, 2.0]), r'points must be an \(n, 2\)', id='points-shape'),
        pytest.param(dict(phi=np.ones((3, 4))), 'phi must have shape', id='phi-shape'),
        pytest.param(dict(phi=-np.ones((4, 4))), 'phi must be finite and >= 0', id='phi-neg'),
        pytest.param(dict(grid='g'), 'grid must be a GridSpec', id='grid'),
        pytest.param(dict(r_gamma_m=0.0), 'r_gamma_m must be finite and > 0', id='r-gamma'),
        pytest.param(dict(phi_star=-1.0), 'phi_star must be finite and >= 0', id='phi-star'),
        pytest.param(dict(mass_scale=0.0), 'mass_scale must be finite and > 0', id='scale'),
    ],
)
def test_limited_cell_refuses_bad_input(kwargs, match):
    args = dict(
        agent=0,
        points=[[0.1, 0.1], [0.3, 0.3]],
        phi=np.ones((4, 4)),
        grid=GridSpec(4, 4, 0.1),
        r_gamma_m=0.2,
        phi_star=0.1,
        mass_scale=1.0,
    )
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        G.limited_cell(**args)
