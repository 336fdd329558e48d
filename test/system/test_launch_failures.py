"""`coopsearch launch` when things go wrong: the recorder dies mid-run, the simulator exits
non-zero, the mission outlasts the overall timeout.  Each time the launch exits 1 with a message
that names the cause, writes no results, and leaves no process behind."""

import os
import re
import signal
import subprocess
import sys

import pytest
from system_helpers import ROOT, coopsearch_cmd, our_processes, write_mission
from testing_utils import next_domain, wait_for

pytestmark = pytest.mark.system

#: a mission that would run for hours: 2 steps/s in realtime mode, so it ends only if stopped
LONG = dict(steps=100000, timing={'mode': 'realtime', 'rate_hz': 2.0})


def _start(argv, tmp_path):
    """Start ``argv`` with stdout and stderr to files (a pipe nobody reads could block it)."""
    env = dict(
        os.environ, ROS_DOMAIN_ID=str(next_domain()), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'
    )
    err = open(tmp_path / 'launch.err', 'w+')
    return subprocess.Popen(argv, env=env, stdout=err, stderr=err, text=True), err


def _finish(proc, err, timeout_s=60) -> str:
    try:
        proc.wait(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        err.seek(0)
        text = err.read()
        err.close()
    return text


def _mission_started(out):
    log = out / 'logs' / 'sim.log'
    return log.exists() and 'mission starts' in log.read_text()


def test_recorder_crash_mid_run_stops_the_launch(tmp_path):
    mission = write_mission(tmp_path / 'long.yaml', **LONG)
    out = (tmp_path / 'out').resolve()
    proc, err = _start([coopsearch_cmd(), 'launch', str(mission), '--out', str(out)], tmp_path)
    try:
        wait_for(
            lambda: _mission_started(out) or proc.poll() is not None,
            60,
            what='the mission to start',
        )
        assert proc.poll() is None, 'the launch ended before the mission started'
        recorder = our_processes(f'output:={out / "bag"}')
        assert len(recorder) == 1, recorder
        os.kill(recorder[0], signal.SIGKILL)
    finally:
        text = _finish(proc, err)
    assert proc.returncode == 1, text
    # (the step is the last one the launcher heard of; it may not have heard of one yet)
    assert re.search(
        r'^launch: the recorder was killed by SIGKILL (at step \d+|before the first step); '
        r'see \S+/logs/recorder\.log; every process stopped$',
        text,
        re.M,
    ), text
    assert not (out / 'metrics.json').exists() and not (out / 'steps.csv').exists()
    wait_for(lambda: our_processes(str(out)) == [], 15, what='every child to exit')


def test_simulator_exiting_nonzero_fails_the_launch(tmp_path):
    """The simulator gives up on the team after timing.start_timeout_s and exits with 1."""
    mission = write_mission(tmp_path / 'm.yaml', timing={'start_timeout_s': 0.01})
    out = (tmp_path / 'out').resolve()
    proc, err = _start([coopsearch_cmd(), 'launch', str(mission), '--out', str(out)], tmp_path)
    text = _finish(proc, err)
    assert proc.returncode == 1, text
    assert 'launch: the simulator exited with code 1 before the first step' in text
    assert str(out / 'logs' / 'sim.log') in text
    assert 'the team did not come up within 0.01 s' in (out / 'logs' / 'sim.log').read_text()
    assert not (out / 'metrics.json').exists()
    wait_for(lambda: our_processes(str(out)) == [], 15, what='every child to exit')


def test_overall_timeout_stops_every_process(tmp_path):
    """`launch(timeout_s=...)` (the CLI uses the mission's own bound: start timeout plus every
    step's agent timeout, hours here)."""
    mission = write_mission(tmp_path / 'long.yaml', **LONG)
    out = (tmp_path / 'out').resolve()
    code = (
        'import pathlib, sys\n'
        'from coopsearch_tools.launcher import launch\n'
        f'sys.exit(launch({str(mission)!r}, pathlib.Path({str(out)!r}), timeout_s=6.0))\n'
    )
    proc, err = _start([sys.executable, '-c', code], tmp_path)
    text = _finish(proc, err)
    assert proc.returncode == 1, text
    assert 'launch: the mission did not finish within 6 s (timeout)' in text
    assert 'every process stopped' in text
    assert not (out / 'metrics.json').exists()
    assert sorted(p.name for p in (out / 'logs').iterdir()) == [
        'agent_1.log',
        'agent_2.log',
        'agent_3.log',
        'recorder.log',
        'sim.log',
    ]
    wait_for(lambda: our_processes(str(out)) == [], 15, what='every child to exit')


@pytest.mark.parametrize('bad', [0.0, -1.0, float('inf'), float('nan')])
def test_timeout_is_validated_before_anything_starts(tmp_path, bad):
    from coopsearch_tools.launcher import launch

    with pytest.raises(ValueError, match=r'timeout_s must be in \(0, inf\) \[s\], got '):
        launch(ROOT / 'missions' / 'demo.yaml', tmp_path / 'never', timeout_s=bad)
    assert not (tmp_path / 'never').exists()
