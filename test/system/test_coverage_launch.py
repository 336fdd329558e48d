"""Chapter 4 through real processes: the coverage simulator, the search agents, a service
node per service agent and a wmr_node per wheeled robot; `launch` equals `run` byte for byte."""

import pytest
import yaml
from system_helpers import our_processes, run_cli
from testing_utils import next_domain
from viewer_checks import view_problems

from coopsearch_agent.mission_io import load_mission

pytestmark = pytest.mark.system

MISSION = {
    'name': 'coverage-system-test',
    'seed': 3,
    'steps': 20,
    'grid': {'width': 24, 'height': 24, 'resolution_m': 10.0},
    'targets': {'count': 2, 'region_size': 6},
    'agents': {
        'count': 2,
        'speed': 2.0,
        'phi_deg': 15.0,
        'n_headings': 24,
        'start': [[0.5, 0.5, 3], [1.5, 0.5, 3]],
    },
    'sensor': {'gamma': 0.9, 'epsilon': 0.1, 'footprint': 3},
    'planner': {'kind': 'dp', 'T': 3, 'cooperation': 'geometric'},
    'record': {'belief_every': 1},
    'coverage': {
        'service_count': 4,
        'kinds': ['double_integrator', 'unicycle', 'double_integrator', 'unicycle'],
        'sigma_m': 40.0,
        'range_m': 150.0,
        'search_start_s': 1.0,
        'decision_period_s': 1.0,
        'duration_s': 4.0,
        'metrics_period_s': 0.5,
        'wmr': {'v_max': 5.0, 'w_max': 3.0, 'substeps': 5},
    },
}


def test_coverage_mission_with_two_wheeled_robots_launch_equals_run(tmp_path):
    mission = tmp_path / 'coverage.yaml'
    mission.write_text(yaml.safe_dump(MISSION))
    launched, ran = tmp_path / 'launch', tmp_path / 'run'
    a = run_cli(['launch', str(mission), '--out', str(launched)], next_domain(), timeout=240)
    assert a.returncode == 0, a.stderr[-3000:]
    b = run_cli(['run', str(mission), '--out', str(ran)], next_domain(), timeout=240)
    assert b.returncode == 0, b.stderr[-3000:]
    for name in ('coverage.csv', 'steps.csv', 'config.yaml'):
        assert (launched / name).read_bytes() == (ran / name).read_bytes(), name
    rows = (launched / 'coverage.csv').read_text().splitlines()
    assert len(rows) == 1 + 9  # t = 0, 0.5, ..., 4 s
    costs = [float(r.split(',')[3]) for r in rows[1:]]
    assert costs[-1] < costs[0]  # the team spread over the density
    logs = launched / 'logs'
    assert {p.stem for p in logs.glob('*.log')} >= {'sim', 'service_4', 'wmr_4', 'wmr_6'}
    assert 'dropped input' not in (logs / 'wmr_4.log').read_text()
    assert not our_processes(str(launched))
    # the service agents' markers are in the bag, with what the generated views need
    assert view_problems(load_mission(launched / 'config.yaml'), launched / 'bag') == []


def test_a_search_that_finishes_early_leaves_the_service_team_covering(tmp_path):
    """The search team finds its one target at step 5 of a 20 s mission: the status stays
    RUNNING until the time is up, so the service agents keep covering (they used to read the
    search's FINISHED as the mission's end, stop, and be declared failed), as in `run`."""
    raw = {
        'name': 'coverage-early-finish',
        'seed': 3,
        'steps': 40,
        'grid': {'width': 12, 'height': 12, 'resolution_m': 10.0},
        'targets': {'count': 1, 'region_size': 4},
        'agents': {
            'count': 2,
            'speed': 2.0,
            'phi_deg': 15.0,
            'n_headings': 24,
            'start': [[0.5, 0.5, 3], [1.5, 0.5, 3]],
        },
        'sensor': {'gamma': 0.95, 'epsilon': 0.02, 'footprint': 4},
        'planner': {'kind': 'dp', 'T': 3, 'cooperation': 'geometric'},
        'record': {'belief_every': 1},
        'timing': {'agent_timeout_s': 5.0},
        'coverage': {
            'service_count': 2,
            'sigma_m': 40.0,
            'search_start_s': 0.5,
            'decision_period_s': 0.5,
            'duration_s': 20.0,
            'metrics_period_s': 1.0,
        },
    }
    mission = tmp_path / 'early.yaml'
    mission.write_text(yaml.safe_dump(raw))
    launched, ran = tmp_path / 'launch', tmp_path / 'run'
    a = run_cli(['launch', str(mission), '--out', str(launched)], next_domain(), timeout=240)
    assert a.returncode == 0, a.stderr[-3000:]
    assert 'FINISHED at step 5' in a.stderr, a.stderr[-2000:]
    b = run_cli(['run', str(mission), '--out', str(ran)], next_domain(), timeout=240)
    assert b.returncode == 0, b.stderr[-3000:]
    for name in ('coverage.csv', 'steps.csv'):
        assert (launched / name).read_bytes() == (ran / name).read_bytes(), name
    assert len((launched / 'coverage.csv').read_text().splitlines()) == 1 + 21  # 0 .. 20 s
    assert 'declared failed' not in (launched / 'logs' / 'sim.log').read_text()
