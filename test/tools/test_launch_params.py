"""`coopsearch launch --param NODE.PARAMETER=VALUE`: a node's ROS parameter on its command
line, refused with the mission's node names when the node is not one of them."""

import pytest
from system_helpers import ROOT

from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.mission_io import load_mission
from coopsearch_tools.launcher import parse_node_params, process_specs

DEMO = ROOT / 'missions' / 'demo.yaml'


def test_parameters_are_parsed_per_node():
    got = parse_node_params(
        [
            'agent_2.min_decision_s=0.5',
            'agent_1.qos_overrides./agent_1/sim/reading.subscription.reliability=best_effort',
            'agent_2.horizon=3',
            'sim.note=a=b',  # the value is everything after the first '='
        ]
    )
    assert got == {
        'agent_2': {'min_decision_s': '0.5', 'horizon': '3'},
        'agent_1': {'qos_overrides./agent_1/sim/reading.subscription.reliability': 'best_effort'},
        'sim': {'note': 'a=b'},
    }


@pytest.mark.parametrize('bad', ['agent_2', 'agent_2.x', '.x=1', 'agent_2.=1', 'x=1'])
def test_a_parameter_without_node_name_or_value_is_refused(bad):
    with pytest.raises(ValueError, match=r'--param: expected NODE.PARAMETER=VALUE, got'):
        parse_node_params([bad])


def test_the_parameters_reach_their_node_and_only_it():
    mission = resolve(load_mission(DEMO))
    plain = dict(process_specs(mission, DEMO, None))
    specs = dict(process_specs(mission, DEMO, None, {'agent_2': {'min_decision_s': '0.5'}}))
    assert specs['agent_2'] == plain['agent_2'] + ['-p', 'min_decision_s:=0.5']
    assert {k: v for k, v in specs.items() if k != 'agent_2'} == {
        k: v for k, v in plain.items() if k != 'agent_2'
    }


def test_a_node_the_mission_has_not_is_refused_with_its_nodes():
    mission = resolve(load_mission(DEMO))
    with pytest.raises(ValueError, match=r"--param: no node 'agent_9' in this mission; its nodes "
                       r"are \['sim', 'agent_1'"):  # fmt: skip
        process_specs(mission, DEMO, None, {'agent_9': {'x': '1'}})
