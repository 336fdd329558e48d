"""The readers of /mission/status accept the mission control states: the results rebuild's
step records (a recall's flight home may run past the mission's ``steps``, an abort ends the
step it comes in) and the launcher's progress bar.  Statuses are the simulator's own messages
(``status_msg``) of a world driven here, so every reader sees what a launch would publish."""

import io
from dataclasses import replace

import pytest

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_sim.conversions import status_msg
from coopsearch_sim.core.recall import recall_step_limit
from coopsearch_sim.core.world import MissionSim, MissionState
from coopsearch_tools.launcher import Progress
from coopsearch_tools.outputs import mission_summary, steps_csv_text
from coopsearch_tools.results import status_problem, step_records

pytestmark = pytest.mark.node
STEPS = 6


def mission():
    return resolve(
        parse_mission(
            {
                'seed': 3,
                'steps': STEPS,
                'grid': {'width': 40, 'height': 40},
                'targets': {'count': 2, 'region_size': 5},
                'agents': {'count': 2, 'start': [[10.0, 0.5, 2], [30.0, 0.5, 2]]},
            }
        )
    )


def statuses(sim, records) -> list:
    return [(k, status_msg(r, sim.mission.timing.dt_s)) for k, r in enumerate(records)]


def test_a_recall_past_the_last_step_is_rebuilt_whole():
    m = mission()
    sim = MissionSim(m)
    records = [sim.record()]
    for _ in range(STEPS - 1):  # one step before the limit
        sim.advance({1: 0, 2: 0}, {}, [])  # straight north, away from the starts
        records.append(sim.record())
    sim.recall()
    while not sim.done:
        sim.return_step()
        records.append(sim.record())
    assert records[-1].step > STEPS and records[-1].state is MissionState.RECALLED
    got = step_records(statuses(sim, records), 'bag', m)
    assert got == records
    assert [r.state.name for r in got[STEPS:]] == ['RETURNING'] * (len(got) - STEPS - 1) + [
        'RECALLED'
    ]
    assert mission_summary(got, sim.truth, 40)['outcome'] == 'RECALLED'
    assert steps_csv_text(got, 2).splitlines()[-1].startswith(f'{records[-1].step},RECALLED,')


#: The last step a status of the test mission may have in a recall: 6 + ceil(hypot(40, 40) /
#: 3) + 2 * 8 turning steps (core/recall.py's bound).
LIMIT = 41


@pytest.mark.parametrize(
    'state,step,problem',
    [
        pytest.param(MissionState.RUNNING, STEPS, None, id='running-at-steps'),
        pytest.param(MissionState.RUNNING, STEPS + 1, 'not this mission', id='running-past'),
        pytest.param(MissionState.TIMED_OUT, STEPS + 1, 'not this mission', id='timed-out-past'),
        pytest.param(MissionState.RETURNING, STEPS + 1, None, id='returning-past-steps'),
        pytest.param(MissionState.RECALLED, LIMIT, None, id='recalled-at-the-limit'),
        pytest.param(MissionState.RECALLED, LIMIT + 1, 'not this mission', id='past-the-limit'),
        pytest.param(MissionState.ABORTED, LIMIT, None, id='aborted-on-the-way-home'),
    ],
)
def test_how_far_past_the_steps_a_status_may_be(state, step, problem):
    m = mission()
    sim = MissionSim(m)
    assert STEPS + recall_step_limit(sim.motion) == LIMIT
    rec = replace(sim.record(), state=state, step=step)
    assert status_problem(rec, m) == problem


def test_an_abort_replaces_the_running_status_of_its_step():
    m = mission()
    sim = MissionSim(m)
    records = [sim.record()]
    for _ in range(3):
        sim.advance({1: 1, 2: -1}, {}, [])
        records.append(sim.record())
    sim.abort()
    aborted = sim.record()
    # the simulator publishes step 3 twice: RUNNING, then ABORTED
    got = step_records(statuses(sim, records + [aborted]), 'bag', m)
    assert got == records[:3] + [aborted] and got[-1].state is MissionState.ABORTED


def test_a_late_joiner_comes_in_at_its_start_at_its_step():
    """Agent 2 joins at step 2 (``agents.join_steps``): absent from the statuses before, at
    its start in that of step 2; a forged status of step 1 with it already there is not the
    simulator's (first in the bag, it would take step 1's row), nor is one of step 2 with it
    in another pose."""
    raw = {
        'seed': 3,
        'steps': 4,
        'grid': {'width': 40, 'height': 40},
        'targets': {'count': 2, 'region_size': 5},
        'agents': {'count': 2, 'start': [[10.0, 0.5, 2], [30.0, 0.5, 2]], 'join_steps': [0, 2]},
    }
    m = resolve(parse_mission(raw))
    sim = MissionSim(m)
    records = [sim.record()]
    while not sim.done:
        sim.advance({i: 0 for i in sim.live_ids()}, {}, [])
        records.append(sim.record())
    assert [r.agent_ids for r in records] == [(1,), (1,), (1, 2), (1, 2), (1, 2)]
    early = replace(records[2], step=1, x_m=(records[1].x_m[0],) + records[2].x_m[1:])
    early = replace(early, y_m=(records[1].y_m[0],) + records[2].y_m[1:])
    # and one of step 2 with agent 2 at its start but turned (its moves would still fit)
    away = replace(records[2], heading_index=(records[2].heading_index[0], 3))
    forged = [records[0], early, records[1], away] + records[2:]
    assert step_records(statuses(sim, forged), 'bag', m) == records


@pytest.mark.parametrize('final', [MissionState.ABORTED, MissionState.RECALLED], ids=str)
def test_the_progress_bar_ends_with_a_control_state(final):
    sim = MissionSim(mission())
    stream = io.StringIO()
    bar = Progress(STEPS, stream)
    bar(sim.record())
    last = replace(sim.record(), state=final, step=2)
    bar(last)
    assert bar.finished and bar.bar is None
    assert (
        stream.getvalue()
        .splitlines()[-1]
        .startswith(f'step 2/{STEPS}  found 0/2 (+0 false)  live agents 2  [{final.name}]')
    )
