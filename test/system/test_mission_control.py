"""Mission control on a launched mission: ``coopsearch launch`` in the background, the simulator's
services called from this process and through ``coopsearch mission``.

The mission is a small copy of missions/demo.yaml with two agents and a poorer sensor (gamma
0.7, epsilon 0.3), so that it runs about 250 steps rather than 35 (some 3 s launched): time
enough to pause it from here, whatever the load. Expected values come from an uninterrupted
``coopsearch run`` of the same file and from the mission's kinematics (speed, starts), not from
the code under test.
"""

import csv
import io
import json
import math
import re

import pytest
import yaml
from system_helpers import ROOT, Launched, run_cli
from testing_utils import next_domain

pytestmark = pytest.mark.system
#: Long enough for a silent agent to be declared failed during the pauses below (they last
#: several seconds) if the watchdog were not held, short against any real agent's answer.
AGENT_TIMEOUT_S = 3.0
#: How long the test watches a paused mission for a step [s].
WATCH_S = 2.0


@pytest.fixture(scope='module')
def mission(tmp_path_factory):
    raw = yaml.safe_load((ROOT / 'missions' / 'demo.yaml').read_text())
    raw['steps'] = 250
    raw['agents']['count'] = 2
    raw['sensor'].update(gamma=0.7, epsilon=0.3)
    raw['timing']['agent_timeout_s'] = AGENT_TIMEOUT_S
    path = tmp_path_factory.mktemp('control') / 'mission.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.fixture(scope='module')
def ran(mission):
    """The uninterrupted run's output folder."""
    out = mission.parent / 'run'
    proc = run_cli(['run', str(mission), '--out', str(out)], next_domain())
    assert proc.returncode == 0, proc.stderr
    return out


def lines_and_metrics(out) -> tuple:
    return (out / 'steps.csv').read_text().splitlines(), json.loads(
        (out / 'metrics.json').read_text()
    )


@pytest.fixture
def launched(mission, tmp_path):
    run = Launched(mission, tmp_path / 'launch')
    yield run
    run.stop()


def rows(lines) -> list:
    return list(csv.DictReader(io.StringIO('\n'.join(lines) + '\n')))


def test_a_paused_mission_holds_and_resumes_to_the_uninterrupted_run(launched, ran):
    held = launched.pause_running(min_step=1)
    launched.watch(WATCH_S)
    assert launched.newest_step() == held  # no step advanced while paused
    assert max((c.clock.sec for c in launched.clock), default=0) <= held  # nor the clock (dt 1 s)
    again = launched.mission_cli('pause')
    assert again.returncode == 1, again.stdout + again.stderr
    assert f'pause refused: already paused at step {held}' in again.stderr
    launched.watch(0.5)  # take what was published while the command ran
    assert launched.newest_step() == held
    resumed = launched.mission_cli('resume')
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    paused_s = float(re.search(r'after ([\d.]+) s paused', resumed.stdout).group(1))
    assert paused_s > AGENT_TIMEOUT_S  # the watchdog would have fired, had it run
    assert launched.finish() == 0, launched.text()
    out = launched.out
    _, metrics = lines_and_metrics(ran)
    assert (out / 'steps.csv').read_bytes() == (ran / 'steps.csv').read_bytes()
    got = json.loads((out / 'metrics.json').read_text())
    assert (got['outcome'], got['steps']) == (metrics['outcome'], metrics['steps'])
    assert set(got['exit_codes'].values()) == {0}
    assert held < metrics['steps']  # paused mid-way, not at the end


def starts_m(out) -> list:
    config = yaml.safe_load((out / 'config.yaml').read_text())
    res = config['grid']['resolution_m']
    return [(x * res, y * res) for x, y, _ in config['agents']['start']], config


def test_a_recall_flies_the_team_home_and_ends_the_mission(launched, ran):
    held = launched.pause_running(min_step=3)  # a recall also ends a pause
    recalled = launched.mission_cli('recall')
    assert recalled.returncode == 0, recalled.stdout + recalled.stderr
    assert recalled.stdout.startswith(
        f'recall: recalled at step {held}: the agents fly back to their starts'
    )
    assert launched.finish() == 0, launched.text()
    out = launched.out
    lines, metrics = lines_and_metrics(ran)
    got_lines = (out / 'steps.csv').read_text().splitlines()
    assert got_lines[: held + 2] == lines[: held + 2]  # header and steps 0..held: the search
    got = rows(got_lines)
    home = got[held + 1 :]
    assert [r['state'] for r in home] == ['RETURNING'] * (len(home) - 1) + ['RECALLED']
    assert [int(r['step']) for r in got] == list(range(len(got)))
    assert all(r['positives'] == '0' and r['cells_sensed'] == '0' for r in home)
    starts, config = starts_m(out)
    step_m = config['agents']['speed'] * config['grid']['resolution_m']
    for i, (sx, sy) in enumerate(starts, 1):
        xy = [(float(r[f'agent_{i}_x_m']), float(r[f'agent_{i}_y_m'])) for r in got[held:]]
        moves = [math.dist(a, b) for a, b in zip(xy, xy[1:])]
        flying = [d for d in moves if d > 0]
        # constant speed until it lands (no wall in the way here), then it stays
        assert flying == pytest.approx([step_m] * len(flying), abs=1e-9), moves
        assert moves[len(flying) :] == [0.0] * (len(moves) - len(flying)), moves
        assert math.dist(xy[-1], (sx, sy)) <= step_m, (i, xy[-1])
    summary = json.loads((out / 'metrics.json').read_text())
    assert (summary['outcome'], summary['steps']) == ('RECALLED', len(got) - 1)
    assert summary['found_over_time'][: held + 1] == metrics['found_over_time'][: held + 1]
    assert set(summary['exit_codes'].values()) == {0}


def test_an_abort_ends_the_mission_where_it_stands(launched, ran):
    from coopsearch_tools import results

    held = launched.pause_running(min_step=2)
    aborted = launched.mission_cli('abort')
    assert aborted.returncode == 0, aborted.stdout + aborted.stderr
    assert aborted.stdout == f'abort: aborted at step {held}: the agents stay where they are\n'
    assert launched.finish() == 0, launched.text()
    out = launched.out
    lines, _ = lines_and_metrics(ran)
    got_lines = (out / 'steps.csv').read_text().splitlines()
    assert got_lines[: held + 1] == lines[: held + 1]  # header and steps 0..held - 1
    assert got_lines[held + 1 :] == [lines[held + 1].replace(',RUNNING,', ',ABORTED,', 1)]
    summary = json.loads((out / 'metrics.json').read_text())
    assert (summary['outcome'], summary['steps']) == ('ABORTED', held)
    # the outputs come back from the bag alone, byte for byte
    rebuilt = out.parent / 'rebuilt'
    assert results.main([str(out), '--out', str(rebuilt)]) == 0
    for name in ('steps.csv', 'metrics.json'):
        assert (rebuilt / name).read_bytes() == (out / name).read_bytes(), name
    late = launched.mission_cli('resume', '--timeout', '2')
    assert late.returncode == 2 and 'no mission answered /mission/resume' in late.stderr
