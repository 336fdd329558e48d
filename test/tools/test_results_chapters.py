"""The chapter 4-6 results rebuild on message lists (``coverage_sequence``, ``hex_sequence``,
``vorsearch_sequence``: ``coopsearch_tools.results``' ``metrics_chain``, ``team_sequence`` and
``agent_sequence`` underneath).

The simulator's own messages are built as its nodes build them (the simulators' and the agents'
converters) from the cores' records: an uninterrupted mission, one the operator aborted or
recalled (the cores' ``abort``, ``recall`` and ``return_step``, published in the node's order),
and the same lists with messages published into the mission by someone else, which must leave
the rebuild as it was and be counted by reason.  The expected records are the cores', never the
rebuild's."""

import copy
import dataclasses
import itertools

import pytest
from geometry_msgs.msg import Point, Vector3

from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import hex_conversions as hconv
from coopsearch_agent import topics
from coopsearch_agent.core.hex.agent import HexAgentCore, hex_params
from coopsearch_agent.core.hex.grid import HexGrid
from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_msgs.msg import VorSearchStatus
from coopsearch_sim import hex_conversions as hsconv
from coopsearch_sim import vorsearch_conversions as vsconv
from coopsearch_sim.core.hex_world import HexRecord, HexWorld
from coopsearch_sim.core.world import MissionState
from coopsearch_sim.readers import status_from_msg
from coopsearch_tools.coverage_outputs import coverage_sequence
from coopsearch_tools.coverage_runner import run_coverage
from coopsearch_tools.hex_outputs import hex_sequence
from coopsearch_tools.hex_runner import agent_record
from coopsearch_tools.results import SEQUENCE_DROPS
from coopsearch_tools.vorsearch_outputs import agent_records_from_status, vorsearch_sequence
from coopsearch_tools.vorsearch_runner import run_vorsearch

HEX = {
    'name': 'hex-rebuild', 'seed': 1, 'steps': 16,
    'grid': {'width': 12, 'height': 10, 'resolution_m': 1.0},
    'targets': {'count': 3, 'region_size': 5},
    'agents': {'count': 3},
    'sensor': {'model': 'bernoulli', 'gamma': 0.9, 'epsilon': 0.1, 'footprint': 1},
    'belief': {'scenario': 1, 'threshold': 0.9},
    'planner': {'kind': 'dp', 'T': 3},
    'hex': {'enabled': True, 'structure': 'scattered', 'fuel': 30.0},
}  # fmt: skip
VOR = {
    'name': 'vor-rebuild', 'seed': 1, 'agents': {'count': 3},
    'vorsearch': {'enabled': True, 'width_m': 2.0, 'height_m': 2.0, 'cell_m': 0.1,
                  'total': 400.0, 'cap_s': 4.0},
}  # fmt: skip
COV = {
    'name': 'cov-rebuild', 'seed': 3, 'steps': 20,
    'grid': {'width': 24, 'height': 24, 'resolution_m': 10.0},
    'targets': {'count': 2, 'region_size': 6},
    'agents': {'count': 2, 'speed': 1.0, 'phi_deg': 45.0, 'n_headings': 8,
               'start': [[0.5, 0.5, 1], [1.5, 0.5, 1]]},
    'sensor': {'gamma': 0.9, 'epsilon': 0.1, 'footprint': 3},
    'planner': {'kind': 'dp', 'T': 3, 'cooperation': 'geometric'},
    'record': {'belief_every': 1},
    'coverage': {'service_count': 2, 'sigma_m': 40.0, 'search_start_s': 1.0,
                 'decision_period_s': 1.0, 'duration_s': 6.0, 'metrics_period_s': 0.5},
}  # fmt: skip
STATUS = topics.STATUS


def _agent_topic(i: int, rel: str) -> str:
    return f'{topics.agent_ns(i)}/{rel}'


def _hex_order(agent_records) -> list:
    return sorted(agent_records, key=lambda r: (r.step, r.agent))


def _no_drops(dropped: dict) -> bool:
    return not any(sum(c.values()) for c in dropped.values())


def _with(got: dict, topic: str, where: int, *msgs) -> dict:
    """``got`` with ``msgs`` on ``topic`` at position ``where`` (stamped as their neighbour)."""
    out = {k: list(v) for k, v in got.items()}
    t = out[topic][min(where, len(out[topic]) - 1)][0]
    out[topic][where:where] = [(t, m) for m in msgs]
    return out


def _copy(msg, **fields):
    out = copy.deepcopy(msg)
    for name, value in fields.items():
        setattr(out, name, value)
    return out


# ---- chapter 5 ------------------------------------------------------------------------------


def hex_mission(abort_at=None, recall_at=None):
    """The messages of a chapter 5 mission as ``hex_sim_node`` and its agents publish them
    (a step's metrics and status, then every agent's ``hex/status`` of it), run to its end,
    aborted at step ``abort_at`` once the agents had decided it, or recalled at step
    ``recall_at`` (the flight home, a step's metrics and status at a time); with the records
    the world and the agents made (the agents' of the steps the world applied)."""
    m = resolve(parse_mission(HEX))
    world, params = HexWorld(m), hex_params(m)
    grid, res, dt = HexGrid(m.grid.width, m.grid.height), m.grid.resolution_m, m.timing.dt_s
    agents = [HexAgentCore(params, i) for i in range(m.agents.count)]
    declared = [set() for _ in agents]
    stamp = itertools.count()
    names = [_agent_topic(i + 1, topics.HEX_STATUS) for i in range(len(agents))]
    got = {topics.METRICS_HEX: [], STATUS: [], **{n: [] for n in names}}
    records, agent_records = [], []

    def publish(metrics=True):
        record = HexRecord(world.metrics(), world.score(declared))
        if metrics:
            records.append(record)
            got[topics.METRICS_HEX].append((next(stamp), hsconv.metrics_msg(record, dt)))
        status = hsconv.hex_status_msg(record, grid, len(world.targets), world.done, res, dt)
        status.state = int(world.state)
        got[STATUS].append((next(stamp), status))

    publish()
    while not world.done:
        k = world.step
        shares = [a.sense(s, r) for a, (s, r) in zip(agents, world.observe())]
        steps = [a.decide(inbox) for a, inbox in zip(agents, world.route(shares))]
        for i, d in enumerate(steps):
            fuel = agents[i].state.fuel
            got[names[i]].append((next(stamp), hconv.status_msg(i, k, fuel, d, dt)))
        if k == abort_at:
            world.abort()
            publish(metrics=False)  # the same step again, ABORTED
            break
        if k == recall_at:
            world.recall()
            while not world.done:
                world.return_step()
                publish()
            break
        for i, d in enumerate(steps):
            declared[i].update(d.newly_found)
            agent_records.append(agent_record(k, i, agents[i].state.fuel, d))
        world.apply([d.action for d in steps])
        publish()
    return m, got, records, agent_records


@pytest.fixture(scope='module')
def hex_run():
    return hex_mission()


def test_hex_an_uninterrupted_mission_is_its_worlds_and_agents_records(hex_run):
    m, got, records, agent_records = hex_run
    dropped = {}
    seq, agents = hex_sequence(m, got, 'here', dropped)
    assert list(seq.records) == records and len(records) == m.steps + 1
    assert _hex_order(agents) == agent_records and len(agents) == m.agents.count * m.steps
    assert seq.final.state is MissionState.TIMED_OUT and seq.applied == m.steps
    assert _no_drops(dropped)


@pytest.mark.parametrize('k', [0, 5])
def test_hex_an_abort_keeps_its_steps_and_the_decisions_applied(k):
    m, got, records, agent_records = hex_mission(abort_at=k)
    dropped = {}
    seq, agents = hex_sequence(m, got, 'here', dropped)
    assert list(seq.records) == records and len(records) == k + 1
    # the agents' statuses of step k are in the messages, but their actions were not applied
    assert all(got[_agent_topic(i, topics.HEX_STATUS)][-1][1].step == k for i in (1, 2, 3))
    assert _hex_order(agents) == agent_records and {r.step for r in agents} == set(range(k))
    assert seq.final.state is MissionState.ABORTED and seq.final.step == k
    assert _no_drops(dropped)  # the agents' decisions of step k are no one's forgery


def test_hex_a_recall_holds_the_flight_home():
    m, got, records, agent_records = hex_mission(recall_at=4)
    seq, agents = hex_sequence(m, got, 'here', {})
    assert list(seq.records) == records and len(records) > 5
    states = [s.state for _, s in got[STATUS]]
    assert states[5:-1] == [MissionState.RETURNING] * (len(states) - 6)
    assert seq.final.state is MissionState.RECALLED and seq.final.step == len(records) - 1
    assert _hex_order(agents) == agent_records and seq.applied == 4


def _four(msg):
    """``msg`` with a fourth agent (every per-agent array one longer)."""
    return _copy(
        msg,
        agent_ids=[1, 2, 3, 4],
        cells=[*msg.cells, 50],
        headings=[*msg.headings, 0],
        fuel=[*msg.fuel, 30.0],
        refuel_left=[*msg.refuel_left, 0],
    )


def test_hex_a_forged_end_of_the_aborted_step_is_not_the_simulators():
    m, got, records, _ = hex_mission(abort_at=5)
    ended = got[STATUS][-1][1]
    forged = _copy(ended, found_true=ended.found_true + 1)
    dropped = {}
    seq, _ = hex_sequence(m, _with(got, STATUS, len(got[STATUS]) - 1, forged), 'here', dropped)
    assert list(seq.records) == records and seq.final == status_from_msg(ended)
    assert dict(dropped[STATUS]) == {'out of sequence': 1}


def test_hex_an_end_the_simulator_never_publishes_ends_nothing():
    m, got, _, _ = hex_mission(abort_at=5)
    lost = {**got, STATUS: got[STATUS][:-1]}  # the recorder lost the ABORTED status
    with pytest.raises(RuntimeError, match='misses /metrics/hex steps'):
        hex_sequence(m, lost, 'here', {})
    forged = _copy(lost[STATUS][-1][1], state=int(MissionState.TIMED_OUT))  # before `steps`
    with pytest.raises(RuntimeError, match='misses /metrics/hex steps'):
        hex_sequence(m, _with(lost, STATUS, len(lost[STATUS]), forged), 'here', {})


def _hex_forged_step(got, k, **change):
    """A forged /metrics/hex of step ``k`` changed by ``change`` (metrics fields), with the
    status that agrees with it: both placed just before the simulator's own of step k."""
    metrics = got[topics.METRICS_HEX][k][1]
    fake = _copy(metrics, **change)
    m = resolve(parse_mission(HEX))
    grid = HexGrid(m.grid.width, m.grid.height)
    xy = grid.map_xy(list(fake.cells), m.grid.resolution_m)
    status = _copy(
        got[STATUS][k][1], x=[float(v) for v in xy[:, 0]], y=[float(v) for v in xy[:, 1]]
    )
    out = _with(got, topics.METRICS_HEX, k, fake)
    return _with(out, STATUS, k, status)


def _hex_cases():
    mh, hs = topics.METRICS_HEX, _agent_topic(1, topics.HEX_STATUS)

    def metrics(got, k):
        return got[mh][k][1]

    def status(got, k):
        return got[STATUS][k][1]

    def agent(got, k):
        return got[hs][k][1]

    return [
        pytest.param(
            lambda g: _with(g, mh, 6, _copy(metrics(g, 6), cells=list(metrics(g, 6).cells)[:2])),
            {mh: {'malformed': 1}},
            id='metrics-with-an-array-short',
        ),
        pytest.param(
            lambda g: _with(g, mh, 9, _copy(metrics(g, 3), uncertainty=1.5)),
            {mh: {'out of sequence': 1}},
            id='a-second-metrics-of-a-step-past',
        ),
        pytest.param(
            lambda g: _with(g, mh, 2, _copy(metrics(g, 3), step=10**6)),
            {mh: {'after the end': 1}},
            id='a-far-future-step',
        ),
        pytest.param(
            lambda g: _with(g, mh, 4, _four(metrics(g, 4))),
            {mh: {'not this mission': 1}},
            id='another-team',
        ),
        pytest.param(
            lambda g: _with(g, mh, 4, _copy(metrics(g, 4), cells=[0, 1, 5000])),
            {mh: {'not this mission': 1}},
            id='a-cell-off-the-grid',
        ),
        pytest.param(
            lambda g: _with(g, mh, 8, metrics(g, 7)),
            {},
            id='a-repeat-is-no-news',
        ),
        pytest.param(
            # an agent teleported, its status agreeing: not a move the world can make
            lambda g: _hex_forged_step(g, 5, cells=[119, *list(metrics(g, 5).cells)[1:]]),
            {mh: {'out of sequence': 1}, STATUS: {'out of sequence': 1}},
            id='a-forged-step-whose-agent-jumps',
        ),
        pytest.param(
            # its status is the real one's (the same cells): a repeat, no news
            lambda g: _hex_forged_step(g, 5, fuel_outs=metrics(g, 5).fuel_outs + 7),
            {mh: {'out of sequence': 1}},
            id='a-forged-step-whose-total-the-next-step-undoes',
        ),
        pytest.param(
            lambda g: _with(g, STATUS, 6, _copy(status(g, 6), state=int(MissionState.RECALLED))),
            {STATUS: {'out of sequence': 1}},
            id='a-forged-recall-ahead-of-the-steps-status',
        ),
        pytest.param(
            lambda g: _with(
                g, STATUS, len(g[STATUS]) - 1, _copy(status(g, -1), x=[0.5, *status(g, -1).x[1:]])
            ),
            {STATUS: {'out of sequence': 1}},
            id='a-forged-time-out-with-an-agent-elsewhere',
        ),
        pytest.param(
            lambda g: _with(g, mh, 0, _copy(metrics(g, 0), shares_sent=1)),
            {mh: {'out of sequence': 1}},
            id='a-forged-start-with-a-share-counted',
        ),
        pytest.param(
            lambda g: _with(g, STATUS, 4, _copy(status(g, 3), state=int(MissionState.ABORTED))),
            {STATUS: {'out of sequence': 1}},
            id='a-forged-end-of-a-running-step',
        ),
        pytest.param(
            lambda g: _with(g, STATUS, 3, _copy(status(g, 3), state=int(MissionState.TIMED_OUT))),
            {STATUS: {'out of sequence': 1}},
            id='a-forged-time-out-before-the-steps',
        ),
        pytest.param(
            lambda g: _with(g, STATUS, 3, _copy(status(g, 3), state=99)),
            {STATUS: {'malformed': 1}},
            id='a-status-of-an-unknown-state',
        ),
        pytest.param(
            lambda g: _with(g, hs, 3, _copy(agent(g, 3), agent_id=2)),
            {hs: {'not this mission': 1}},
            id='another-agents-status-on-its-topic',
        ),
        pytest.param(
            lambda g: _with(g, hs, 3, _copy(agent(g, 3), mode=9)),
            {hs: {'malformed': 1}},
            id='an-agent-status-of-an-unknown-mode',
        ),
        pytest.param(
            lambda g: _with(g, hs, 9, _copy(agent(g, 2), fuel=1.0)),
            {hs: {'out of sequence': 1}},
            id='a-second-agent-status-of-a-step-past',
        ),
        pytest.param(
            lambda g: _with(g, hs, 1, _copy(agent(g, 2), step=500)),
            {hs: {'after the end': 1}},
            id='an-agent-status-of-a-future-step',
        ),
    ]


@pytest.mark.parametrize(('disturb', 'want'), _hex_cases())
def test_hex_messages_published_by_someone_else_leave_the_rebuild_unchanged(
    hex_run, disturb, want
):
    m, got, records, agent_records = hex_run
    dropped = {}
    seq, agents = hex_sequence(m, disturb(got), 'here', dropped)
    assert list(seq.records) == records and _hex_order(agents) == agent_records
    assert seq.final == status_from_msg(got[STATUS][-1][1])
    assert {t: dict(c) for t, c in dropped.items() if c} == want
    assert all(set(c) <= set(SEQUENCE_DROPS) for c in dropped.values())


@pytest.mark.parametrize(
    ('topic', 'match'),
    [
        pytest.param(topics.METRICS_HEX, 'misses /metrics/hex steps', id='a-metrics-step'),
        pytest.param(STATUS, 'misses /metrics/hex steps', id='a-status-step'),
        pytest.param(
            _agent_topic(2, topics.HEX_STATUS), 'agent_2/hex/status in here misses', id='agent'
        ),
    ],
)
def test_hex_a_step_missing_fails_the_rebuild_naming_the_topic(hex_run, topic, match):
    m, got, _, _ = hex_run
    holed = {**got, topic: got[topic][:4] + got[topic][5:]}
    with pytest.raises(RuntimeError, match=match):
        hex_sequence(m, holed, 'here', {})


# ---- chapter 6 ------------------------------------------------------------------------------


def _vor_status_msg(r) -> VorSearchStatus:
    """An agent's ``vorsearch/status`` with the fields of its AgentStepRecord."""
    msg = VorSearchStatus(
        agent_id=r.agent_id,
        step=r.step,
        mode=r.mode,
        stalled=r.stalled,
        has_q_star=r.q_star is not None,
        mass=r.mass,
        n_cells=r.n_cells,
        error_inner=r.error_inner,
        error_total=r.error_total,
        saturated=r.saturated,
        governed=r.governed,
        governor_infeasible=r.infeasible,
        collisions=r.collisions,
        min_distance=r.min_distance,
    )
    if r.q_star is not None:
        msg.q_star = Point(x=r.q_star[0], y=r.q_star[1])
    msg.centroid = Point(x=r.centroid[0], y=r.centroid[1])
    msg.accel = Vector3(x=r.ux, y=r.uy)
    return msg


@pytest.fixture(scope='module')
def vor_run():
    """A chapter 6 mission's messages as ``vorsearch_sim_node`` and its agents publish them,
    from the in-process run's records (its last scan done, no command after it)."""
    m = resolve(parse_mission(VOR))
    res = run_vorsearch(m)
    dt_ns = cconv.dt_ns(m.vorsearch.dt_s)
    stamp = itertools.count()
    got = {topics.METRICS_VORSEARCH: [], STATUS: []}
    for i in range(1, m.agents.count + 1):
        got[_agent_topic(i, topics.VORSEARCH_STATUS)] = []
    by_step = {}
    for r in res.agent_records:
        by_step.setdefault(r.step, []).append(r)
    for rec in res.records:
        got[topics.METRICS_VORSEARCH].append(
            (next(stamp), vsconv.metrics_msg(rec.step * dt_ns, rec))
        )
        got[STATUS].append((next(stamp), vsconv.status_msg(rec.step * dt_ns, rec)))
        for r in sorted(by_step.get(rec.step, ()), key=lambda r: r.agent_id):
            msg = _vor_status_msg(r)
            assert agent_records_from_status([msg]) == [r]  # the reader's round trip
            got[_agent_topic(r.agent_id, topics.VORSEARCH_STATUS)].append((next(stamp), msg))
    assert res.records[-1].done and len(res.records) > 12
    return m, got, res.records, res.agent_records


def test_vorsearch_an_uninterrupted_mission_is_the_runs_records(vor_run):
    m, got, records, agent_records = vor_run
    dropped = {}
    seq, agents = vorsearch_sequence(m, got, 'here', dropped)
    assert list(seq.records) == records
    assert sorted(agents, key=lambda r: (r.step, r.agent_id)) == sorted(
        agent_records, key=lambda r: (r.step, r.agent_id)
    )
    assert seq.final.state in (MissionState.FINISHED, MissionState.TIMED_OUT)
    assert _no_drops(dropped)


def _aborted_at(got, k: int) -> dict:
    """The messages of the mission aborted at scan ``k`` after its agents had sent their
    commands of it: scans 0..k, the status of k again ABORTED, the agents' statuses to k."""
    out = {}
    for topic, msgs in got.items():
        out[topic] = [(t, msg) for t, msg in msgs if msg.step <= k]
    t, last = out[STATUS][-1]
    out[STATUS].append((t, _copy(last, state=int(MissionState.ABORTED))))
    return out


def test_vorsearch_an_abort_keeps_its_scans_and_the_commands_applied(vor_run):
    m, got, records, agent_records = vor_run
    dropped = {}
    seq, agents = vorsearch_sequence(m, _aborted_at(got, 7), 'here', dropped)
    assert list(seq.records) == records[:8]
    assert set(agents) == {r for r in agent_records if r.step < 7}
    assert seq.final.state is MissionState.ABORTED and seq.applied == 7
    assert _no_drops(dropped)


def test_vorsearch_an_end_the_simulator_never_publishes_ends_nothing(vor_run):
    m, got, _, _ = vor_run
    aborted = _aborted_at(got, 7)
    lost = {**aborted, STATUS: aborted[STATUS][:-1]}  # the recorder lost the ABORTED status
    forged = _copy(lost[STATUS][-1][1], state=int(MissionState.FINISHED))  # a scan not done
    with pytest.raises(RuntimeError, match='misses /metrics/vorsearch steps'):
        vorsearch_sequence(m, _with(lost, STATUS, len(lost[STATUS]), forged), 'here', {})


def _vor_cases():
    mv, vs = topics.METRICS_VORSEARCH, _agent_topic(3, topics.VORSEARCH_STATUS)

    def metrics(got, k):
        return got[mv][k][1]

    def status(got, k):
        return got[STATUS][k][1]

    return [
        pytest.param(
            lambda g: _with(g, mv, 5, _copy(metrics(g, 5), vx=[0.0])),
            {mv: {'malformed': 1}},
            id='metrics-with-an-array-short',
        ),
        pytest.param(
            lambda g: _with(g, mv, 5, _copy(metrics(g, 5), error=float('nan'))),
            {mv: {'malformed': 1}},
            id='a-nan',
        ),
        pytest.param(
            lambda g: _with(g, mv, 9, _copy(metrics(g, 4), error=0.5)),
            {mv: {'out of sequence': 1}},
            id='a-second-scan-of-a-step-past',
        ),
        pytest.param(
            lambda g: _with(g, mv, 1, _copy(metrics(g, 4), step=10**5)),
            {mv: {'after the end': 1}},
            id='a-far-future-scan',
        ),
        pytest.param(
            lambda g: _with(g, mv, 3, _copy(metrics(g, 3), x=[9.0, *metrics(g, 3).x[1:]])),
            {mv: {'not this mission': 1}},
            id='an-agent-outside-the-walls',
        ),
        pytest.param(
            # a forged scan with its status ahead of the real one: its clamps do not add up
            lambda g: _with(
                _with(g, mv, 4, _copy(metrics(g, 4), clamps=3)), STATUS, 4, status(g, 4)
            ),
            {mv: {'out of sequence': 1}},
            id='a-forged-scan-whose-clamps-do-not-add-up',
        ),
        pytest.param(
            lambda g: _with(
                _with(g, mv, 0, _copy(metrics(g, 0), x=[0.5, *metrics(g, 0).x[1:]])),
                STATUS,
                0,
                _copy(status(g, 0), x=[0.5, *status(g, 0).x[1:]]),
            ),
            {mv: {'out of sequence': 1}, STATUS: {'out of sequence': 1}},
            id='a-forged-start-elsewhere',
        ),
        pytest.param(
            lambda g: _with(g, STATUS, 5, _copy(status(g, 5), state=int(MissionState.FINISHED))),
            {STATUS: {'out of sequence': 1}},
            id='a-forged-finish-of-a-scan-not-done',
        ),
        pytest.param(
            lambda g: _with(g, vs, 2, _copy(g[vs][2][1], mode=7)),
            {vs: {'malformed': 1}},
            id='an-agent-status-of-an-unknown-mode',
        ),
    ]


@pytest.mark.parametrize(('disturb', 'want'), _vor_cases())
def test_vorsearch_messages_published_by_someone_else_leave_the_rebuild_unchanged(
    vor_run, disturb, want
):
    m, got, records, agent_records = vor_run
    dropped = {}
    seq, agents = vorsearch_sequence(m, disturb(got), 'here', dropped)
    assert list(seq.records) == records and set(agents) == set(agent_records)
    assert {t: dict(c) for t, c in dropped.items() if c} == want


# ---- chapter 4 ------------------------------------------------------------------------------


@pytest.fixture(scope='module')
def cov_run():
    """A chapter 4 mission's ``/metrics/coverage`` as ``coverage_sim_node`` publishes them,
    from the in-process run's records, and the summary its last status gives."""
    m = resolve(parse_mission(COV))
    res = run_coverage(m)
    dt_ns = cconv.dt_ns(m.coverage.dt_s)
    ids = range(m.agents.count + 1, m.agents.count + 1 + m.coverage.service_count)
    msgs = [(r.tick, cconv.metrics_msg(r.tick * dt_ns, r, ids)) for r in res.records]
    last = res.search_records[-1]
    summary = {
        'outcome': last.state.name,
        'steps': last.step,
        'found_true': last.found_true,
        'found_false': last.found_false,
    }
    return m, msgs, res.records, summary


def _ended_at(summary, rec, outcome='ABORTED') -> dict:
    return {
        **summary,
        'outcome': outcome,
        'steps': rec.search_step,
        'found_true': rec.found_true,
        'found_false': rec.found_false,
    }


def test_coverage_an_uninterrupted_mission_is_the_runs_records(cov_run):
    m, msgs, records, summary = cov_run
    dropped = {}
    assert coverage_sequence(m, msgs, summary, 'here', dropped) == records
    assert records[-1].t_s == m.coverage.duration_s and _no_drops(dropped)


def test_coverage_metrics_end_at_the_final_status_not_at_the_duration(cov_run):
    m, msgs, records, summary = cov_run
    # an abort at tick 23, between two metrics periods: its own last metrics
    end = dataclasses.replace(records[4], tick=23, t_s=2.3)
    ids = (3, 4)
    cut = msgs[:5] + [(23, cconv.metrics_msg(23 * cconv.dt_ns(m.coverage.dt_s), end, ids))]
    assert coverage_sequence(m, cut, _ended_at(summary, end), 'here') == records[:5] + [end]
    # the metrics after a recall keep one search step for long: the last one is the end
    assert records[6].search_step == records[7].search_step  # the case holds
    ended = _ended_at(summary, records[7], 'RECALLED')
    assert coverage_sequence(m, msgs[:8], ended, 'here') == records[:8]
    # a mission that ran its time ends at the duration: metrics that stop before it are not all
    with pytest.raises(RuntimeError, match='no coverage metrics up to the end in here'):
        coverage_sequence(m, msgs[:8], {**ended, 'outcome': 'TIMED_OUT'}, 'here')


def _cov_cases():
    mc = topics.METRICS_COVERAGE

    def at(msgs, k, **change):
        return _copy(msgs[k][1], **change)

    return [
        pytest.param(lambda g: at(g, 3, x_m=[1.0]), {mc: {'malformed': 1}}, id='an-array-short'),
        pytest.param(
            lambda g: at(g, 3, agent_ids=[3, 5]), {mc: {'not this mission': 1}}, id='other-ids'
        ),
        pytest.param(
            lambda g: at(g, 3, tick=4), {mc: {'malformed': 1}}, id='a-stamp-not-its-ticks'
        ),
        pytest.param(
            lambda g: at(g, 3, cost_exact=1.0), {mc: {'out of sequence': 1}}, id='a-second-tick'
        ),
        pytest.param(
            lambda g: _stamped(at(g, 5), 27),
            {mc: {'out of sequence': 1}},
            id='an-end-between-two-periods-mid-way',
        ),
    ]


def _stamped(msg, tick: int):
    """``msg`` at ``tick``, stamped with its time."""
    msg.tick = tick
    msg.header.stamp = cconv.ns_to_time(tick * cconv.dt_ns(0.1))  # COV's coverage.dt_s
    return msg


@pytest.mark.parametrize(('forged', 'want'), _cov_cases())
def test_coverage_messages_published_by_someone_else_leave_the_rebuild_unchanged(
    cov_run, forged, want
):
    m, msgs, records, summary = cov_run
    dropped = {}
    disturbed = msgs[:6] + [(msgs[5][0], forged(msgs))] + msgs[6:]
    assert coverage_sequence(m, disturbed, summary, 'here', dropped) == records
    assert {t: dict(c) for t, c in dropped.items() if c} == want


def test_coverage_a_future_tick_is_after_the_end(cov_run):
    m, msgs, records, summary = cov_run
    late = _copy(msgs[-1][1], tick=records[-1].tick + 5)
    late.header.stamp = cconv.ns_to_time((records[-1].tick + 5) * cconv.dt_ns(m.coverage.dt_s))
    dropped = {}
    got = coverage_sequence(m, [*msgs, (0, late)], summary, 'here', dropped)
    assert got == records  # the end is at the duration: a tick after it is not the simulator's
    assert dict(dropped[topics.METRICS_COVERAGE]) == {'after the end': 1}
