"""The one list of a mission's nodes, which `coopsearch launch` and mission.launch.py start."""

import pytest

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_tools.launcher import mission_nodes


def test_a_search_mission_is_the_sim_and_one_agent_per_robot():
    nodes = mission_nodes(parse_mission({'agents': {'count': 2}}), '/m.yaml')
    assert [(n.name, n.executable, n.namespace) for n in nodes] == [
        ('sim', 'sim_node', ''),
        ('agent_1', 'agent_node', 'agent_1'),
        ('agent_2', 'agent_node', 'agent_2'),
    ]
    assert nodes[1].params == {'agent_id': 1, 'mission_file': '/m.yaml', 'extra_subscribers': 0}


def test_a_coverage_mission_adds_service_agents_and_a_wmr_node_per_wheeled_robot():
    m = parse_mission(
        {
            'agents': {'count': 1},
            'record': {'belief_every': 1},
            'coverage': {
                'service_count': 2,
                'kinds': ['unicycle', 'double_integrator'],
                'wmr': {'substeps': 4, 'v_max': 0.7},
            },
        }
    )
    nodes = mission_nodes(m, '/m.yaml', bag_dir='/bag')
    assert [(n.name, n.executable, n.namespace) for n in nodes] == [
        ('recorder', 'recorder_node', ''),
        ('sim', 'coverage_sim_node', ''),
        ('agent_1', 'agent_node', 'agent_1'),
        ('service_2', 'service_node', 'agent_2'),
        ('wmr_2', 'wmr_node', 'agent_2'),
        ('service_3', 'service_node', 'agent_3'),
    ]
    wmr = nodes[4].params
    assert wmr['substeps'] == 4 and wmr['v_max'] == 0.7 and wmr['mode'] == 'lockstep'
    assert wmr['odom_reliability'] == 'reliable' and wmr['dt_s'] == pytest.approx(0.1)
    assert all(n.params.get('extra_subscribers', 1) == 1 for n in nodes)
