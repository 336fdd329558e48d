"""A chapter 6 mission through real processes: `coopsearch launch` (the vorsearch simulator and
one vorsearch agent node per robot over DDS, recorded) against `coopsearch run` (one process, no
DDS).

The launch runs once for the module; the bag is read back with both readers the project uses
(rosbags' raw Reader for the counts, AnyReader through coopsearch_tools.results for the
messages, definitions taken from the bag)."""

import csv
import io
import json
import math

import pytest
import yaml
from rosbags.rosbag2 import Reader
from system_helpers import our_processes, run_cli
from testing_utils import next_domain
from viewer_checks import view_problems

from coopsearch_agent.mission_io import load_mission
from coopsearch_tools.results import read_topics

pytestmark = pytest.mark.system

N_AGENTS, CAP_S = 3, 20.0
MISSION = {
    'name': 'ch6-system-test',
    'seed': 1,
    'agents': {'count': N_AGENTS},
    # 20 x 20 cells of 0.1 m, phi = 1 per cell: E = 0 at 18.6 s, with PERTURB steps and clamps
    'vorsearch': {'enabled': True, 'width_m': 2.0, 'height_m': 2.0, 'cell_m': 0.1,
                  'total': 400.0, 'cap_s': CAP_S},
}  # fmt: skip
#: The braking governor (beyond the thesis) where it has work: a heavy Gaussian (sigma 0.5 m)
#: pulls three agents from a 1.1 m corner grid at 0.5 m/s^2 (E = 0 at 14.3 s, governed at 32 %
#: of the commands, no collision, no clamp)
MISSION_BRAKE = {
    **MISSION,
    'seed': 2,
    'vorsearch': {'enabled': True, 'width_m': 3.0, 'height_m': 3.0, 'cell_m': 0.1,
                  'total': 90000.0, 'scenario': 'gaussians', 'n_centres': 1, 'sigma_m': 0.5,
                  'starts': 'corner', 'cap_s': CAP_S, 'safety': 'brake'},
}  # fmt: skip
#: metrics.json keys that say how the mission was driven, not what happened
DRIVER_KEYS = {'mode', 'wall_time_s', 'bag_message_counts', 'domain_id', 'exit_codes'}


@pytest.fixture(scope='module', params=['none', 'brake'])
def runs(request, tmp_path_factory):
    """The thesis's law, and with the braking governor (its state, the teammates' last
    positions, lives in the agent core of both drivers)."""
    tmp = tmp_path_factory.mktemp('vorsearch')
    mission = tmp / 'ch6_small.yaml'
    raw = MISSION_BRAKE if request.param == 'brake' else MISSION
    mission.write_text(yaml.safe_dump(raw))
    launched, ran = tmp / 'launch', tmp / 'run'
    a = run_cli(['launch', str(mission), '--out', str(launched)], next_domain(), timeout=180)
    b = run_cli(['run', str(mission), '--out', str(ran)], next_domain(), timeout=120)
    return dict(launch=a, run=b, launched=launched, ran=ran, safety=request.param)


def _ok(runs):
    assert runs['launch'].returncode == 0, runs['launch'].stderr[-3000:]
    assert runs['run'].returncode == 0, runs['run'].stderr[-3000:]


def test_launch_equals_run_byte_for_byte(runs):
    _ok(runs)
    launched, ran = runs['launched'], runs['ran']
    for name in ('steps.csv', 'agents.csv', 'config.yaml'):
        assert (launched / name).read_bytes() == (ran / name).read_bytes(), name
    rows = list(csv.DictReader(io.StringIO((launched / 'steps.csv').read_text())))
    scans = len(rows)
    assert 2 <= scans <= 1 + round(CAP_S / 0.1)
    assert len((launched / 'agents.csv').read_text().splitlines()) == 1 + N_AGENTS * (scans - 1)
    ml, mr = (json.loads((d / 'metrics.json').read_text()) for d in (launched, ran))
    assert {k: v for k, v in ml.items() if k not in DRIVER_KEYS} == {
        k: v for k, v in mr.items() if k not in DRIVER_KEYS
    }
    # the mission did what this one is known to do: E reaches 0 before the cap, agents switched
    # to PERTURB, never came within 2 r_o, and hit the walls (the thesis's law) or were
    # governed (agents.csv, compared above, says at which steps) and kept off them
    assert ml['reached_zero'] and float(rows[-1]['error']) == 0.0
    assert ml['mode_steps']['PERTURB'] > 0 and ml['collision_scans'] == 0
    assert ml['safety'] == runs['safety']
    if runs['safety'] == 'brake':
        assert ml['governed_fraction'] > 0.1 and ml['clamps'] == 0
    else:
        assert ml['governed_fraction'] == 0.0 and ml['clamps'] > 0
    assert set(ml['exit_codes'].values()) == {0}
    assert 'launch: ' in runs['launch'].stderr and 'E = 0 ' in runs['launch'].stderr
    assert not our_processes(str(launched))


def test_the_missions_generated_views_match_its_bag(runs):
    assert runs['launch'].returncode == 0, runs['launch'].stderr[-3000:]
    mission = load_mission(runs['launched'] / 'config.yaml')
    assert view_problems(mission, runs['launched'] / 'bag') == []


def test_the_bag_holds_every_step_the_prior_and_the_markers(runs):
    _ok(runs)
    bag = runs['launched'] / 'bag'
    rows = list(csv.DictReader(io.StringIO((runs['launched'] / 'steps.csv').read_text())))
    scans = len(rows)
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
    assert counts['/metrics/vorsearch'] == scans and counts['/mission/status'] == scans
    assert types['/metrics/vorsearch'] == 'coopsearch_msgs/msg/VorSearchMetrics'
    assert counts['/vorsearch/prior'] == 1
    markers = [f'/agent_{i}/vorsearch/markers' for i in range(1, N_AGENTS + 1)]
    for i in range(1, N_AGENTS + 1):
        ns = f'/agent_{i}'
        for name in ('odom', 'vorsearch/tick', 'accel_cmd', 'vorsearch/status'):
            assert counts[f'{ns}/{name}'] == scans - 1, (ns, name)
        assert types[f'{ns}/vorsearch/markers'] == 'visualization_msgs/msg/MarkerArray'
        assert 1 <= counts[f'{ns}/vorsearch/markers'] <= scans - 1  # latched: the newest arrives
    msgs = read_topics(bag, ['/metrics/vorsearch', '/vorsearch/prior', *markers])
    assert [int(m.step) for _, m in msgs['/metrics/vorsearch']] == list(range(scans))
    prior = msgs['/vorsearch/prior'][0][1]
    x = (MISSION_BRAKE if runs['safety'] == 'brake' else MISSION)['vorsearch']
    side = round(x['width_m'] / x['cell_m'])
    assert (prior.rows, prior.cols, prior.cell_m) == (side, side, 0.1)
    assert float(prior.phi.sum()) == pytest.approx(x['total'])
    # each agent's last markers are those of the last command, drawn around its position then
    last = rows[-2]
    for i, name in enumerate(markers, 1):
        cell, disc = msgs[name][-1][1].markers[:2]
        assert (cell.ns, cell.id, disc.ns, disc.id) == ('vorsearch_cell', i, 'vorsearch_disc', i)
        assert cell.header.frame_id == 'map'
        stamp = cell.header.stamp.sec + cell.header.stamp.nanosec * 1e-9
        assert stamp == pytest.approx(float(last['t_s']), abs=1e-9)
        x, y = float(last[f'agent_{i}_x']), float(last[f'agent_{i}_y'])
        radii = [math.hypot(p.x - x, p.y - y) for p in disc.points]
        assert radii == pytest.approx([1.0] * len(radii), rel=1e-9)


def test_results_rebuild_gives_the_launch_outputs_back_from_the_bag(runs, tmp_path, capsys):
    # `python -m coopsearch_tools.results RUN` knows every chapter: a chapter 6 bag gives
    # steps.csv, agents.csv and metrics.json back byte for byte (the driver's keys kept)
    from coopsearch_tools import results

    _ok(runs)
    rebuilt = tmp_path / 'rebuilt'
    assert results.main([str(runs['launched']), '--out', str(rebuilt)]) == 0
    for name in ('steps.csv', 'agents.csv', 'metrics.json'):
        assert (rebuilt / name).read_bytes() == (runs['launched'] / name).read_bytes(), name
    printed = capsys.readouterr().out
    assert printed.startswith('results: ') and 'E = 0 ' in printed
