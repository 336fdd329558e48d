"""Mission control of launched chapter 4, 5 and 6 missions: ``coopsearch launch`` in the
background, the simulator's services called from this process and through ``coopsearch
mission`` (test_mission_control.py does the same for chapters 2-3).

Per chapter: a mission paused mid-way holds (no step, no clock, no metrics; its watchdog held
past the agents' timeout), resumes, and ends with the files of an uninterrupted ``coopsearch
run`` byte for byte; a recalled one ends RECALLED with every agent home, judged from what this
process received, and its results rebuilt from the bag hold the flight home; an aborted one
ends ABORTED where it stopped, its results the first steps of the uninterrupted run's.  Homes
are what the mission's first messages showed (the starts, the bases); tolerances are the
recall's documented ones (a cell, a step)."""

import csv
import json
import re

import numpy as np
import pytest
import yaml
from system_helpers import Launched, run_cli
from testing_utils import next_domain

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_sim.vorsearch_mission import vorsearch_setup
from coopsearch_tools.results import read_topic

pytestmark = pytest.mark.system

#: Long enough for a silent agent to be declared failed during the pauses below (a watch of
#: WATCH_S plus a `coopsearch mission` call) if the watchdog were not held.
AGENT_TIMEOUT_S = 3.0
WATCH_S = 2.0
DRAIN_S = 1.0

CH4 = {
    'name': 'ch4-control', 'seed': 3, 'steps': 20,
    'grid': {'width': 24, 'height': 24, 'resolution_m': 10.0},
    'targets': {'count': 2, 'region_size': 6},
    'agents': {'count': 2, 'speed': 1.0, 'phi_deg': 45.0, 'n_headings': 8,
               'start': [[0.5, 0.5, 1], [1.5, 0.5, 1]]},
    'sensor': {'gamma': 0.9, 'epsilon': 0.1, 'footprint': 3},
    'planner': {'kind': 'dp', 'T': 3, 'cooperation': 'geometric'},
    'record': {'belief_every': 1},
    'timing': {'agent_timeout_s': AGENT_TIMEOUT_S},
    'coverage': {'service_count': 2, 'kinds': ['double_integrator', 'unicycle'],
                 'sigma_m': 40.0, 'search_start_s': 1.0, 'decision_period_s': 1.0,
                 'duration_s': 6.0, 'metrics_period_s': 0.5,
                 'wmr': {'v_max': 5.0, 'w_max': 3.0, 'substeps': 5}},
}  # fmt: skip
CH5 = {
    'name': 'ch5-control', 'seed': 1, 'steps': 40,
    'grid': {'width': 12, 'height': 10, 'resolution_m': 1.0},
    'targets': {'count': 3, 'region_size': 5},
    'agents': {'count': 3},
    'sensor': {'model': 'bernoulli', 'gamma': 0.9, 'epsilon': 0.1, 'footprint': 1},
    'belief': {'scenario': 1, 'threshold': 0.9},
    'planner': {'kind': 'dp', 'T': 4},
    'timing': {'agent_timeout_s': AGENT_TIMEOUT_S},
    'hex': {'enabled': True, 'structure': 'scattered', 'fuel': 30.0},
}  # fmt: skip
CH6 = {
    'name': 'ch6-control', 'seed': 1,
    'agents': {'count': 3},
    'timing': {'agent_timeout_s': AGENT_TIMEOUT_S},
    # 20 x 20 cells of 0.1 m: E = 0 at 18.6 s, some 190 steps
    'vorsearch': {'enabled': True, 'width_m': 2.0, 'height_m': 2.0, 'cell_m': 0.1,
                  'total': 400.0, 'cap_s': 20.0},
}  # fmt: skip
#: chapter -> (mission, the files of a run and a launch, the metrics topic and type name)
CHAPTERS = {
    'ch4': (CH4, ('steps.csv', 'coverage.csv'), '/metrics/coverage', 'CoverageMetrics'),
    'ch5': (CH5, ('steps.csv', 'agents.csv'), '/metrics/hex', 'HexMetrics'),
    'ch6': (CH6, ('steps.csv', 'agents.csv'), '/metrics/vorsearch', 'VorSearchMetrics'),
}


def mission_file(tmp_path, chapter):
    path = tmp_path / f'{chapter}.yaml'
    path.write_text(yaml.safe_dump(CHAPTERS[chapter][0]))
    return path


def launched(tmp_path, chapter, record):
    import coopsearch_msgs.msg as msgs
    from coopsearch_agent import qos

    _, _, topic, kind = CHAPTERS[chapter]
    watch = {topic: (getattr(msgs, kind), qos.STEP)}
    return Launched(mission_file(tmp_path, chapter), tmp_path / 'launch', record, watch)


@pytest.fixture
def stop_after():
    runs = []
    yield runs.append
    for run in runs:
        run.stop()


@pytest.mark.parametrize('chapter', list(CHAPTERS))
def test_a_paused_mission_holds_and_resumes_to_the_uninterrupted_run(
    chapter, tmp_path, stop_after
):
    _, files, topic, _ = CHAPTERS[chapter]
    run = launched(tmp_path, chapter, record=True)
    stop_after(run)
    held = run.pause_running(min_step=2 if chapter != 'ch6' else 20)
    # What was in flight when the pause was answered may still arrive: every topic has its
    # own writer and /clock is best effort (a loaded run heard /clock 3 steps late).  So the
    # window starts after a second of draining.
    run.watch(DRAIN_S)
    clock = max(ns(c.clock) for c in run.clock)
    metrics = len(run.got[topic])
    run.watch(WATCH_S)
    assert run.newest_step() == held  # no step advanced while paused ...
    assert max(ns(c.clock) for c in run.clock) == clock  # nor time
    assert len(run.got[topic]) == metrics  # nor the metrics
    again = run.mission_cli('pause')
    assert again.returncode == 1 and f'already paused at step {held}' in again.stderr
    resumed = run.mission_cli('resume')
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    paused_s = float(re.search(r'after ([\d.]+) s paused', resumed.stdout).group(1))
    assert paused_s > AGENT_TIMEOUT_S  # the watchdog would have fired, had it run
    assert run.finish() == 0, run.text()
    ran = tmp_path / 'run'
    proc = run_cli(['run', str(mission_file(tmp_path, chapter)), '--out', str(ran)],
                   next_domain())  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    for name in files:
        assert (run.out / name).read_bytes() == (ran / name).read_bytes(), name
    codes = json.loads((run.out / 'metrics.json').read_text())['exit_codes']
    assert set(codes.values()) == {0}


def ns(t) -> int:
    """A ``builtin_interfaces/Time`` in nanoseconds."""
    return t.sec * 10**9 + t.nanosec


def rows(path) -> list:
    """A CSV file's rows as ``{column: text}``."""
    with open(path, newline='') as fh:
        return list(csv.DictReader(fh))


def positions(msg) -> np.ndarray:
    """(n, 2) [m] of a metrics message (the service team's in chapter 4)."""
    if hasattr(msg, 'x_m'):
        return np.stack([msg.x_m, msg.y_m], axis=1)
    return np.stack([msg.x, msg.y], axis=1)


@pytest.mark.parametrize('chapter', list(CHAPTERS))
def test_a_recalled_mission_ends_with_every_agent_home(chapter, tmp_path, stop_after):
    raw, _, topic, _ = CHAPTERS[chapter]
    run = launched(tmp_path, chapter, record=True)
    stop_after(run)
    held = run.pause_running(min_step=3 if chapter != 'ch6' else 60)
    recalled = run.mission_cli('recall')
    assert recalled.returncode == 0, recalled.stdout + recalled.stderr
    assert recalled.stdout.startswith(
        f'recall: recalled at step {held}: the agents fly back to their starts'
    )
    run.spin_until(lambda: run.status[-1].state == 6, 60, 'RECALLED')  # STATE_RECALLED
    final = run.status[-1].step  # and the last metrics, on their own topic
    if chapter != 'ch4':  # a chapter 4 status names no tick: its metrics are read from the bag
        run.spin_until(lambda: run.got[topic] and run.got[topic][-1].step >= final, 30, 'metrics')
    got = run.got[topic]
    assert run.finish() == 0, run.text()
    if chapter == 'ch4':  # every message the simulator published, as the recorder received it
        got = [m for _, m in read_topic(run.out / 'bag', topic)]
    codes = json.loads((run.out / 'metrics.json').read_text())['exit_codes']
    assert set(codes.values()) == {0}
    status = run.status
    assert {s.state for s in status if s.step > held and s is not status[-1]} <= {5}  # RETURNING
    first, last = got[0], got[-1]
    if chapter == 'ch5':  # every agent on its base (the cells of step 0)
        assert list(last.cells) == list(first.cells) and last.step > held
    elif chapter == 'ch6':  # within a cell of its start, at rest
        # the starts from the mission, not from the first metrics heard: a live subscriber
        # that matches late hears only the last STEP_DEPTH steps
        home = vorsearch_setup(parse_mission(raw)).positions
        d = np.hypot(*(positions(last) - home).T)
        assert (d <= raw['vorsearch']['cell_m']).all() and not any(last.vx + last.vy)
        assert last.done and last.step == status[-1].step
    else:  # the service team within a cell of its bases, the search team a step from its starts
        res = raw['grid']['resolution_m']
        assert (np.hypot(*(positions(last) - positions(first)).T) <= res).all()
        step_m = raw['agents']['speed'] * res
        starts = [((x * res), (y * res)) for x, y, _ in raw['agents']['start']]
        for k, (sx, sy) in enumerate(starts):
            assert np.hypot(status[-1].x[k] - sx, status[-1].y[k] - sy) <= step_m
    # the results, rebuilt from the bag: every step up to the recall's end, the flight home
    assert json.loads((run.out / 'metrics.json').read_text())['outcome'] == 'RECALLED'
    steps = rows(run.out / 'steps.csv')
    assert [int(r['step']) for r in steps] == list(range(final + 1))
    n = raw['agents']['count']
    if chapter == 'ch4':  # the search's states; the service team's metrics past the duration
        homeward = ['RETURNING'] * (final - held - 1) + ['RECALLED']
        assert [r['state'] for r in steps[held + 1 :]] == homeward
        c = parse_mission(raw).coverage
        cov = rows(run.out / 'coverage.csv')
        every = round(c.metrics_period_s / c.dt_s)
        assert [int(r['tick']) for r in cov[:-1]] == list(range(0, every * (len(cov) - 1), every))
        assert int(cov[-1]['search_step']) == final
        assert float(cov[-1]['t_s']) > c.duration_s
        ids = range(n + 1, n + 1 + c.service_count)
        assert [
            (int(r['tick']), *(float(r[f'agent_{j}_{a}_m']) for a in 'xy' for j in ids))
            for r in cov
        ] == [(m.tick, *m.x_m, *m.y_m) for m in got]  # every one the simulator published
        return
    if chapter == 'ch5':  # the last row is the base cells this process received
        assert [int(steps[-1][f'agent_{j}_cell']) for j in range(1, n + 1)] == list(last.cells)
    else:  # the flight home's positions, with no agent's command
        assert [float(steps[-1][f'agent_{j}_x']) for j in range(1, n + 1)] == list(last.x)
        assert [float(steps[-1][f'agent_{j}_y']) for j in range(1, n + 1)] == list(last.y)
        assert all(r['agent_1_mode'] for r in steps[:held])
        assert not any(r[f'agent_{j}_mode'] for r in steps[held:] for j in range(1, n + 1))
    agents = rows(run.out / 'agents.csv')  # what the agents decided: nothing on the way home
    assert [(int(r['step']), int(r['agent_id'])) for r in agents] == [
        (k, j) for k in range(held) for j in range(1, n + 1)
    ]


@pytest.mark.parametrize('chapter', list(CHAPTERS))
def test_an_aborted_mission_keeps_the_steps_it_ran(chapter, tmp_path, stop_after):
    raw, _, _, _ = CHAPTERS[chapter]
    run = launched(tmp_path, chapter, record=True)
    stop_after(run)
    held = run.pause_running(min_step=2 if chapter != 'ch6' else 20)
    aborted = run.mission_cli('abort')
    assert aborted.returncode == 0, aborted.stdout + aborted.stderr
    assert aborted.stdout.startswith(f'abort: aborted at step {held}: the agents stay where')
    assert run.finish() == 0, run.text()
    ran = tmp_path / 'run'  # the same seed uninterrupted: the aborted mission is its beginning
    proc = run_cli(['run', str(mission_file(tmp_path, chapter)), '--out', str(ran)],
                   next_domain())  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert json.loads((run.out / 'metrics.json').read_text())['outcome'] == 'ABORTED'
    got, want = rows(run.out / 'steps.csv'), rows(ran / 'steps.csv')
    assert [int(r['step']) for r in got] == list(range(held + 1))
    if chapter == 'ch4':
        assert got == want[:held] + [{**want[held], 'state': 'ABORTED'}]
        cov, cov_want = rows(run.out / 'coverage.csv'), rows(ran / 'coverage.csv')
        assert cov[:-1] == cov_want[: len(cov) - 1]
        # the metrics of the tick the abort ended (the service team's, and the search's step)
        end = {int(r['tick']): r for r in cov_want}.get(int(cov[-1]['tick']))
        assert int(cov[-1]['search_step']) == held
        assert int(cov[-1]['tick']) > int(cov[-2]['tick'])
        if end is not None:
            same = [k for k in end if not k.startswith(('search_step', 'found'))]
            assert [cov[-1][k] for k in same] == [end[k] for k in same]
        return
    n = raw['agents']['count']
    if chapter == 'ch5':
        assert got == want[: held + 1]
    else:  # the last scan's row has no command: the abort ended the step before its commands
        blank = {f'agent_{j}_{c}': '' for j in range(1, n + 1) for c in ('mode', 'u', 'saturated')}
        assert got == want[:held] + [{**want[held], **blank}]
    agents, agents_want = rows(run.out / 'agents.csv'), rows(ran / 'agents.csv')
    assert agents == [r for r in agents_want if int(r['step']) < held]
