"""The simulators' watch over their agents' processes (liveliness_watch.AgentLiveliness, used
by sim_node, coverage_sim_node, hex_sim_node and vorsearch_sim_node), with real DDS writers in
participants of their own and the mission clock moved by hand."""

import pytest
from sim_fakes import Lifeline
from testing_utils import wait_for

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_sim.liveliness_watch import AgentLiveliness

pytestmark = pytest.mark.node

LEASE_S = 0.5


def _timing(**kw):
    return parse_mission(
        {'timing': {'liveliness_lease_s': LEASE_S, 'agent_timeout_s': 5.0, **kw}}
    ).timing


def test_a_wheeled_robot_is_gone_when_either_of_its_two_processes_is(ros, request):
    clock = [0.0]
    watch = AgentLiveliness(ros.node('sim'), {1: 1, 2: 2}, _timing(), lambda: clock[0])
    lives = [Lifeline(ros, '/agent_1', LEASE_S), Lifeline(ros, '/agent_2', LEASE_S)]
    for life in lives:
        request.addfinalizer(life.die)
    wait_for(lambda: watch.core.seen == {1}, 10, ros.spin, 'agent 1 alive')
    assert 2 not in watch.core.seen  # one of its two processes is not enough
    wmr = Lifeline(ros, '/agent_2', LEASE_S)  # its wmr_node
    request.addfinalizer(wmr.die)
    wait_for(lambda: watch.core.seen == {1, 2}, 10, ros.spin, 'agent 2 alive')
    clock[0] = 1000.0  # however long they take to answer
    assert watch.failed((1, 2), silent=(1, 2)) == []
    wmr.die()
    wait_for(lambda: watch.core._lost_at.get(2) is not None, 10, ros.spin, 'the loss')
    assert watch.failed((1, 2), silent=()) == []  # within the lease
    clock[0] += LEASE_S + 0.01
    assert watch.failed((1, 2), silent=()) == [(2, f'without a live process for {LEASE_S} s')]


def test_an_agent_that_offers_no_liveliness_is_held_to_silence(ros):
    watch = AgentLiveliness(ros.node('sim'), {3: 1}, _timing(), lambda: 0.0)
    assert watch.failed((3,), silent=()) == []
    assert watch.failed((3,), silent=(3,)) == [(3, 'silent for 5.0 s')]


def test_the_silence_rule_ignores_liveliness(ros, request):
    watch = AgentLiveliness(ros.node('sim'), {1: 1}, _timing(failure='silence'), lambda: 0.0)
    life = Lifeline(ros, '/agent_1', LEASE_S)
    request.addfinalizer(life.die)
    assert ros.nodes[-1].count_subscribers('/agent_1/alive') == 0  # it does not even listen
    assert watch.failed((1,), silent=(1,)) == [(1, 'silent for 5.0 s')]


def test_the_start_waits_a_lease_for_an_agent_not_yet_heard(ros, request):
    watch = AgentLiveliness(ros.node('sim'), {1: 1, 2: 1}, _timing(), lambda: 0.0)
    assert watch.unheard() == [1, 2]
    assert watch.waiting(10.0)  # the first call starts the wait (the gate's clock)
    assert watch.waiting(10.0 + LEASE_S - 0.01)
    life = Lifeline(ros, '/agent_1', LEASE_S)
    request.addfinalizer(life.die)
    wait_for(lambda: watch.unheard() == [2], 10, ros.spin, 'agent 1 alive')
    assert watch.waiting(10.0 + LEASE_S - 0.01)  # agent 2 still unheard, within the lease
    assert not watch.waiting(10.0 + LEASE_S)  # bounded: the mission starts without it
    assert watch.start_note() == (
        f'no liveliness heard from agent(s) [2] within {LEASE_S} s: '
        'they are held to the silence rule (5.0 s)'
    )
    other = Lifeline(ros, '/agent_2', LEASE_S)
    request.addfinalizer(other.die)
    wait_for(lambda: watch.unheard() == [], 10, ros.spin, 'agent 2 alive')
    assert not watch.waiting(10.0) and watch.start_note() is None


def test_the_silence_rule_never_waits_at_the_start(ros):
    watch = AgentLiveliness(ros.node('sim'), {1: 1}, _timing(failure='silence'), lambda: 0.0)
    assert watch.unheard() == [] and not watch.waiting(0.0) and watch.start_note() is None
