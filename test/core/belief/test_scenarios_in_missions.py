"""Every chapter 2 scenario is selectable from a mission and runs end to end with the same
cores the nodes use; sensors emulated by the simulator fit the agents' models."""

import pathlib
import re

import numpy as np
import pytest
import yaml

from coopsearch_agent.core import sensors
from coopsearch_agent.core.belief.base import CATEGORICAL, KNOWN_NUMBER
from coopsearch_agent.core.belief.priors import build_priors
from coopsearch_agent.core.belief.scenario import Belief
from coopsearch_agent.core.mission.schema import MissionError, parse_mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.types import Found
from coopsearch_sim.core.truth import Scoreboard
from coopsearch_sim.core.world import MissionSim, MissionState

REPO = pathlib.Path(__file__).resolve().parents[3]

CONFUSION = [[0.9, 0.05, 0.05], [0.1, 0.85, 0.05], [0.1, 0.05, 0.85]]


def mission(scenario, **over):
    raw = {
        'seed': 4,
        'steps': 30,
        'grid': {'width': 16, 'height': 16},
        'targets': {'count': 2, 'region_size': 5},
        'agents': {'count': 2, 'speed': 2.0},
        'sensor': {'footprint': 1 if scenario in (1, 4, 6, 9) else 2},
        'belief': {'scenario': scenario},
        'planner': {'T': 2},
    }
    if scenario in (4, 5, 9, 10):
        raw['sensor'].update(model='categorical', confusion=CONFUSION)
    if scenario in (9, 10):
        raw['targets']['virtual'] = False
    for k, v in over.items():
        raw[k] = {**raw.get(k, {}), **v}
    return parse_mission(raw)


def check_ending(result, steps):
    """The mission ended when and why the truth says: the declarations are rescored here from
    the true cells, and the last step is the one after the declaration that completed the
    search, or the step limit."""
    truth, found, last = result.truth, result.found, result.records[-1]
    true = [d for d in found if d['target_id'] >= 1 and d['cell'] == truth[d['target_id'] - 1]]
    assert (last.found_true, last.found_false) == (len(true), len(found) - len(true))
    assert {d['true'] for d in true} <= {True}
    known = result.mission.belief.scenario in KNOWN_NUMBER
    needed = [d for d in found if d['target_id'] >= 1] if known else true
    complete = len(needed) == len(truth)
    if complete:
        assert last.state == MissionState.FINISHED
        assert last.step == 1 + max(d['step'] for d in needed) <= steps
    else:
        assert last.state == MissionState.TIMED_OUT and last.step == steps
    assert all(r.state == MissionState.RUNNING for r in result.records[:-1])


@pytest.mark.parametrize('scenario', range(1, 11))
def test_every_scenario_runs_end_to_end(scenario):
    from coopsearch_tools.runner import run_mission

    result = run_mission(mission(scenario))
    check_ending(result, 30)
    agent = result.agents[1]
    p = agent.maps.probabilities()
    assert np.all(np.isfinite(p)) and p.min() >= 0 and p.max() <= 1
    assert agent.applied > 0 and not agent.dropped  # every emulated reading fitted the model
    # readings really change the maps
    assert not np.allclose(p, resolve_priors(scenario))


#: (gamma, epsilon) at the corners of the schema's ranges; a categorical sensor gets the
#: confusion matrix of (2-13) with these detection rates and an exact classification.
DEGENERATE = [
    pytest.param(0.9, 0.0, id='epsilon=0'),
    pytest.param(0.5, 0.0, id='gamma=0.5,epsilon=0'),
    pytest.param(1.0, 0.2, id='gamma=1'),
    pytest.param(1.0, 0.5, id='gamma=1,epsilon=0.5'),
    pytest.param(0.5, 0.5, id='gamma=epsilon=0.5'),
    pytest.param(1.0, 0.0, id='perfect'),
]


def degenerate_mission(scenario, gamma, epsilon):
    sensor = {'gamma': gamma, 'epsilon': epsilon}
    if scenario in CATEGORICAL:
        exact = [[0.5, 0.5], [1.0, 0.0], [0.0, 1.0]]  # false alarms split between the types
        c = sensors.CategoricalSensor.from_detection(gamma, epsilon, exact).confusion
        sensor = {'confusion': c.tolist()}
    raw = {
        'seed': 11,
        'steps': 12,
        'grid': {'width': 10, 'height': 10},
        'targets': {'count': 2, 'region_size': 4},
        'agents': {'count': 2, 'speed': 2.0},
        'sensor': {'footprint': 1 if scenario in (1, 4, 6, 9) else 3, **sensor},
        'belief': {'scenario': scenario},
        'planner': {'T': 2},
    }
    if scenario in CATEGORICAL:
        raw['sensor']['model'] = 'categorical'
    if scenario in (9, 10):
        raw['targets']['virtual'] = False
    return raw


@pytest.mark.parametrize('gamma, epsilon', DEGENERATE)
@pytest.mark.parametrize('scenario', range(1, 11))
def test_degenerate_rates_run_or_are_refused(scenario, gamma, epsilon):
    """A mission at degenerate rates is refused by validation (naming the sensor key) or runs
    to its end, every emulated reading accepted by the agents' models."""
    from coopsearch_tools.runner import run_mission

    raw = degenerate_mission(scenario, gamma, epsilon)
    try:
        m = parse_mission(raw)
    except MissionError as exc:
        # only what the models cannot use may be refused: the perfect detector, the
        # uninformative sensor
        assert gamma == 1.0 and epsilon == 0.0 or gamma <= epsilon, exc
        assert re.match(r'sensor\.(gamma|epsilon|confusion)', str(exc)), exc
        return
    result = run_mission(m)
    check_ending(result, 12)
    for agent in result.agents.values():
        assert agent.applied > 0 and not agent.dropped
        p = agent.maps.probabilities()
        assert np.all(np.isfinite(p)) and p.min() >= 0 and p.max() <= 1


def test_the_demo_in_scenario_8_without_false_alarms_runs():
    """Issue 7's reproduction: the demo with belief.scenario 8 and sensor.epsilon 0 used to
    stop at the first detection (a per-map rule found it impossible for the other maps)."""
    from coopsearch_tools.runner import run_mission

    raw = yaml.safe_load((REPO / 'missions' / 'demo.yaml').read_text())
    raw['belief']['scenario'] = 8
    raw['sensor']['epsilon'] = 0.0
    m = parse_mission(raw)
    result = run_mission(m)
    check_ending(result, m.steps)
    assert sum(r.positives for r in result.records) > 0  # detections happened
    for agent in result.agents.values():
        assert not agent.dropped


def resolve_priors(scenario):
    m = resolve(mission(scenario))
    pri = build_priors(m)
    return pri[0][None] if scenario in (1, 2, 3) else pri


@pytest.mark.parametrize('scenario', [2, 5, 7, 10])
def test_priors_put_each_target_in_its_region(scenario):
    """Regions are (col0, row0, n_cols, n_rows): a tall region must come out tall."""
    m = resolve(
        mission(
            scenario,
            targets={
                'regions': [[1, 2, 3, 6], [10, 0, 4, 2]],
                'virtual': False,
                'prior_mass': 0.8,
            },
        )
    )
    pri = build_priors(m)
    inside = np.zeros((2, 16, 16), bool)
    inside[0, 2:8, 1:4] = True
    inside[1, 0:2, 10:14] = True
    if scenario in (2,):  # one map of independent cells: both regions in it
        assert np.all(pri[0][inside.any(axis=0)] > 0) and np.all(pri[0][~inside.any(axis=0)] == 0)
    elif scenario == 5:  # one map per type
        for k in range(2):
            assert np.all(pri[k][inside[k]] > 0) and np.all(pri[k][~inside[k]] == 0)
    else:  # one map per target, mass prior_mass in its region
        for k in range(2):
            assert pri[k][inside[k]].sum() == pytest.approx(0.8) and pri[k][~inside[k]].sum() == 0


@pytest.mark.parametrize('scenario', [3, 8])
def test_single_sensor_scenarios_get_one_outcome_per_footprint(scenario):
    sim = MissionSim(mission(scenario))
    r = sim.readings[1]
    assert r.whole and r.outcomes.shape == (1,) and r.cells.size >= 1


def test_categorical_readings_report_classes():
    sim = MissionSim(mission(10))
    for _ in range(10):
        sim.advance({1: 1, 2: -1}, {}, [])
    seen = np.concatenate([sim.readings[i].outcomes for i in sim.ids])
    assert seen.max() <= 2 and seen.min() >= 0


def test_range_sensor_is_selectable():
    m = mission(7, sensor={'model': 'range', 'range_m': 3.0, 'gamma': 0.95, 'epsilon': 0.05})
    from coopsearch_tools.runner import run_mission

    result = run_mission(m)
    assert not result.agents[1].dropped


def test_a_wrong_kind_of_reading_is_dropped_not_applied():
    b = Belief(resolve(mission(7)))
    sim = MissionSim(mission(8))
    assert 'does not fit scenario 7' in b.check(sim.readings[1])


@pytest.mark.parametrize(
    'over,match',
    [
        pytest.param(
            {'belief': {'scenario': 6}, 'sensor': {'footprint': 2}},
            r'sensor\.footprint: scenario 6 has a '
            r'single-cell footprint',
            id='single-cell',
        ),
        pytest.param(
            {'belief': {'scenario': 5}},
            r"sensor\.model: scenario 5 has several target types",
            id='needs-cat',
        ),
        pytest.param(
            {'sensor': {'model': 'categorical', 'confusion': CONFUSION}},
            r"'categorical' is for scenarios",
            id='cat-for-single-type',
        ),
        pytest.param(
            {
                'belief': {'scenario': 10},
                'sensor': {'model': 'categorical', 'confusion': CONFUSION},
            },
            r'targets\.virtual: scenario 10',
            id='virtual-with-types',
        ),
        pytest.param(
            {
                'belief': {'scenario': 10},
                'targets': {'virtual': False, 'types': [1, 1]},
                'sensor': {'model': 'categorical', 'confusion': CONFUSION},
            },
            r'types must be distinct',
            id='repeated-types',
        ),
        pytest.param(
            {
                'belief': {'scenario': 5},
                'targets': {'types': [1, 3]},
                'sensor': {'model': 'categorical', 'confusion': CONFUSION},
            },
            r'targets\.types: each must be in \[1, 2\]',
            id='type-range',
        ),
        pytest.param(
            {
                'belief': {'scenario': 5},
                'sensor': {'model': 'categorical', 'confusion': [[0.9, 0.2], [0.1, 0.9]]},
            },
            r'sensor\.confusion\[0\]: a row of the confusion matrix must sum to 1',
            id='confusion-rows',
        ),
        pytest.param(
            {
                'belief': {'scenario': 5},
                'targets': {'types': [1, 1]},
                'sensor': {'model': 'categorical', 'confusion': [[0.4, 0.6], [0.1, 0.9]]},
            },
            r'sensor\.confusion\[0\]\[0\]',
            id='confusion-diagonal',
        ),
        pytest.param(
            {'sensor': {'model': 'range'}},
            r'sensor\.range_m: a .range. sensor needs a range',
            id='range',
        ),
        pytest.param(
            {'belief': {'scenario': 11}}, r'belief\.scenario: must be one of', id='scenario-number'
        ),
    ],
)
def test_scenario_validation_names_the_key(over, match):
    raw = {'grid': {'width': 16, 'height': 16}, 'targets': {'count': 2, 'region_size': 5}}
    for k, v in over.items():
        raw[k] = {**raw.get(k, {}), **v}
    with pytest.raises(MissionError, match=match):
        parse_mission(raw)


def test_scoreboard_known_and_unknown_number():
    known = Scoreboard([5, 9], known_number=True)
    known.declare([Found(1, 5, 0.95, 3, 1), Found(1, 6, 0.95, 3, 2), Found(2, 8, 0.9, 3, 1)])
    assert (known.found_true, known.found_false, known.complete) == (1, 1, True)
    unknown = Scoreboard([5, 9], known_number=False)
    unknown.declare([Found(0, 5, 0.95, 3, 1), Found(0, 7, 0.95, 3, 1), Found(0, 7, 0.96, 4, 2)])
    assert (unknown.found_true, unknown.found_false, unknown.complete) == (1, 1, False)
    unknown.declare([Found(0, 9, 0.91, 5, 2)])
    assert unknown.complete and [d['true'] for d in unknown.as_list()] == [True, True, False]
