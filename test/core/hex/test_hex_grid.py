"""The hex grid, the successor tables of both action models and the (5-12) digraph.

Geometry is checked against the cell centres themselves (unit spacing, 60 h degrees), the
tables against the Appendix A3 step function of ``hex_oracle``, and turn-rate distances
against a heap Dijkstra, csgraph on the oracle's explicit digraph and a brute-force
enumeration of every action sequence (spec 2.7).
"""

import math
from collections import deque

import numpy as np
import pytest
import scipy.sparse as sp
from core.hex import hex_oracle as O
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal
from scipy.sparse import csgraph

from coopsearch_agent.core.hex import graph as G
from coopsearch_agent.core.hex import partition as P
from coopsearch_agent.core.hex.grid import N_HEADINGS, HexGrid, check_grid, state

HYP = settings(max_examples=100, deadline=None)


@st.composite
def maps(draw, max_side=6, max_fraction=0.3):
    """A small grid and a random blocked map (a numpy Generator seeded by hypothesis)."""
    width, height = draw(st.integers(1, max_side)), draw(st.integers(1, max_side))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    blocked = rng.random(width * height) < draw(st.floats(0.0, max_fraction))
    return HexGrid(width, height), blocked, rng


def free_state(rng, grid, blocked):
    cells = np.flatnonzero(~blocked)
    return int(rng.choice(cells)) * N_HEADINGS + int(rng.integers(N_HEADINGS))


# ----------------------------------------------------------------------------- the grid


@pytest.mark.parametrize('size', [(1, 1), (5, 4), (7, 8), (30, 30)], ids=str)
def test_neighbours_are_one_spacing_away_at_60_h_degrees(size):
    grid = HexGrid(*size)
    xy = grid.centres()
    nb = grid.neighbours()
    for h in range(N_HEADINGS):
        ok = nb[:, h] >= 0
        d = xy[nb[ok, h]] - xy[ok]
        assert_allclose(np.hypot(d[:, 0], d[:, 1]), 1.0, rtol=0, atol=1e-12)
        angle = np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 360.0
        assert_allclose(angle, 60.0 * h, rtol=0, atol=1e-9)
    # -1 exactly where the centre one spacing away is not a cell (the oracle's geometry)
    table = O.neighbour_table(*size)
    want = np.array(
        [
            [table[(c, h)] if table[(c, h)] is not None else -1 for h in range(6)]
            for c in range(grid.n_cells)
        ]
    )
    assert_array_equal(nb, want)


def test_interior_cells_have_six_distinct_neighbours():
    grid = HexGrid(9, 9)
    nb = grid.neighbours()
    interior = grid.index(4, np.array([3, 4]))
    for c in interior:
        assert np.unique(nb[c]).size == 6 and np.all(nb[c] >= 0)


@pytest.mark.parametrize('size', [(1, 6), (6, 1), (5, 7), (12, 9)], ids=str)
def test_neighbours_are_reciprocal(size):
    grid = HexGrid(*size)
    nb = grid.neighbours()
    for h in range(N_HEADINGS):
        ok = nb[:, h] >= 0
        assert_array_equal(nb[nb[ok, h], (h + 3) % 6], np.flatnonzero(ok))


def test_axial_and_index_round_trip():
    grid = HexGrid(11, 8)
    cells = np.arange(grid.n_cells)
    col, row = grid.col_row(cells)
    assert_array_equal(grid.index(col, row), cells)
    q, r = grid.axial(cells)
    assert_array_equal(r, row)
    assert_array_equal(q + (r - (r & 1)) // 2, col)  # odd-r back to offset
    assert np.unique(np.column_stack([q, r]), axis=0).shape[0] == grid.n_cells


def _bfs_moves(nb, start):
    depth = np.full(nb.shape[0], -1)
    depth[start] = 0
    queue = deque([start])
    while queue:
        c = queue.popleft()
        for n in nb[c]:
            if n >= 0 and depth[n] < 0:
                depth[n] = depth[c] + 1
                queue.append(n)
    return depth


@pytest.mark.parametrize('size', [(1, 7), (7, 1), (6, 9), (13, 10)], ids=str)
def test_hex_distance_is_the_breadth_first_number_of_moves(size):
    grid = HexGrid(*size)
    nb = grid.neighbours()
    cells = np.arange(grid.n_cells)
    for a in range(0, grid.n_cells, max(1, grid.n_cells // 7)):
        assert_array_equal(grid.hex_distance(a, cells), _bfs_moves(nb, a))


def test_map_xy_is_the_centre_plus_half_a_cell_scaled():
    grid = HexGrid(4, 3)
    cells = np.arange(grid.n_cells)
    assert_allclose(grid.map_xy(cells, 2.5), (grid.centres() + 0.5) * 2.5, rtol=0, atol=1e-12)
    assert grid.map_xy(5, 1.0).shape == (1, 2)
    assert np.all(grid.map_xy(cells, 1.0) > 0)


@pytest.mark.parametrize(
    'width, height',
    [
        pytest.param(0, 3, id='zero'),
        pytest.param(3, -1, id='negative'),
        pytest.param(2.0, 3, id='float'),
        pytest.param(True, 3, id='bool'),
    ],
)
def test_check_grid_rejects(width, height):
    with pytest.raises(ValueError, match='must be a positive integer'):
        check_grid(width, height)


# ----------------------------------------------------------------------------- transitions


@HYP
@given(maps(), st.sampled_from(['A', 'B']))
def test_transitions_are_the_step_function(m, model):
    grid, blocked, _ = m
    succ = G.transitions(grid, blocked, model)
    hexmap = O.Hex(grid.width, grid.height, blocked)
    for s in range(grid.n_states):
        for a, action in enumerate(O.ACTIONS[model]):
            t, _ = hexmap.step(s, action, model)
            assert succ[s, a] == (G.NO_STATE if t is None else t), (s, a)


def test_action_models_as_in_the_spec():
    assert G.action_model('A').cost == (1.0, 0.5, 0.5)
    assert G.action_model('B').cost == (1.0, 1.5, 1.5)
    with pytest.raises(ValueError, match='model must be one of'):
        G.action_model('C')


# ----------------------------------------------------------------------------- oracles themselves


@pytest.mark.parametrize('model, behind', [('A', 2.5), ('B', 7.5)])
def test_oracle_cell_directly_behind(model, behind):
    """Spec 2.1: in open space the cell behind costs 2.5 (A: three turns, a move), 7.5 (B)."""
    hexmap = O.Hex(9, 9, np.zeros(81, dtype=bool))
    start = state(4 * 9 + 4, 0)
    d = O.cell_min(O.heap_dijkstra(hexmap.edges(model), 6 * 81, [start]))
    assert d[4 * 9 + 3] == behind  # west of the centre cell, the agent facing east
    assert d[4 * 9 + 5] == 1.0 and d[4 * 9 + 4] == 0.0


@pytest.mark.parametrize('model, max_len', [('A', 7), ('B', 5)])
def test_oracle_heap_dijkstra_equals_brute_force(model, max_len):
    hexmap = O.Hex(5, 5, np.array([0] * 12 + [1] + [0] * 12, dtype=bool))
    start = state(1, 1)
    dist = O.heap_dijkstra(hexmap.edges(model), 150, [start])
    brute = O.brute_force(hexmap, model, start, max_len)
    bound = 0.5 * max_len if model == 'A' else 1.0 * max_len  # least c_o per action
    checked = [s for s in range(150) if dist[s] <= bound]
    assert len(checked) > 20
    assert all(brute[s] == dist[s] for s in checked)
    assert all(brute[s] >= dist[s] for s in brute)


# ----------------------------------------------------------------------------- distances


@HYP
@given(maps(max_side=5), st.sampled_from(['A', 'B']), st.data())
def test_turn_rate_distance_oracle_triangle(m, model, data):
    """Production == heap Dijkstra == csgraph on the oracle's explicit digraph == enumeration."""
    grid, blocked, rng = m
    if blocked.all():
        return
    start = free_state(rng, grid, blocked)
    hexmap = O.Hex(grid.width, grid.height, blocked)
    edges = hexmap.edges(model)
    heap = np.array(O.heap_dijkstra(edges, grid.n_states, [start]))
    explicit = sp.csr_matrix(
        ([c for *_, c in edges], ([s for s, *_ in edges], [t for _, t, _ in edges])),
        shape=(grid.n_states, grid.n_states),
    )
    assert_array_equal(csgraph.dijkstra(explicit, indices=start), heap)
    ours = csgraph.dijkstra(G.state_graph(grid, blocked, model), indices=start)
    assert_array_equal(ours, heap)
    max_len = 6 if model == 'A' else 4
    brute = O.brute_force(hexmap, model, start, max_len)
    bound = (0.5 if model == 'A' else 1.0) * max_len
    for s in np.flatnonzero(heap <= bound):
        assert brute[s] == heap[s]
    d = P.turn_distances(grid, blocked, start, model)
    assert_array_equal(d, O.cell_min(list(heap)))
    assert d[start // 6] == 0.0 and np.all(d >= 0) and np.all(np.isinf(d[blocked]))


@pytest.mark.parametrize('model, behind', [('A', 2.5), ('B', 7.5)])
def test_cell_directly_behind_in_open_space(model, behind):
    grid = HexGrid(9, 9)
    d = P.turn_distances(grid, np.zeros(81, dtype=bool), state(grid.index(4, 4), 0), model)
    assert d[grid.index(3, 4)] == behind


@HYP
@given(maps(max_side=5), st.sampled_from(['A', 'B']), st.data())
def test_weighted_costs_are_5_12(m, model, data):
    grid, blocked, rng = m
    zeta = rng.integers(0, 9, grid.n_cells) / 8.0  # dyadic: sums exact, ties kept
    w_e, w_f = data.draw(st.sampled_from([(0.0, 1.0), (1.0, 1.0), (0.5, 2.0), (1.0, 0.0)]))
    edges = O.Hex(grid.width, grid.height, blocked).edges(model, zeta, w_e, w_f)
    want = sp.csr_matrix(
        ([c for *_, c in edges], ([s for s, *_ in edges], [t for _, t, _ in edges])),
        shape=(grid.n_states, grid.n_states),
    )
    want.sort_indices()
    got = G.state_graph(grid, blocked, model, zeta, w_e, w_f)
    assert got.nnz == len(edges)  # every edge present, the zero-cost ones too
    assert_array_equal(got.indptr, want.indptr)
    assert_array_equal(got.indices, want.indices)
    assert_array_equal(got.data, want.data)
    assert np.all(got.data >= 0)


def test_zero_cost_edges_are_edges():
    """w_f = 0 on cells with zeta = 0: the edges cost 0 and csgraph must still use them."""
    grid = HexGrid(6, 1)
    zeta = np.zeros(6)
    zeta[4:] = 1.0
    g = G.state_graph(grid, np.zeros(6, dtype=bool), 'A', zeta, w_e=1.0, w_f=0.0)
    assert np.count_nonzero(g.data == 0.0) > 0
    d = csgraph.dijkstra(g, indices=state(0, 0)).reshape(6, 6).min(axis=1)
    assert_array_equal(d, [0.0, 0.0, 0.0, 0.0, 0.5, 1.5])
    # the pitfall this guards against: dropping explicit zeros removes those edges
    pruned = g.copy()
    pruned.eliminate_zeros()
    assert np.isinf(csgraph.dijkstra(pruned, indices=state(0, 0))[state(1, 0)])


def test_a_rotation_pays_its_own_cell():
    grid = HexGrid(2, 1)
    zeta = np.array([0.25, 4.0])
    g = G.state_graph(grid, np.zeros(2, dtype=bool), 'A', zeta, w_e=1.0, w_f=1.0)
    assert g[state(0, 0), state(0, 1)] == 0.25 + 0.5  # L in cell 0
    assert g[state(0, 0), state(1, 0)] == (0.25 + 4.0) / 2 + 1.0  # F into cell 1
    assert g[state(1, 3), state(1, 2)] == 4.0 + 0.5  # R in cell 1


def test_graph_arrays_are_read_only_and_shared_structure_is_canonical():
    graph = G.hex_graph(HexGrid(4, 4), np.zeros(16, dtype=bool), 'B')
    for a in (graph.succ, graph.src, graph.dst, graph.c_o, graph.indptr, graph.blocked):
        assert not a.flags.writeable
    m = graph.matrix(graph.c_o)
    assert m.has_canonical_format
    for s in range(graph.grid.n_states):  # every edge listed once as an in-edge
        e = graph.in_edges[s][graph.in_edges[s] >= 0]
        assert np.all(graph.dst[e] == s)
    assert np.sort(graph.in_edges[graph.in_edges >= 0]).tolist() == list(range(graph.n_edges))
    assert_array_equal(graph.reverse_c_o.toarray(), m.toarray().T)


BAD_COSTS = [
    pytest.param({'w_e': -1.0, 'zeta': np.zeros(6)}, 'w_e must be', id='w_e-negative'),
    pytest.param({'w_f': math.nan}, 'w_f must be', id='w_f-nan'),
    pytest.param({'w_f': 'x'}, 'w_f must be', id='w_f-text'),
    pytest.param({'w_e': 0.0, 'w_f': 0.0}, 'at least one', id='both-zero'),
    pytest.param({'w_e': 1.0}, 'zeta: needed', id='zeta-missing'),
    pytest.param({'w_e': 1.0, 'zeta': np.zeros(5)}, 'zeta must have shape', id='zeta-shape'),
    pytest.param({'w_e': 1.0, 'zeta': -np.ones(6)}, 'finite and >= 0', id='zeta-negative'),
    pytest.param({'zeta': np.full(6, np.inf)}, 'finite and >= 0', id='zeta-inf-unused'),
]


@pytest.mark.parametrize('kwargs, match', BAD_COSTS)
def test_state_graph_rejects(kwargs, match):
    with pytest.raises(ValueError, match=match):
        G.state_graph(HexGrid(3, 2), np.zeros(6, dtype=bool), 'A', **kwargs)


def test_a_prebuilt_graph_must_fit():
    grid = HexGrid(3, 2)
    graph = G.hex_graph(grid, np.zeros(6, dtype=bool), 'A')
    other = np.zeros(6, dtype=bool)
    other[2] = True
    with pytest.raises(ValueError, match='another blocked map'):
        G.state_graph(grid, other, 'A', graph=graph)
    with pytest.raises(ValueError, match='was built for'):
        G.state_graph(grid, None, 'B', graph=graph)
    with pytest.raises(ValueError, match='was built for'):
        G.state_graph(HexGrid(2, 3), None, 'A', graph=graph)
    with pytest.raises(ValueError, match='must be a HexGraph'):
        G.state_graph(grid, None, 'A', graph='graph')
    with pytest.raises(ValueError, match='blocked: needed'):
        G.state_graph(grid, None, 'A')
    same = G.state_graph(grid, None, 'A', graph=graph)
    assert_array_equal(same.toarray(), G.state_graph(grid, other * False, 'A').toarray())
