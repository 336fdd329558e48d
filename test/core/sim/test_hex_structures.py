"""The obstacle truth of chapter 5 (coopsearch_sim.core.hex_structures): open, scattered, rooms,
cells; bases free, every free cell reachable, scattered layouts fixed by structure_seed.

The oracle is independent of the grid module: neighbours are the cells whose centres (odd rows
shifted half a cell east, rows sqrt(3)/2 apart) are exactly one centre spacing away, and
connectivity is a plain breadth-first search."""

import functools
import math
from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopsearch_agent.core.hex.grid import HexGrid
from coopsearch_agent.core.mission.schema import MissionError, parse_mission
from coopsearch_sim.core.hex_structures import (
    CORRIDOR_ROWS,
    hex_truth_layout,
    rooms_mask,
    scattered_mask,
)

# ---- the oracle -------------------------------------------------------------------------------


@functools.cache
def oracle_neighbours(width, height):
    """{cell: [cells one centre spacing away]} from the centres' geometry alone (candidates
    within one row and one column, which every neighbour is)."""

    def xy(col, row):
        return (col + 0.5 * (row % 2), row * math.sqrt(3) / 2)

    out = {}
    for row in range(height):
        for col in range(width):
            out[row * width + col] = [
                r * width + c
                for r in range(max(0, row - 1), min(height, row + 2))
                for c in range(max(0, col - 1), min(width, col + 2))
                if abs(math.dist(xy(col, row), xy(c, r)) - 1.0) < 1e-9
            ]
    return out


def oracle_reachable(width, height, blocked, sources):
    """Free cells reachable from ``sources`` by steps between neighbouring free cells."""
    nb = oracle_neighbours(width, height)
    seen = {int(s) for s in sources if not blocked[s]}
    todo = deque(seen)
    while todo:
        a = todo.popleft()
        for b in nb[a]:
            if not blocked[b] and b not in seen:
                seen.add(b)
                todo.append(b)
    return seen


def oracle_connected(width, height, blocked):
    free = [c for c in range(width * height) if not blocked[c]]
    return not free or len(oracle_reachable(width, height, blocked, free[:1])) == len(free)


def hex_mission(width=12, height=10, agents=3, seed=0, **hx):
    return parse_mission(
        {
            'seed': seed,
            'grid': {'width': width, 'height': height},
            'targets': {'count': 1, 'region_size': 1},
            'agents': {'count': agents},
            'sensor': {'footprint': 1},
            'belief': {'scenario': 1},
            'hex': {'enabled': True, **hx},
        }
    )


def test_oracle_neighbours_are_six_inside_and_fewer_at_the_edge():
    nb = oracle_neighbours(5, 4)
    assert len(nb[1 * 5 + 2]) == 6
    assert len(nb[0]) == 2  # the south-west corner of an even row: east and north-east
    assert all(a in nb[b] for a in nb for b in nb[a])


# ---- the structures ---------------------------------------------------------------------------


def test_open_has_no_obstacle_and_default_corner_bases():
    lay = hex_truth_layout(hex_mission())
    assert not lay.blocked.any()
    assert lay.bases.tolist() == [0, 1, 2]  # first row, columns 0..n-1 (resolve's default)
    assert not lay.blocked.flags.writeable and not lay.bases.flags.writeable


def test_given_bases_and_cells_obstacles_are_used():
    lay = hex_truth_layout(
        hex_mission(structure='cells', obstacles=[[4, 4], [5, 4]], bases=[[1, 1], [2, 2], [3, 3]])
    )
    assert np.flatnonzero(lay.blocked).tolist() == [4 * 12 + 4, 4 * 12 + 5]
    assert lay.bases.tolist() == [1 * 12 + 1, 2 * 12 + 2, 3 * 12 + 3]


@pytest.mark.parametrize('structure', ['open', 'scattered', 'rooms'])
def test_extra_obstacles_are_always_added(structure):
    plain = hex_truth_layout(hex_mission(30, 30, structure=structure))
    extra = hex_truth_layout(hex_mission(30, 30, structure=structure, obstacles=[[15, 15]]))
    want = plain.blocked.copy()
    want[15 * 30 + 15] = True
    np.testing.assert_array_equal(extra.blocked, want)


@settings(max_examples=25, deadline=None)
@given(
    width=st.integers(3, 16),
    height=st.integers(2, 14),
    fraction=st.sampled_from([0.0, 0.05, 0.1, 0.2, 0.3, 0.45]),
    structure_seed=st.integers(0, 2**32 - 1),
    agents=st.integers(1, 3),
)
def test_scattered_fraction_bases_and_connectivity(
    width, height, fraction, structure_seed, agents
):
    m = hex_mission(
        width,
        height,
        agents,
        structure='scattered',
        obstacle_fraction=fraction,
        structure_seed=structure_seed,
    )
    try:
        lay = hex_truth_layout(m)
    except MissionError as err:  # a dense layout that cannot stay connected is refused, named
        assert str(err).startswith('hex.obstacle_fraction: only ')
        assert fraction >= 0.2
        return
    n = width * height
    assert lay.blocked.sum() == math.floor(fraction * n + 0.5)
    assert not lay.blocked[lay.bases].any()
    assert oracle_connected(width, height, lay.blocked)


def test_scattered_is_the_first_cells_of_one_permutation_when_nothing_is_skipped():
    """The uniform draw: the first k non-base cells of default_rng(structure_seed)'s
    permutation, whenever those leave the free cells connected."""
    checked = 0
    for structure_seed in range(20):
        lay = hex_truth_layout(
            hex_mission(30, 30, structure='scattered', structure_seed=structure_seed)
        )
        first = np.random.default_rng(structure_seed).permutation(np.arange(3, 900))[:90]
        plain = np.zeros(900, bool)
        plain[first] = True
        if oracle_connected(30, 30, plain):
            np.testing.assert_array_equal(lay.blocked, plain)
            checked += 1
    assert checked >= 15  # 10 % obstacles rarely cut a 30 x 30 grid


def test_scattered_is_fixed_by_structure_seed_not_by_the_mission_seed():
    a = hex_truth_layout(hex_mission(20, 20, seed=1, structure='scattered', structure_seed=7))
    b = hex_truth_layout(hex_mission(20, 20, seed=2, structure='scattered', structure_seed=7))
    c = hex_truth_layout(hex_mission(20, 20, seed=1, structure='scattered', structure_seed=8))
    np.testing.assert_array_equal(a.blocked, b.blocked)
    assert (a.blocked != c.blocked).any()


def test_scattered_repair_on_one_row_blocks_only_the_far_end():
    """On a single row every interior obstacle cuts the row: whatever the permutation, the only
    connected layout with two obstacles and the base at column 0 blocks the last two cells."""
    for structure_seed in range(10):
        lay = hex_truth_layout(
            hex_mission(
                8,
                1,
                1,
                structure='scattered',
                obstacle_fraction=0.25,
                structure_seed=structure_seed,
            )
        )
        assert np.flatnonzero(lay.blocked).tolist() == [6, 7]


def test_scattered_mask_validates_its_arguments():
    g = HexGrid(4, 4)
    with pytest.raises(ValueError, match=r'fraction must be in \[0, 1\)'):
        scattered_mask(g, 1.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match='rng must be a numpy.random.Generator'):
        scattered_mask(g, 0.1, 0)


def wall_lines(width, height, blocked):
    """Rows and columns at least half blocked (the walls of 'rooms')."""
    b = blocked.reshape(height, width)
    rows = [r for r in range(height) if b[r].mean() >= 0.5]
    cols = [c for c in range(width) if b[:, c].mean() >= 0.5]
    return rows, cols


@pytest.mark.parametrize('size', [(20, 20), (30, 30), (40, 25), (16, 33)])
def test_rooms_walls_have_gaps_and_split_the_grid_without_them(size):
    width, height = size
    lay = hex_truth_layout(hex_mission(width, height, structure='rooms'))
    assert oracle_connected(width, height, lay.blocked)
    rows, cols = wall_lines(width, height, lay.blocked)
    assert rows and cols
    b = lay.blocked.reshape(height, width)
    for r in rows:
        gaps = ~b[r]
        assert 0 < gaps.sum() < width
        closed = b.copy()
        closed[r] = True
        assert not oracle_connected(width, height, closed.reshape(-1)), f'row {r}'
    for c in cols:
        gaps = ~b[:, c]
        assert 0 < gaps.sum() < height
        closed = b.copy()
        closed[:, c] = True
        assert not oracle_connected(width, height, closed.reshape(-1)), f'column {c}'


def count_rooms(width, height):
    """Free regions once every wall line's gaps are closed."""
    closed = rooms_mask(HexGrid(width, height)).reshape(height, width).copy()
    rows, cols = wall_lines(width, height, closed.reshape(-1))
    closed[rows] = True
    closed[:, cols] = True
    closed = closed.reshape(-1)
    left, regions = set(np.flatnonzero(~closed).tolist()), 0
    while left:
        left -= oracle_reachable(width, height, closed, [min(left)])
        regions += 1
    return regions, len(rows), len(cols)


def test_rooms_scale_with_the_grid():
    small, mid, large = count_rooms(20, 20), count_rooms(30, 30), count_rooms(50, 50)
    assert small[0] < mid[0] < large[0]
    assert small[1] < mid[1] < large[1] and small[2] < mid[2] < large[2]
    # two wall rows per corridor: 2 x 2 rooms, 3 x 3 rooms, 5 x 5 rooms
    assert (small[1], small[2]) == (2, 1)
    assert (mid[1], mid[2]) == (4, 2)
    # corridors of CORRIDOR_ROWS free rows between their two wall rows
    rows, _ = wall_lines(30, 30, rooms_mask(HexGrid(30, 30)))
    assert rows[1] - rows[0] == CORRIDOR_ROWS + 1


def test_rooms_on_a_tiny_grid_are_open():
    assert not rooms_mask(HexGrid(6, 4)).any()


def test_rooms_never_wall_a_base():
    """Twelve default bases run along the first row across the wall column at col 10."""
    assert rooms_mask(HexGrid(30, 30))[10]
    lay = hex_truth_layout(hex_mission(30, 30, 12, structure='rooms'))
    assert lay.bases.tolist() == list(range(12))
    assert not lay.blocked[lay.bases].any()
    assert oracle_connected(30, 30, lay.blocked)


@pytest.mark.parametrize(
    'hx, match',
    [
        pytest.param(
            # a ring of six around (5, 5) (an odd row): the cell inside is cut off
            {
                'structure': 'cells',
                'obstacles': [[4, 5], [6, 5], [5, 6], [6, 6], [5, 4], [6, 4]],
            },
            r"hex.obstacles: with hex.structure = 'cells' the obstacles cut 1 free cells off "
            r'from the bases \(the first at \[5, 5\]\)',
            id='enclosed-cell',
        ),
        pytest.param(
            {'structure': 'open', 'obstacles': [[c, 3] for c in range(12)]},
            r"hex.obstacles: with hex.structure = 'open' the obstacles cut 72 free cells",
            id='wall-across',
        ),
        pytest.param(
            {'structure': 'scattered', 'obstacle_fraction': 0.45},
            r'hex.obstacle_fraction: only 0 of the 1 scattered obstacles fit',
            id='no-room-for-scattered',
        ),
    ],
)
def test_refused_layouts_name_the_key(hx, match):
    width = 3 if hx['structure'] == 'scattered' else 12
    height = 1 if hx['structure'] == 'scattered' else 10
    with pytest.raises(MissionError, match=match):
        hex_truth_layout(hex_mission(width, height, 3, **hx))


def test_enclosed_cell_oracle_agrees():
    """The ring of the refused table row does enclose (5, 5), by the oracle."""
    blocked = np.zeros(120, bool)
    for c, r in [[4, 5], [6, 5], [5, 6], [6, 6], [5, 4], [6, 4]]:
        blocked[r * 12 + c] = True
    assert 5 * 12 + 5 not in oracle_reachable(12, 10, blocked, [0])


def test_a_search_mission_has_no_hex_layout():
    m = parse_mission({'grid': {'width': 12, 'height': 10}})
    with pytest.raises(ValueError, match='hex.enabled = true'):
        hex_truth_layout(m)
