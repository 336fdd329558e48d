"""The nodes and topics of a chapter 6 mission with wheeled robots (launcher.mission_nodes,
topics.vorsearch_topics): a wmr_node beside each unicycle's agent, with chapter 4's parameters
(lockstep, reliable odometry) and the mission's DFL limits and control period, and the
unicycles' cmd_vel recorded."""

from coopsearch_agent import topics
from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_tools.launcher import mission_nodes


def ch6(**keys):
    return parse_mission(
        {'agents': {'count': 3}, 'vorsearch': {'enabled': True, 'dt_s': 0.2, **keys}}
    )


def test_a_wmr_node_sits_beside_each_wheeled_agent():
    m = ch6(
        kinds=['unicycle', 'double_integrator', 'unicycle'],
        wmr={'substeps': 4, 'v_max': 0.7, 'xi0': 0.1, 'cmd_timeout_s': 0.4},
    )
    nodes = mission_nodes(m, '/m.yaml', bag_dir='/bag')
    assert [(n.name, n.executable, n.namespace) for n in nodes] == [
        ('recorder', 'recorder_node', ''),
        ('sim', 'vorsearch_sim_node', ''),
        ('agent_1', 'vorsearch_agent_node', 'agent_1'),
        ('wmr_1', 'wmr_node', 'agent_1'),
        ('agent_2', 'vorsearch_agent_node', 'agent_2'),
        ('agent_3', 'vorsearch_agent_node', 'agent_3'),
        ('wmr_3', 'wmr_node', 'agent_3'),
    ]
    assert nodes[3].params == {
        'xi0': 0.1,
        'xi_min': 0.02,
        'v_max': 0.7,
        'w_max': 3.0,
        'cmd_timeout_s': 0.4,
        'substeps': 4,
        'dt_s': 0.2,  # the chapter 6 control period, not chapter 4's
        'mode': 'lockstep',
        'odom_reliability': 'reliable',
        'liveliness_lease_s': 2.0,  # the mission's timing.liveliness_lease_s
    }
    assert nodes[6].params == nodes[3].params
    # the argv a launch runs: the values as ROS parameters, in the robot's namespace
    argv = nodes[3].argv()
    assert argv[argv.index('-r') + 1] == '__ns:=/agent_1'
    assert 'dt_s:=0.2' in argv and 'mode:=lockstep' in argv


def test_double_integrators_get_no_wmr_node():
    for m in (ch6(), ch6(kinds=['double_integrator'] * 3)):
        names = [n.name for n in mission_nodes(m, '/m.yaml')]
        assert names == ['sim', 'agent_1', 'agent_2', 'agent_3']


def test_the_wheeled_robots_cmd_vel_is_recorded():
    got = topics.vorsearch_topics(
        ch6(kinds=['double_integrator', 'unicycle', 'double_integrator'])
    )
    assert got['/agent_2/cmd_vel'] == ('geometry_msgs/msg/TwistStamped', 'command')
    assert [name for name in got if name.endswith('/cmd_vel')] == ['/agent_2/cmd_vel']
    assert got['/agent_2/accel_cmd'] == got['/agent_1/accel_cmd']  # the agent's, to the wmr_node
    assert topics.vorsearch_topics(ch6()).keys() == got.keys() - {'/agent_2/cmd_vel'}
