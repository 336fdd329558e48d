"""`coopsearch launch`'s deadline leaves the mission's pauses out: a launch with a short
``timeout_s`` is paused (``/mission/pause``, called from this process) for longer than that
timeout, resumed, and still finishes, with the steps.csv of an uninterrupted ``coopsearch run``.

The mission is missions/demo.yaml with two agents and a poorer sensor, as in
test_mission_control.py (some 250 steps, a few seconds launched).
"""

import os
import subprocess
import sys
import time

import pytest
import yaml
from system_helpers import ROOT, our_processes, run_cli
from testing_utils import Ros, next_domain, wait_for

pytestmark = pytest.mark.system
#: The launch's whole budget [s]: far above the start-up and the unpaused run here (about 10 s
#: on a loaded machine), far below the pause.
TIMEOUT_S = 12.0
#: How much longer than TIMEOUT_S the mission stays paused [s].
OVER_S = 2.0


def _mission(tmp_path):
    raw = yaml.safe_load((ROOT / 'missions' / 'demo.yaml').read_text())
    raw['steps'] = 250
    raw['agents']['count'] = 2
    raw['sensor'].update(gamma=0.7, epsilon=0.3)
    path = tmp_path / 'mission.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


def _call(ros, client, proc):
    def ready():
        assert proc.poll() is None, 'the launch ended'
        return client.service_is_ready()

    from std_srvs.srv import Trigger

    wait_for(ready, 60, ros.spin, client.srv_name)
    future = client.call_async(Trigger.Request())
    wait_for(future.done, 10, ros.spin, f'the answer of {client.srv_name}')
    return future.result()


def test_a_pause_longer_than_the_timeout_does_not_time_the_launch_out(tmp_path):
    from std_srvs.srv import Trigger

    from coopsearch_agent import qos
    from coopsearch_msgs.msg import MissionStatus

    mission = _mission(tmp_path)
    ran = tmp_path / 'run'
    proc = run_cli(['run', str(mission), '--out', str(ran)], next_domain())
    assert proc.returncode == 0, proc.stderr
    out = (tmp_path / 'launch').resolve()
    domain = next_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    code = (
        'import pathlib, sys\n'
        'from coopsearch_tools.launcher import launch\n'
        f'sys.exit(launch({str(mission)!r}, pathlib.Path({str(out)!r}), '
        f'timeout_s={TIMEOUT_S}))\n'
    )
    log = open(tmp_path / 'launch.log', 'w+')
    launch = subprocess.Popen(
        [sys.executable, '-c', code], env=env, stdout=log, stderr=subprocess.STDOUT
    )
    ros = Ros(domain)
    try:
        node = ros.node('operator')
        steps = []
        node.create_subscription(
            MissionStatus, '/mission/status', lambda m: steps.append(m.step), qos.STEP
        )
        pause, resume = (node.create_client(Trigger, f'/mission/{n}') for n in ('pause', 'resume'))

        def running():
            assert launch.poll() is None, 'the launch ended before the pause'
            return any(k >= 1 for k in steps)

        wait_for(running, 60, ros.spin, 'step 1')
        answer = _call(ros, pause, launch)
        assert answer.success, answer.message
        paused_at = time.monotonic()

        def long_enough():
            assert launch.poll() is None, 'the launch ended while paused'
            return time.monotonic() - paused_at > TIMEOUT_S + OVER_S

        wait_for(
            long_enough, TIMEOUT_S + OVER_S + 30, ros.spin, 'the pause to outlast the timeout'
        )
        answer = _call(ros, resume, launch)
        assert answer.success, answer.message
        held_s = float(answer.message.split(' after ')[1].split(' s paused')[0])
        assert held_s > TIMEOUT_S  # the old deadline would have fired during the pause
    finally:
        ros.close()
        try:
            launch.wait(timeout=120)
        finally:
            if launch.poll() is None:
                launch.kill()
                launch.wait()
            log.seek(0)
            text = log.read()
            log.close()
    assert launch.returncode == 0, text
    assert 'timeout' not in text, text
    assert (out / 'steps.csv').read_bytes() == (ran / 'steps.csv').read_bytes()
    wait_for(lambda: our_processes(str(out)) == [], 20, what='every node to exit')
