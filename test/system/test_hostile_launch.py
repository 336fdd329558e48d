"""Single malformed or forged messages published into a live launched mission, from this
process (anyone on the domain can): none of them crashes a process or changes the mission, and
the launch's steps.csv and found list equal those of an undisturbed ``coopsearch run``.

Each message is aimed at a step some way ahead of the newest one seen, so that it meets the
nodes before the genuine input of its step (the first of a step would take its place):

* /mission/status: an unknown state; arrays of two lengths; a well-formed status of a later
  step somewhere else (the progress line and the results rebuild leave them out);
* /agent_1/action: agent 1's action for a later step declaring target 1 at its true cell (the
  simulator refuses it as ahead of its step; the rebuilt found list must not hold it);
* /agent_2/comms/inbox: a share with a NaN pose (refused whole, not displacing the genuine
  inbox of its step);
* /agent_1/comms/inbox: a share whose plan goes 1e9 cells away (with cooperation 'intent' the
  planner would sweep that segment: gigabytes);
* /agent_1/sim/reading: agent 1's reading with sequence number 2^63;
* /agent_2/comms/outbox: agent 2's share with a pose outside the grid (the simulator relays
  none it could not).

The mission is missions/demo.yaml with two agents, the 'intent' cooperation and a poorer sensor
(some 250 steps, a few seconds launched), as in test_mission_control.py.
"""

import json
import math
import os
import re
import subprocess

import pytest
import yaml
from system_helpers import ROOT, coopsearch_cmd, our_processes, run_cli
from testing_utils import Ros, next_domain, wait_for

from coopsearch_agent.node_main import wait_for_acks

pytestmark = pytest.mark.system
#: How many steps ahead of the newest status seen the forged messages aim.
AHEAD = 40


def _mission(tmp_path):
    raw = yaml.safe_load((ROOT / 'missions' / 'demo.yaml').read_text())
    raw['steps'] = 250
    raw['agents']['count'] = 2
    raw['sensor'].update(gamma=0.7, epsilon=0.3)
    raw['planner']['cooperation'] = 'intent'
    path = tmp_path / 'mission.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


def _publish_hostile(node, step, truth_cell, qos, send=True):
    """The messages of the module docstring, aimed at ``step`` and the steps after it (``send``
    False: only the publishers, made once per topic, so that they are matched before the
    mission outruns the aim); returns the publishers."""
    from geometry_msgs.msg import Point

    from coopsearch_msgs.msg import (
        AgentAction,
        FoundTarget,
        MissionStatus,
        SensorReading,
        TeamInbox,
        TeamShare,
    )

    pubs = node.__dict__.setdefault('hostile_publishers', {})

    def pub(cls, topic, msg):
        if topic not in pubs:
            pubs[topic] = node.create_publisher(cls, topic, qos)
        if send:
            pubs[topic].publish(msg)

    status = '/mission/status'
    pub(MissionStatus, status, MissionStatus(step=step, state=9))
    pub(
        MissionStatus,
        status,
        MissionStatus(step=step, state=1, live_agents=2, agent_ids=[1, 2], x=[0.5], y=[0.5]),
    )
    pub(
        MissionStatus,
        status,
        MissionStatus(
            step=step + 1,
            state=1,
            n_targets=3,
            live_agents=2,
            agent_ids=[1, 2],
            x=[20.5, 21.5],
            y=[20.5, 21.5],
            heading_index=[0, 4],
        ),
    )
    found = FoundTarget(target_id=1, cell=truth_cell, probability=0.99, step=step, agent_id=1)
    pub(
        AgentAction,
        '/agent_1/action',
        AgentAction(agent_id=1, step=step, turn=0, plan=[0], newly_found=[found]),
    )
    nan = TeamShare(agent_id=1, step=step)
    nan.state.agent_id, nan.state.pose.x = 1, math.nan
    pub(TeamInbox, '/agent_2/comms/inbox', TeamInbox(agent_id=2, step=step, messages=[nan]))
    far = TeamShare(agent_id=2, step=step, plan=[0], intent=[Point(x=1e9, y=-1e9)])
    far.state.agent_id, far.state.pose.x, far.state.pose.y = 2, 20.5, 20.5
    pub(TeamInbox, '/agent_1/comms/inbox', TeamInbox(agent_id=1, step=step + 1, messages=[far]))
    pub(
        SensorReading,
        '/agent_1/sim/reading',
        SensorReading(agent_id=1, step=step + 2, seq=2**63, cells=[0], outcomes=[1]),
    )
    off = TeamShare(agent_id=2, step=step + 3)
    off.state.agent_id, off.state.pose.x = 2, 500.0
    pub(TeamShare, '/agent_2/comms/outbox', off)
    return list(pubs.values())


def _trigger(ros, node, name: str) -> str:
    """Call ``/mission/<name>``; its answer's message (the call must be taken)."""
    from std_srvs.srv import Trigger

    client = node.create_client(Trigger, f'/mission/{name}')
    wait_for(client.service_is_ready, 60, ros.spin, f'/mission/{name}')
    future = client.call_async(Trigger.Request())
    wait_for(future.done, 10, ros.spin, f'the answer of /mission/{name}')
    assert future.result().success, future.result().message
    return future.result().message


def test_hostile_messages_leave_a_live_mission_as_it_would_have_run(tmp_path):
    from geometry_msgs.msg import PoseArray

    from coopsearch_agent import qos
    from coopsearch_msgs.msg import MissionStatus

    mission = _mission(tmp_path)
    ran = tmp_path / 'run'
    proc = run_cli(['run', str(mission), '--out', str(ran)], next_domain())
    assert proc.returncode == 0, proc.stderr
    out = (tmp_path / 'launch').resolve()
    domain = next_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    log = open(tmp_path / 'launch.log', 'w+')
    launch = subprocess.Popen(
        [coopsearch_cmd(), 'launch', str(mission), '--out', str(out)],
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    ros = Ros(domain)
    try:
        node = ros.node('intruder')
        steps, truth = [], []
        node.create_subscription(
            MissionStatus, '/mission/status', lambda m: steps.append(m.step), qos.STEP
        )
        node.create_subscription(PoseArray, '/mission/targets', truth.append, qos.LATCHED)
        pubs = _publish_hostile(node, 0, 0, qos.STEP, send=False)
        # each topic's node and the recorder: the nodes subscribe volatile, so a message sent
        # before they matched would never reach them
        wait_for(
            lambda: all(p.get_subscription_count() >= 2 for p in pubs), 120, ros.spin, 'matching'
        )

        def running():
            assert launch.poll() is None, 'the launch ended before the mission ran'
            return truth and any(k >= 2 for k in steps)

        wait_for(running, 120, ros.spin, 'step 2')
        p = truth[-1].poses[0].position
        cell = int(p.y) * 40 + int(p.x)  # resolution 1 m, 40 cells wide
        # the mission is held while the forgeries go out, so that the step they aim at is
        # still to come however fast the lockstep runs (a pause changes no result)
        held = int(re.match(r'paused at step (\d+)', _trigger(ros, node, 'pause')).group(1))
        aim = held + AHEAD
        _publish_hostile(node, aim, cell, qos.STEP)
        assert wait_for_acks(node, 30.0) == []  # every node has them
        _trigger(ros, node, 'resume')
        wait_for(lambda: launch.poll() is not None, 180, ros.spin, 'the launch to end')
    finally:
        ros.close()
        if launch.poll() is None:
            launch.kill()
        launch.wait()
        log.seek(0)
        text = log.read()
        log.close()
    assert launch.returncode == 0, text
    assert (out / 'steps.csv').read_bytes() == (ran / 'steps.csv').read_bytes()
    got, want = (json.loads((d / 'metrics.json').read_text()) for d in (out, ran))
    assert got['found'] == want['found'] and got['outcome'] == want['outcome']
    assert want['steps'] > aim + 3  # every forged step was still to come
    logs = {n: (out / 'logs' / f'{n}.log').read_text() for n in ('agent_1', 'agent_2', 'sim')}
    # each message met its node and was refused for what it is (the drop summaries)
    assert 'inbox (BAD_PLAN' in logs['agent_1'] and 'reading (IMPLAUSIBLE_SEQ' in logs['agent_1']
    assert 'inbox (MALFORMED' in logs['agent_2']
    assert 'action (AHEAD' in logs['sim'] and 'share (OUTSIDE_GRID' in logs['sim']
    assert 'left out 3 /mission/status messages' in text, text
    wait_for(lambda: our_processes(str(out)) == [], 20, what='every node to exit')
