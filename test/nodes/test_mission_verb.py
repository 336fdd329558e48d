"""``coopsearch mission``: the command (a process of its own) against a simulator node spun in
this process, in the test's own ROS domain; and its arguments, refused before any ROS."""

import subprocess
import sys

import pytest
import yaml
from rclpy.parameter import Parameter
from testing_utils import next_domain, wait_for

from coopsearch_agent import qos
from coopsearch_msgs.msg import (
    AgentAction,
    AgentState,
    MissionStatus,
    SensorReading,
    TeamInbox,
    TeamShare,
)
from coopsearch_sim.sim_node import SimNode
from coopsearch_tools import cli

pytestmark = pytest.mark.node


def command(ros, domain, *args, timeout_s=60):
    """Run ``coopsearch mission ARGS --domain-id DOMAIN`` while spinning the test's nodes;
    returns the finished process."""
    proc = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'coopsearch_tools.cli',
            'mission',
            *args,
            '--domain-id',
            str(domain),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for(lambda: proc.poll() is not None, timeout_s, ros.spin, f'mission {args}')
        out, err = proc.communicate()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, out, err


@pytest.fixture
def sim(ros, tmp_path):
    path = tmp_path / 'mission.yaml'
    path.write_text(
        yaml.safe_dump(
            {
                'name': 'verb-test',
                'seed': 5,
                'steps': 20,
                'grid': {'width': 16, 'height': 16},
                'targets': {'count': 1, 'regions': [[4, 4, 6, 6]]},
                'agents': {'count': 1, 'start': [[8.0, 0.5, 2]]},
            }
        )
    )
    node = ros.add(
        SimNode(
            context=ros.context,
            parameter_overrides=[
                Parameter('mission_file', value=str(path)),
                Parameter('exit_on_done', value=False),
            ],
        )
    )
    agent = ros.node('fake_agent_1', namespace='/agent_1')
    readings = []
    agent.create_subscription(SensorReading, 'sim/reading', readings.append, qos.STEP)
    agent.create_subscription(AgentState, 'sim/state', lambda _: None, qos.STEP)
    agent.create_subscription(TeamInbox, 'comms/inbox', lambda _: None, qos.STEP)
    agent.create_subscription(MissionStatus, '/mission/status', lambda _: None, qos.STEP)
    pubs = {
        'state': agent.create_publisher(AgentState, 'state', qos.STEP),
        'action': agent.create_publisher(AgentAction, 'action', qos.STEP),
        'outbox': agent.create_publisher(TeamShare, 'comms/outbox', qos.STEP),
    }
    wait_for(lambda: agent.count_publishers('sim/reading'), 10, ros.spin, 'discovery')
    return node, pubs, readings


def test_a_refused_request_exits_1_with_the_reason(ros, ros_domain, sim):
    code, out, err = command(ros, ros_domain, 'pause')
    assert code == 1, out + err
    assert err.strip() == (
        'coopsearch mission: pause refused: the mission has not started '
        '(the team is still coming up)'
    )


def test_a_taken_request_exits_0_and_the_mission_holds(ros, ros_domain, sim):
    node, pubs, readings = sim
    pubs['state'].publish(AgentState(agent_id=1, mode=AgentState.MODE_READY))
    wait_for(lambda: readings, 10, ros.spin, 'step 0')
    pubs['outbox'].publish(TeamShare(agent_id=1, step=0))
    pubs['action'].publish(AgentAction(agent_id=1, step=0, turn=0, plan=[0]))
    wait_for(lambda: node.sim.step == 1, 10, ros.spin, 'step 1')
    code, out, err = command(ros, ros_domain, 'pause')
    assert (code, out, err) == (0, 'pause: paused at step 1\n', '')
    assert node.control.paused
    code, out, _ = command(ros, ros_domain, 'recall', '--timeout', '20')
    assert code == 0 and out.startswith('recall: recalled at step 1: the agents fly back')


def test_no_mission_in_the_domain_exits_2_within_the_timeout(ros):
    lonely = next_domain()  # nobody there
    code, out, err = command(ros, lonely, 'resume', '--timeout', '0.5')
    assert code == 2 and out == ''
    assert err.strip() == (
        f'coopsearch mission: no mission answered /mission/resume on ROS_DOMAIN_ID={lonely} '
        'within 0.5 s (no simulator offers it): is a mission launched there and still running?'
    )


@pytest.mark.parametrize(
    'argv,message',
    [
        pytest.param(['land', '--domain-id', '3'], "invalid choice: 'land'", id='action'),
        pytest.param(['pause', '--domain-id', '102'], 'in [0, 101], got 102', id='domain'),
        pytest.param(['pause', '--domain-id', '3', '--timeout', '0'], 'must be > 0, got 0',
                     id='timeout'),
        pytest.param([], 'required: action', id='no-action'),
    ],
)  # fmt: skip
def test_bad_arguments_exit_2_before_anything_runs(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(['mission', *argv])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize('env', [None, 'seven', '300'], ids=['unset', 'text', 'too-big'])
def test_without_a_domain_it_exits_2_saying_how_to_name_one(env, monkeypatch, capsys):
    if env is None:
        monkeypatch.delenv('ROS_DOMAIN_ID', raising=False)
    else:
        monkeypatch.setenv('ROS_DOMAIN_ID', env)
    assert cli.main(['mission', 'pause']) == 2
    assert 'which mission? pass --domain-id N' in capsys.readouterr().err
