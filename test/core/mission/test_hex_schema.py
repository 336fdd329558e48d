"""The chapter 5 section of the mission file (hex): every branch of _check_hex with its message,
a few of the keys' own ranges, and what resolve fills in (the default bases)."""

import pytest

from coopsearch_agent.core.mission.schema import MissionError, parse_mission, to_dict
from coopsearch_agent.core.mission.world import resolve

BASE = {'hex': {'enabled': True}, 'sensor': {'footprint': 1}, 'belief': {'scenario': 1}}


def _with(**sections) -> dict:
    raw = {k: dict(v) for k, v in BASE.items()}
    for key, value in sections.items():
        raw[key] = {**raw.get(key, {}), **value}
    return raw


def _message(raw) -> str:
    with pytest.raises(MissionError) as info:
        parse_mission(raw)
    return str(info.value)


REFUSED = [
    pytest.param(
        _with(
            coverage={'service_count': 1},
            belief={'scenario': 7},
            record={'belief_every': 1},
        ),
        'hex.enabled: a chapter 5 mission has no service team; coverage.service_count must be '
        '0, got 1',
        id='service-team',
    ),
    pytest.param(
        _with(sensor={'model': 'range', 'range_m': 3.0}),
        "sensor.model: a chapter 5 mission senses one cell for targets of unknown number "
        "(L1948) with the DP (5-7); must be 'bernoulli', got 'range'",
        id='sensor-model',
    ),
    pytest.param(
        # scenario 2 has square footprints, so the chapter 5 rule is the one that refuses
        _with(sensor={'footprint': 2}, belief={'scenario': 2}),
        'sensor.footprint: a chapter 5 mission senses one cell for targets of unknown number '
        '(L1948) with the DP (5-7); must be 1, got 2',
        id='footprint',
    ),
    pytest.param(
        _with(belief={'scenario': 2}),
        'belief.scenario: a chapter 5 mission senses one cell for targets of unknown number '
        '(L1948) with the DP (5-7); must be 1, got 2',
        id='scenario',
    ),
    pytest.param(
        _with(planner={'kind': 'greedy'}),
        "planner.kind: a chapter 5 mission senses one cell for targets of unknown number "
        "(L1948) with the DP (5-7); must be 'dp', got 'greedy'",
        id='planner-kind',
    ),
    pytest.param(
        _with(planner={'T': 9}),
        'planner.T: a chapter 5 decision enumerates 3^T sequences; must be in [1, 8], got 9',
        id='horizon',
    ),
    pytest.param(
        _with(agents={'start': [[1, 1, 0], [2, 1, 0], [3, 1, 0]]}),
        'agents.start: chapter 5 agents start at their bases; give hex.bases instead',
        id='start-poses',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'bases': [[0, 0], [1, 0], [40, 0]]}),
        'hex.bases[2]: cell [40, 0] must lie in the grid, col in [0, 39], row in [0, 39]',
        id='base-off-grid',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'obstacles': [[3, -1]]}),
        'hex.obstacles[0]: cell [3, -1] must lie in the grid, col in [0, 39], row in [0, 39]',
        id='obstacle-off-grid',
    ),
    pytest.param(
        _with(targets={'count': 1, 'positions': [[0, 40]]}),
        'targets.positions[0]: cell [0, 40] must lie in the grid, col in [0, 39], row in [0, 39]',
        id='target-off-grid',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'bases': [[0, 0], [1, 0]]}),
        'hex.bases: 2 given for agents.count = 3',
        id='base-count',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'bases': [[0, 0], [1, 0], [0, 0]]}),
        'hex.bases: one cell per agent, got [(0, 0), (1, 0), (0, 0)]',
        id='base-shared',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'bases': [[0, 0], [1, 0], [2, 0]], 'obstacles': [[1, 0]]}),
        'hex.obstacles: a base cell cannot be an obstacle',
        id='base-obstacle',
    ),
    pytest.param(
        _with(grid={'width': 2, 'height': 5}, targets={'region_size': 2}),
        'agents.count: the default bases are adjacent cells of the first row; must be in '
        '[1, grid.width = 2], got 3',
        id='default-bases-too-wide',
    ),
    pytest.param(
        _with(targets={'count': 2, 'positions': [[4, 4], [4, 4]], 'regions': []}),
        'targets.positions: the targets must be in distinct cells',
        id='targets-shared',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'comm_constraint': 'all'}),
        "hex.comm_constraint: 'all' needs a radio range; hex.comm_range must be > 0",
        id='constraint-without-range',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'w_e': 0, 'w_c': 0}),
        'hex.w_e: the DP needs a weight; hex.w_e and hex.w_c are both 0',
        id='no-dp-weight',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'vor_w_e': 0, 'vor_w_f': 0}),
        'hex.vor_w_f: the partition needs a cost; hex.vor_w_e and hex.vor_w_f are both 0',
        id='no-partition-cost',
    ),
    pytest.param(
        _with(planner={'T': 4}, hex={'enabled': True, 'region_actions': 3}),
        'hex.region_actions: a 4-step plan must fit in the limited range (E33); must be 0 or '
        '>= planner.T = 4, got 3',
        id='region-shorter-than-horizon',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'action_model': 'B'}),
        "hex.fuel_estimate: 'visited' (the default) walks the plan back with turns on the spot "
        "(action model A); with hex.action_model 'B' set it to 'exact' or 'approximate'",
        id='visited-needs-model-a',
    ),
    # the keys' own ranges and choices
    pytest.param(
        _with(hex={'enabled': True, 'fuel_estimate': 'guess'}),
        "hex.fuel_estimate: must be one of ['exact', 'approximate', 'visited'], got 'guess'",
        id='fuel-estimate',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'structure': 'maze'}),
        "hex.structure: must be one of ['open', 'scattered', 'rooms', 'cells'], got 'maze'",
        id='structure',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'obstacle_fraction': 0.5}),
        'hex.obstacle_fraction: must be in [0, 0.5), got 0.5',
        id='fraction',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'mu': 1}),
        'hex.mu: must be in (0, 1), got 1.0',
        id='mu',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'eta': 0.99}),
        'hex.eta: must be in [1, 2], got 0.99',
        id='eta',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'refuel_steps': 0}),
        'hex.refuel_steps: must be in [1, 1000], got 0',
        id='refuel-steps',
    ),
    pytest.param(
        _with(hex={'enabled': True, 'bases': [[0.5, 0]]}),
        'hex.bases[0]: cells must be integers [col, row], got [0.5, 0]',
        id='base-not-integer',
    ),
]


@pytest.mark.parametrize('raw, expected', REFUSED)
def test_refused(raw, expected):
    assert _message(raw) == expected


def test_the_checks_are_off_when_hex_is_not_enabled():
    """A search mission keeps its own rules: footprint 2, scenario 7, start poses."""
    parse_mission({'hex': {'bases': [[0, 0]]}, 'agents': {'start': [[1, 1, 0]], 'count': 1}})


def test_a_valid_chapter_5_mission_and_its_edges():
    parse_mission(BASE)
    parse_mission(_with(planner={'T': 8}, hex={'enabled': True, 'region_actions': 0}))
    parse_mission(_with(hex={'enabled': True, 'comm_constraint': 'any', 'comm_range': 20}))
    parse_mission(_with(grid={'width': 3, 'height': 5}, targets={'region_size': 2}))


def test_resolve_fills_the_default_corner_bases_and_nothing_else():
    m = parse_mission(_with(agents={'count': 4}))
    r = resolve(m)
    assert r.hex.bases == ((0, 0), (1, 0), (2, 0), (3, 0))
    assert r.targets.regions == () and r.agents.start == ()
    changed = {k for k in to_dict(m) if to_dict(m)[k] != to_dict(r)[k]}
    assert changed == {'hex'}
    assert resolve(r) == r  # idempotent


def test_resolve_keeps_given_bases():
    bases = [[5, 5], [6, 5], [7, 5]]
    r = resolve(parse_mission(_with(hex={'enabled': True, 'bases': bases})))
    assert r.hex.bases == tuple(tuple(b) for b in bases)


def test_resolve_refuses_an_obstacle_on_a_default_base():
    m = parse_mission(_with(hex={'enabled': True, 'obstacles': [[2, 0]]}))
    with pytest.raises(MissionError, match='hex.obstacles: a base cell cannot be an obstacle'):
        resolve(m)


def test_resolve_of_a_search_mission_draws_regions_and_poses_as_before():
    """The chapter 3 path is unchanged: regions from [seed, 1], poses along the south edge."""
    r = resolve(parse_mission({'seed': 4, 'agents': {'count': 2}}))
    assert len(r.targets.regions) == 3
    assert r.agents.start == ((10.0, 0.5, 2), (30.0, 0.5, 2))
    assert r.hex.bases == ()
