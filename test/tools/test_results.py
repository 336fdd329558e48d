"""What a run leaves behind, without ROS: steps.csv's exact text, summary.png drawn without
pyplot state, and the outputs rebuilt from a bag written here with rosbags (types from the
source .msg files: no sourced workspace, no rclpy, no coopsearch_msgs build) and read back
with the types the bag itself holds."""

import json
import pathlib
import subprocess
import sys
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_sim.core.world import MissionState, StepRecord
from coopsearch_tools.outputs import steps_csv_text
from coopsearch_tools.results import outputs_from_bag, read_topic

ROOT = pathlib.Path(__file__).resolve().parents[2]
MSG_DIR = ROOT / 'src' / 'coopsearch_msgs' / 'msg'
W = 10  # grid width [cells]
TRUTH = [23, 67]  # the two targets' cells (row-major: col 3 row 2, col 7 row 6)


def _rec(step, state, found_true, found_false, agents):
    """A StepRecord; ``agents``: ``{id: (x_m, y_m, heading)}`` of the live agents."""
    ids = tuple(sorted(agents))
    return StepRecord(
        step=step,
        state=state,
        n_targets=2,
        found_true=found_true,
        found_false=found_false,
        live_agents=len(ids),
        positives=step % 2,
        cells_sensed=9 * len(ids),
        agent_ids=ids,
        x_m=tuple(agents[i][0] for i in ids),
        y_m=tuple(agents[i][1] for i in ids),
        heading_index=tuple(agents[i][2] for i in ids),
    )


RUNNING, FINISHED, ABORTED = MissionState.RUNNING, MissionState.FINISHED, MissionState.ABORTED
RETURNING, RECALLED = MissionState.RETURNING, MissionState.RECALLED
#: agent 2 drops out after step 1; positions with awkward binary expansions
RECORDS = [
    _rec(0, RUNNING, 0, 0, {1: (0.5, 0.5, 2), 2: (9.5, 0.5, 2)}),
    _rec(1, RUNNING, 0, 0, {1: (0.1 + 0.2, 1.5, 3), 2: (9.5, 2.0, 2)}),
    _rec(2, RUNNING, 1, 0, {1: (1.0 / 3.0, 2.5, 0)}),
    _rec(3, FINISHED, 2, 0, {1: (2.0, 1e-17, 7)}),
]

#: written by hand: the header, integers as such, floats as repr() (shortest round trip),
#: empty cells for an agent not taking part, '\n' line ends, nothing quoted
EXPECTED_CSV = (
    'step,state,found_true,found_false,live_agents,positives,cells_sensed,'
    'agent_1_x_m,agent_1_y_m,agent_1_heading,agent_2_x_m,agent_2_y_m,agent_2_heading\n'
    '0,RUNNING,0,0,2,0,18,0.5,0.5,2,9.5,0.5,2\n'
    '1,RUNNING,0,0,2,1,18,0.30000000000000004,1.5,3,9.5,2.0,2\n'
    '2,RUNNING,1,0,1,0,9,0.3333333333333333,2.5,0,,,\n'
    '3,FINISHED,2,0,1,1,9,2.0,1e-17,7,,,\n'
)


def test_steps_csv_text_is_exactly_the_documented_format():
    assert steps_csv_text(RECORDS, 2) == EXPECTED_CSV


def test_steps_csv_has_columns_for_every_agent_of_the_mission():
    text = steps_csv_text(RECORDS[:1], 3)
    header, row = text.splitlines()
    assert header.endswith('agent_3_x_m,agent_3_y_m,agent_3_heading')
    assert row.endswith(',,,') and row.count(',') == header.count(',')


def _mission():
    return resolve(
        parse_mission(
            {
                'name': 'results-test',
                'seed': 4,
                'steps': 10,
                'grid': {'width': W, 'height': 8},
                'targets': {'count': 2, 'regions': [[0, 0, 5, 5], [5, 3, 5, 5]]},
                # RECORDS' starts, and a speed that takes their longest move (3.0046 m)
                'agents': {'count': 2, 'start': [[0.5, 0.5, 2], [9.5, 0.5, 2]], 'speed': 4.0},
                'belief': {'scenario': 7},
            }
        )
    )


def _store():
    """Jazzy's types plus coopsearch_msgs read from the source tree (no build needed)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(MSG_DIR.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'coopsearch_msgs/msg/{path.stem}'))
    store.register(types)
    return store


def _write_bag(path, statuses, actions, belief=True, forged=(), late=()):
    """A bag as the recorder writes it: /mission/status, the targets, agent 1's belief and the
    agents' actions (``{agent: [(step, [(target_id, cell)])]}``), with the actions ``forged``
    ahead of them and ``late`` after them, each ``(topic's agent, claimed agent_id, step, turn,
    [(target_id, cell)])``.  A status is a StepRecord or ``(StepRecord, {field: value})`` to
    publish it changed."""
    from coopsearch_tools.bag import BagWriter, rosbags_qos

    store = _store()
    T = store.types
    hdr = T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](0, 0), frame_id='map')
    point = T['geometry_msgs/msg/Point']
    quat = T['geometry_msgs/msg/Quaternion'](0.0, 0.0, 0.0, 1.0)
    res = 1.0
    writer = BagWriter(path, store)
    t_ns = 1_000_000_000

    def put(topic, msgtype, msg, latched=False):
        nonlocal t_ns
        writer.add_topic(topic, msgtype, rosbags_qos(True, latched, 10))
        writer.write(topic, t_ns, store.serialize_cdr(msg, msgtype))
        t_ns += 1000

    poses = [
        T['geometry_msgs/msg/Pose'](point((q % W + 0.5) * res, (q // W + 0.5) * res, 0.0), quat)
        for q in TRUTH
    ]
    put(
        '/mission/targets',
        'geometry_msgs/msg/PoseArray',
        T['geometry_msgs/msg/PoseArray'](hdr, poses),
        True,
    )
    for r in statuses:
        r, over = r if isinstance(r, tuple) else (r, {})
        msg = T['coopsearch_msgs/msg/MissionStatus'](
            hdr, r.step, int(r.state), r.n_targets, r.found_true, r.found_false, r.live_agents,
            r.positives, r.cells_sensed, np.array(r.agent_ids, np.uint32),
            np.array(r.x_m, np.float64), np.array(r.y_m, np.float64),
            np.array(r.heading_index, np.int32),
        )  # fmt: skip
        for key, value in over.items():
            setattr(msg, key, value)
        put('/mission/status', 'coopsearch_msgs/msg/MissionStatus', msg)

    def put_action(agent, claimed, step, turn, found):
        declared = [
            T['coopsearch_msgs/msg/FoundTarget'](t, q, 0.95, step, claimed) for t, q in found
        ]
        msg = T['coopsearch_msgs/msg/AgentAction'](
            hdr, claimed, step, turn, 0.0, np.zeros(1, np.int8), [], declared, 0.001
        )
        put(f'/agent_{agent}/action', 'coopsearch_msgs/msg/AgentAction', msg)

    for action in forged:
        put_action(*action)
    for agent, steps in actions.items():
        for step, found in steps:
            declared = [
                T['coopsearch_msgs/msg/FoundTarget'](t, q, 0.95, step, agent) for t, q in found
            ]
            msg = T['coopsearch_msgs/msg/AgentAction'](
                hdr, agent, step, 0, 0.0, np.zeros(1, np.int8), [], declared, 0.001
            )
            put(f'/agent_{agent}/action', 'coopsearch_msgs/msg/AgentAction', msg)
    for action in late:
        put_action(*action)
    if belief:
        layers = np.zeros((3, 8, W), np.float32)
        layers[0, 2, 3] = 0.9
        belief_type = T['coopsearch_msgs/msg/BeliefMap']
        # the double-precision copy of the layers, where the message has one, stays empty
        double = {'data64': np.zeros(0)} if 'data64' in belief_type.__dataclass_fields__ else {}
        msg = belief_type(
            hdr, 1, 3, 7, 1.0, W, 8, T['geometry_msgs/msg/Pose'](point(0.0, 0.0, 0.0), quat),
            ['target_1', 'target_2', 'virtual'], layers.ravel(), **double,
        )  # fmt: skip
        put('/agent_1/belief', 'coopsearch_msgs/msg/BeliefMap', msg, True)
    writer.close()


#: agent 1 finds target 1 at its cell at step 1 and target 2 at step 2; agent 2 names a wrong
#: cell for target 1 at step 1, too late: a step's declarations are scored in agent order and
#: only the first declaration of a target counts (known number of targets, scenario 7)
ACTIONS = {1: [(0, []), (1, [(1, 23)]), (2, [(2, 67)])], 2: [(0, []), (1, [(1, 5)])]}


def test_outputs_rebuilt_from_a_bag(tmp_path):
    _write_bag(tmp_path / 'bag', RECORDS, ACTIONS)
    summary = outputs_from_bag(_mission(), tmp_path / 'bag', tmp_path / 'out', {'mode': 'x'})
    assert (tmp_path / 'out' / 'steps.csv').read_bytes() == EXPECTED_CSV.encode()
    metrics = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert metrics['mode'] == 'x' and metrics['mission'] == 'results-test' and metrics['seed'] == 4
    assert metrics['truth_cells'] == [[3, 2], [7, 6]]  # [col, row] of cells 23 and 67
    found = [
        (f['target_id'], f['cell'], f['step'], f['agent_id'], f['true']) for f in metrics['found']
    ]
    assert found == [(1, 23, 1, 1, True), (2, 67, 2, 1, True)]
    assert metrics['bag_message_counts'] == {
        '/mission/targets': 1,
        '/mission/status': 4,
        '/agent_1/action': 3,
        '/agent_2/action': 2,
        '/agent_1/belief': 1,
    }
    assert summary['outcome'] == 'FINISHED' and summary['found_over_time'] == [0, 0, 1, 2]
    assert (tmp_path / 'out' / 'summary.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_a_repeated_status_counts_once(tmp_path):
    statuses = [RECORDS[0], RECORDS[1], RECORDS[1], RECORDS[2], RECORDS[3], RECORDS[3]]
    _write_bag(tmp_path / 'bag', statuses, ACTIONS, belief=False)
    got = Counter()
    outputs_from_bag(_mission(), tmp_path / 'bag', tmp_path / 'out', {}, got)
    assert (tmp_path / 'out' / 'steps.csv').read_bytes() == EXPECTED_CSV.encode()
    assert not got


def test_statuses_out_of_the_simulators_order_are_not_its_own(tmp_path):
    """One publisher's messages reach the recorder in the order it sent them: step 2 before
    step 1 is not the simulator's, and without its own step 2 after step 1 the bag lacks one."""
    statuses = [RECORDS[0], RECORDS[2], RECORDS[1], RECORDS[3]]
    _write_bag(tmp_path / 'bag', statuses, ACTIONS, belief=False)
    with pytest.raises(RuntimeError, match=r'no sequence of statuses the simulator could have'):
        outputs_from_bag(_mission(), tmp_path / 'bag', tmp_path / 'out', {})


def test_a_bag_missing_a_step_is_refused(tmp_path):
    _write_bag(tmp_path / 'bag', [RECORDS[0], RECORDS[1], RECORDS[3]], ACTIONS)
    with pytest.raises(RuntimeError, match=r'misses mission status steps: got \[0, 1, 3\]'):
        outputs_from_bag(_mission(), tmp_path / 'bag', tmp_path / 'out', {})
    assert not (tmp_path / 'out' / 'steps.csv').exists()


def test_read_topic_of_a_topic_not_recorded_is_empty(tmp_path):
    _write_bag(tmp_path / 'bag', RECORDS, {}, belief=False)
    assert read_topic(tmp_path / 'bag', '/agent_1/action') == []
    assert [int(m.step) for _, m in read_topic(tmp_path / 'bag', '/mission/status')] == [
        0,
        1,
        2,
        3,
    ]


def test_summary_png_leaves_pyplot_alone(tmp_path):
    """In a fresh interpreter: drawing the summary never imports pyplot (no global figure
    state, no GUI backend chosen behind the caller's back)."""
    src = [
        str(ROOT / 'src' / p) for p in ('coopsearch_agent', 'coopsearch_sim', 'coopsearch_tools')
    ]
    code = (
        'import sys\n'
        f'sys.path[:0] = {src!r}\n'
        'import numpy as np\n'
        'from coopsearch_agent.core.mission.schema import parse_mission\n'
        'from coopsearch_tools.outputs import summary_png\n'
        "m = parse_mission({'name': 'p', 'seed': 1, 'grid': {'width': 6, 'height': 5},"
        " 'targets': {'count': 1, 'regions': [[0, 0, 3, 3]]}})\n"
        'belief = np.full((2, 5, 6), 0.1)\n'
        f"summary_png({str(tmp_path / 's.png')!r}, m, belief, ['target_1', 'virtual'], [7],"
        " {1: [(0.5, 0.5), (1.5, 0.5)]}, [{'cell': 7, 'true': True}], 'title')\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'\n"
    )
    proc = subprocess.run(
        [sys.executable, '-I', '-c', code], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / 's.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


# ----------------------------------------------------------------------------- hostile input
# Statuses and actions anyone on the domain could publish into the mission, recorded with it
# (a transient-local one, latched by an earlier launch in the same domain, comes first).
FAR_FUTURE = _rec(4_000_000_000, RUNNING, 0, 0, {1: (0.5, 0.5, 2)})
#: step 1 again with agent 2's arrays one entry short: zipped, it would drop agent 2's columns
SHORT_ARRAYS = (
    RECORDS[1],
    {'x': np.array([0.5], np.float64), 'heading_index': np.array([1], np.int32)},
)


@pytest.mark.parametrize(
    'statuses,dropped',
    [
        pytest.param(
            [(RECORDS[1], {'state': 9})] + RECORDS, {'malformed': 1}, id='latched-unknown-state'
        ),
        pytest.param(RECORDS + [FAR_FUTURE], {'not this mission': 1}, id='far-future-step'),
        pytest.param(RECORDS[:2] + [SHORT_ARRAYS] + RECORDS[2:], {'malformed': 1}, id='short'),
        pytest.param(
            RECORDS + [_rec(4, RUNNING, 2, 0, {1: (2.0, 1.0, 7)})],
            {'after the end': 1},
            id='a-step-after-the-end',
        ),
        pytest.param(
            RECORDS[:2] + [_rec(1, RUNNING, 0, 0, {1: (0.5, 0.5, 2)})] + RECORDS[2:],
            {'a second status of its step': 1},
            id='another-status-of-a-step',
        ),
        pytest.param(
            [_rec(2, RUNNING, 0, 0, {1: (0.5, 0.5, 2), 7: (0.5, 0.5, 2)})] + RECORDS,
            {'not this mission': 1},
            id='an-agent-the-mission-has-not',
        ),
        pytest.param(
            RECORDS + [_rec(2, RUNNING, 0, 0, {1: (10.0, 0.5, 2)})],
            {'not this mission': 1},
            id='outside-the-grid',
        ),
        # well-formed statuses of the mission's shape, within its steps: they would end it
        # early (steps.csv cut at step 2) or rewrite a row, and the launch would exit 0
        pytest.param(
            [replace(RECORDS[2], state=FINISHED)] + RECORDS,
            {'a second status of its step': 1},
            id='an-end-at-step-2-before-step-0',
        ),
        pytest.param(
            RECORDS[:3] + [replace(RECORDS[2], state=ABORTED)] + RECORDS[3:],
            {'a second status of its step': 1},
            id='a-copy-of-step-2-aborted-before-step-3',
        ),
        pytest.param(
            RECORDS[:3] + [_rec(2, ABORTED, 1, 0, {1: (5.0, 5.0, 0)})] + RECORDS[3:],
            {'a second status of its step': 1},
            id='an-end-of-step-2-elsewhere',
        ),
        pytest.param(
            RECORDS[:2] + [_rec(2, RUNNING, 1, 0, {1: (9.0, 7.0, 0)})] + RECORDS[2:],
            {'a second status of its step': 1},
            id='step-2-first-but-out-of-reach',
        ),
        pytest.param(
            [_rec(0, RUNNING, 0, 0, {1: (1.5, 0.5, 2), 2: (9.5, 0.5, 2)})] + RECORDS,
            {'a second status of its step': 1},
            id='step-0-first-but-not-at-the-starts',
        ),
        pytest.param(
            RECORDS[:2] + [_rec(2, RUNNING, 0, 0, {1: (1.0 / 3.0, 2.5, 0)})] + RECORDS[2:],
            {'a second status of its step': 1},
            id='step-2-first-with-fewer-found',
        ),
    ],
)
def test_statuses_not_of_the_mission_leave_the_rebuild_unchanged(tmp_path, statuses, dropped):
    _write_bag(tmp_path / 'bag', statuses, ACTIONS)
    got = Counter()
    summary = outputs_from_bag(_mission(), tmp_path / 'bag', tmp_path / 'out', {}, got)
    assert (tmp_path / 'out' / 'steps.csv').read_bytes() == EXPECTED_CSV.encode()
    assert dict(got) == dropped and summary['steps'] == 3


def test_the_actions_of_a_step_a_recall_ended_are_not_applied(tmp_path):
    """Recalled during step 1: the simulator dropped the step's actions (agent 1 had declared
    target 1 at its true cell) and flew the team home, finding nothing more."""
    home = [
        _rec(2, RETURNING, 0, 0, {1: (0.5, 0.5, 6), 2: (9.5, 0.5, 6)}),
        _rec(3, RECALLED, 0, 0, {1: (0.5, 0.5, 6), 2: (9.5, 0.5, 6)}),
    ]
    _write_bag(tmp_path / 'bag', RECORDS[:2] + home, ACTIONS)
    summary = outputs_from_bag(_mission(), tmp_path / 'bag', tmp_path / 'out', {})
    metrics = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert metrics['found'] == [] and summary['outcome'] == 'RECALLED'


def test_a_forged_end_of_the_last_step_is_not_the_simulators(tmp_path):
    """The chapter 4 simulator ends a search with a second status of its last step, equal to
    the first but for the state; an end of that step with other values is not its own."""
    running = replace(RECORDS[3], state=RUNNING)
    forged = replace(RECORDS[3], state=ABORTED, x_m=(2.5,))
    _write_bag(tmp_path / 'bag', RECORDS[:3] + [running, forged, RECORDS[3]], ACTIONS)
    got = Counter()
    outputs_from_bag(_mission(), tmp_path / 'bag', tmp_path / 'out', {}, got)
    assert (tmp_path / 'out' / 'steps.csv').read_bytes() == EXPECTED_CSV.encode()
    assert dict(got) == {'a second status of its step': 1}


@pytest.mark.parametrize(
    'forged',
    [
        pytest.param(replace(RECORDS[3], found_true=0), id='fewer-found-than-the-step-before'),
        # a failed agent that restarts comes back where it left (9.5, 2.0), never elsewhere
        pytest.param(
            _rec(3, FINISHED, 2, 0, {1: (2.0, 1e-17, 7), 2: (9.5, 4.0, 2)}),
            id='an-agent-back-elsewhere-than-it-left',
        ),
        # an abort comes as a second status of the step it ends, never as a new step
        pytest.param(replace(RECORDS[3], state=ABORTED), id='aborted-as-a-new-step'),
    ],
)
def test_without_the_actions_the_sequence_still_holds_the_team_and_its_finds(tmp_path, forged):
    """The records alone (the launcher's last progress line reads them so): a forged end of
    step 3, first in the bag, that the simulator cannot have published after step 2."""
    from coopsearch_tools.results import step_records

    _write_bag(tmp_path / 'bag', RECORDS[:3] + [forged, RECORDS[3]], {}, belief=False)
    got = Counter()
    status = read_topic(tmp_path / 'bag', '/mission/status')
    assert step_records(status, 'bag', _mission(), got) == RECORDS
    assert dict(got) == {'a second status of its step': 1}


def test_without_the_truth_a_recalled_step_applies_no_action(tmp_path):
    """accepted_found (what the video draws, from a bag without the truth): the actions of a
    step a recall ended are not the simulator's declarations."""
    from coopsearch_tools.results import accepted_found

    home = _rec(2, RETURNING, 0, 0, {1: (0.5, 0.5, 6), 2: (9.5, 0.5, 6)})
    _write_bag(tmp_path / 'bag', [], ACTIONS, belief=False)
    actions = {i: read_topic(tmp_path / 'bag', f'/agent_{i}/action') for i in (1, 2)}
    assert accepted_found(RECORDS[:2] + [home], actions) == []
    got = accepted_found(RECORDS, actions)
    assert [(f.target_id, f.cell, f.step, f.agent_id) for f in got] == [
        (1, 23, 1, 1),
        (2, 67, 2, 1),
    ]


def test_the_same_step_again_ending_the_mission_is_its_final_status(tmp_path):
    """The chapter 4 simulator ends a search still running with a second status of the last
    step: that one, not the first, is the final row."""
    running = _rec(3, RUNNING, 2, 0, {1: (2.0, 1e-17, 7)})
    _write_bag(tmp_path / 'bag', RECORDS[:3] + [running, RECORDS[3]], ACTIONS)
    got = Counter()
    outputs_from_bag(_mission(), tmp_path / 'bag', tmp_path / 'out', {}, got)
    assert (tmp_path / 'out' / 'steps.csv').read_bytes() == EXPECTED_CSV.encode()
    assert not got


def test_a_bag_without_the_final_status_is_refused(tmp_path):
    _write_bag(tmp_path / 'bag', RECORDS[:3] + [FAR_FUTURE], ACTIONS)
    with pytest.raises(RuntimeError, match=r'misses mission status steps: no FINISHED or TIMED'):
        outputs_from_bag(_mission(), tmp_path / 'bag', tmp_path / 'out', {})
    assert not (tmp_path / 'out' / 'steps.csv').exists()


def test_the_rebuild_cli_fails_loudly_when_the_missions_steps_are_missing(tmp_path, capsys):
    from coopsearch_agent.mission_io import dump_mission
    from coopsearch_tools.results import main

    _write_bag(tmp_path / 'bag', [RECORDS[0], RECORDS[3], FAR_FUTURE], ACTIONS)
    (tmp_path / 'config.yaml').write_text(dump_mission(_mission()))
    assert main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert 'misses mission status steps: got [0, 3]... up to the final step 3' in err, err


@pytest.mark.parametrize(
    'forged,late',
    [
        pytest.param([(1, 99, 0, 0, [(2, 67)])], [], id='agent-99-on-agent-1s-topic'),
        pytest.param([(1, 0, 0, 0, [(2, 67)])], [], id='agent-0-on-agent-1s-topic'),
        pytest.param([(1, 1, 1, 5, [(2, 67)])], [], id='a-bad-turn'),
        pytest.param([(2, 2, 1, 0, [(2, 67)])], [], id='an-agent-that-failed-in-the-step'),
        pytest.param([], [(1, 1, 0, 0, [(1, 23), (2, 67)])], id='a-second-action-of-a-step'),
        # well-formed, on agent 1's topic with its id, of a step agent 1 was live in, first in
        # the bag for its step: published while the simulator was at an earlier step (refused
        # as too far ahead), it finds target 2 at its true cell a step early
        pytest.param([(1, 1, 1, 0, [(2, 67)])], [], id='an-action-ahead-of-its-step'),
        pytest.param([(1, 1, 2, 0, [(1, 5)])], [], id='a-false-find-ahead-of-its-step'),
    ],
)
def test_the_found_list_holds_only_what_the_simulator_accepted(tmp_path, forged, late):
    """Each forged action, if taken, would find target 2 at its true cell before agent 1 does
    at step 2; the simulator refused them all (agent 2 dropped out during step 1: it is not in
    the record of step 2)."""
    _write_bag(tmp_path / 'bag', RECORDS, ACTIONS, forged=forged, late=late)
    outputs_from_bag(_mission(), tmp_path / 'bag', tmp_path / 'out', {})
    metrics = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    found = [
        (f['target_id'], f['cell'], f['step'], f['agent_id'], f['true']) for f in metrics['found']
    ]
    assert found == [(1, 23, 1, 1, True), (2, 67, 2, 1, True)]
