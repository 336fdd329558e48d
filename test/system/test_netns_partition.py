"""Separate hosts (issue 11, item 5): the team on two Linux network namespaces joined by a
bridge, DDS over UDP between them, a radio partition by ``ip link set ... down``, and exact
re-convergence of every agent's maps after the heal.

Host A runs the simulator, the recorder and agents 1 and 2; host B runs agent 3
(:class:`netns_helpers.Hosts`).  Every node is started as ``coopsearch launch`` starts it
(:func:`coopsearch_tools.launcher.mission_nodes`: the same executables, ``-r __ns:=/agent_<i>``,
``extra_subscribers`` for the recorder, ``status_subscribers`` for the status watcher that here
stands in for the launcher's progress line), each through ``ip netns exec``, with Fast DDS
restricted to UDPv4 and discovery over the subnet.  The mission runs in realtime at
:data:`RATE_HZ`, so the simulator keeps stepping while host B is cut off.

The simulator is the team's radio (it relays every share), so cutting host B cuts agent 3 off
from everything: for :data:`APART` steps agents 1 and 2 go on searching, while the simulator
goes on moving agent 3 straight ahead and sensing for it.  When the link comes back, DDS
repairs the reliable topics (their history holds :data:`coopsearch_agent.qos.STEP_DEPTH` steps),
agent 3 works through the steps it missed (its shares of those steps come too late for the
simulator, which drops them), and from then on the anti-entropy of ``comms.resync``
(``core/search/resync.py``) has to bring its readings of the partition to agents 1 and 2.

What is judged, from the bag alone (the recorder is on host A):

* every process exits 0; agents 1 and 2 acted at every step of the partition, agent 3's shares
  of those steps reached host A only after the heal (the gap), and it decided to the last step;
* every reading the simulator gave any agent (``/agent_i/sim/reading``, unique by
  ``(agent, seq)``) of steps up to a horizon (:func:`horizon`) is in each agent's last digest,
  the partition's readings of both sides included, and nothing else is;
* each agent's last ``belief`` snapshot equals the maps of a fresh ``Belief`` fed exactly the
  readings its last digest lists, sorted by ``(step, agent, seq)``: fusion is
  order-independent for scenario 7, so equal sets give equal maps.  The snapshots are float32,
  so the comparison is to float32 rounding (one float32 epsilon, relative); the in-process
  proofs (``test/tools/test_resync_runner.py``) compare to 1e-12;
* without ``comms.resync`` (the negative control) the same check finds agents 1 and 2 missing
  every reading agent 3 took while it was cut off.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import time

import netns_helpers
import numpy as np
import pytest
import yaml
from netns_helpers import Hosts, StatusLines, namespaces_unavailable
from numpy.testing import assert_allclose
from testing_utils import next_domain, wait_for

from coopsearch_agent import conversions as conv
from coopsearch_agent import topics
from coopsearch_agent.core.belief.scenario import Belief
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.mission_io import dump_mission, load_mission
from coopsearch_agent.node_main import PARENT_ENV
from coopsearch_agent.readers import belief_layers
from coopsearch_tools.launcher import mission_nodes
from coopsearch_tools.results import read_topics

pytestmark = pytest.mark.system

STEPS = 70
#: Steps per second in realtime: slow enough that every agent decides well within a step on a
#: loaded two-core machine (a decision takes milliseconds), fast enough for the time budget.
RATE_HZ = 4.0
DELAY = 1  # comms.delay d [steps]
#: The link of host B goes down once the simulator has reached this step...
CUT_AT = 12
#: ... and comes back this many steps later (4 s at RATE_HZ: shorter than Fast DDS's 20 s
#: participant lease, well within the STEP topics' 50-step history).
APART = 16
#: agent 3 runs on host B, every other process on host A
HOST_OF = {'agent_3': 'b'}
#: Every agent has parameters beyond the launcher's (:func:`agent_params`).  The sensors are
#: the simulator's, on host A, so a reading crosses the cut: subscribed reliable (in realtime
#: the default is best effort, as for a driver on the robot itself), DDS repairs it after the
#: heal.  And agent 3 works through the steps it missed one by one (``realtime_backlog:
#: every``; the default decides the newest only, and its share then brings its readings of the
#: partition to the team without any resync: the negative control needs the shares that come
#: too late).


def agent_params(name: str) -> dict:
    """The parameters of node ``name`` beyond the launcher's (the comment above)."""
    if not name.startswith('agent_'):
        return {}
    over = 'qos_overrides./{}/{}.subscription.reliability'
    return {
        'realtime_backlog': 'every',
        **{over.format(name, t): 'reliable' for t in ('sim/state', 'sim/reading')},
    }


#: A weak sensor and a high threshold: no target is confirmed within STEPS (the run checks it),
#: so the mission runs to its step limit and the partition always falls inside it.
MISSION = {
    'name': 'netns-partition',
    'seed': 1,
    'steps': STEPS,
    'grid': {'width': 20, 'height': 20},
    'targets': {'count': 2, 'region_size': 6},
    'agents': {'count': 3, 'speed': 2.0},
    'sensor': {'gamma': 0.7, 'epsilon': 0.2, 'footprint': 2},
    'belief': {'scenario': 7, 'threshold': 0.999999},
    'planner': {'T': 3, 'cooperation': 'geometric'},
    'comms': {'delay': DELAY},
    'timing': {'mode': 'realtime', 'rate_hz': RATE_HZ, 'start_timeout_s': 60.0},
    'record': {'belief_every': 1},
}
#: How long the team may take to come up (start_timeout_s) and the mission to run, with room
#: for a loaded machine [s].
START_S = 60.0
RUN_S = STEPS / RATE_HZ + 30.0
#: Nodes leave by themselves this long after the final status at most [s] (acks: 5 s at most).
EXIT_S = 20.0


@pytest.fixture
def hosts(request) -> Hosts:
    why = namespaces_unavailable()
    if why is not None:
        pytest.skip(f'cannot create network namespaces here: {why}')
    h = Hosts(('a', 'b'))
    request.addfinalizer(h.teardown)  # also after a failed build: it removes what exists
    return h.build()


@dataclasses.dataclass
class Run:
    mission: object
    bag: object
    logs: object
    cut_step: int  # the newest step when host B's link went down
    heal_step: int  # the newest step when it came back
    cut_ns: int  # wall clock [ns] (the bag's receive stamps are on it) right after the cut
    heal_ns: int  # ... right after the heal
    codes: dict  # process name -> exit code


def run_partitioned(hosts: Hosts, out, **comms) -> Run:
    """The mission (``comms`` overriding :data:`MISSION`'s) on ``hosts``, with host B's link
    down from step :data:`CUT_AT` for :data:`APART` steps; every process stopped at the end."""
    out.mkdir()
    logs = out / 'logs'
    logs.mkdir()
    raw = {**MISSION, 'comms': {**MISSION['comms'], **comms}}
    (out / 'mission.yaml').write_text(yaml.safe_dump(raw))
    mission = resolve(load_mission(out / 'mission.yaml'))  # as coopsearch launch does
    config = out / 'config.yaml'
    config.write_text(dump_mission(mission))
    bag = out / 'bag'
    env = dict(os.environ)  # pytest runs with scripts/env.sh sourced
    env.update(
        ROS_DOMAIN_ID=str(next_domain()),
        FASTDDS_BUILTIN_TRANSPORTS='UDPv4',  # no shared memory, even within a host
        ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
        # unicast discovery to every host as well, should a multicast announcement be missed
        ROS_STATIC_PEERS=';'.join(h.address for h in hosts.hosts.values()),
        PYTHONUNBUFFERED='1',
    )
    env[PARENT_ENV] = str(os.getpid())  # every node dies with this process
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy, and it would win over the range
    files = [open(logs / 'watch.log', 'w')]
    watcher = hosts.popen(
        'a',
        [sys.executable, netns_helpers.__file__, 'watch-status'],
        env,
        subprocess.PIPE,
        files[0],
    )
    status = StatusLines(watcher.stdout)
    procs = {}
    try:
        for spec in mission_nodes(mission, config, bag, status_subscribers=1):
            spec = dataclasses.replace(spec, params={**spec.params, **agent_params(spec.name)})
            files.append(open(logs / f'{spec.name}.log', 'w'))
            procs[spec.name] = hosts.popen(
                HOST_OF.get(spec.name, 'a'), spec.argv(), env, files[-1]
            )

        def running(pred, what: str):
            def check():
                dead = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
                if dead:
                    pytest.fail(f'{what}: {dead} exited before the end; logs in {logs}')
                return pred()

            return check

        wait_for(
            running(lambda: status.newest >= CUT_AT, f'step {CUT_AT}'),
            START_S + CUT_AT / RATE_HZ,
            what=f'the mission to reach step {CUT_AT} (logs in {logs})',
        )
        cut_step = status.newest
        hosts.cut('b')
        cut_ns = time.time_ns()
        assert not hosts.link_up('b')
        wait_for(
            running(lambda: status.newest >= cut_step + APART, 'the partition'),
            APART / RATE_HZ + 20,
            what=f'{APART} steps with host B cut off (logs in {logs})',
        )
        hosts.heal('b')
        heal_ns = time.time_ns()
        heal_step = status.newest
        assert hosts.link_up('b')
        final = (2, 3, 4, 6)  # MissionStatus FINISHED, TIMED_OUT, ABORTED, RECALLED
        wait_for(
            running(lambda: status.steps and status.steps[-1][1] in final, 'the end'),
            RUN_S,
            what=f'the final status (logs in {logs})',
        )
        # the simulator and the agents leave by themselves (exit_on_done), then the recorder
        # is stopped as the launcher stops it
        team = [n for n in procs if n != 'recorder']
        wait_for(
            lambda: all(procs[n].poll() is not None for n in team),
            EXIT_S,
            what=f'the simulator and the agents to exit (logs in {logs})',
        )
        procs['recorder'].send_signal(signal.SIGINT)
        procs['recorder'].wait(timeout=EXIT_S)
        watcher.wait(timeout=EXIT_S)
        status.join(EXIT_S)
        codes = {n: p.returncode for n, p in procs.items()}
        codes['watch'] = watcher.returncode
    finally:
        for f in files:
            f.close()
        hosts.teardown_processes()  # a failed run leaves none behind
        status.join(EXIT_S)  # the pipe is at its end once the watcher is gone
        watcher.stdout.close()
    return Run(mission, bag, logs, cut_step, heal_step, cut_ns, heal_ns, codes)


def held(share_msg) -> set:
    """``{(agent, seq)}`` a share's digest lists."""
    return {
        (j, s)
        for j, ranges in conv.digest_from_msg(share_msg)
        for lo, hi in ranges
        for s in range(lo, hi + 1)
    }


@dataclasses.dataclass
class Bag:
    """What the checks read from a run's bag: ``{topic: [(receive_ns, msg), ...]}`` and the
    simulator's readings ``{(agent, seq): Reading}``."""

    msgs: dict
    readings: dict
    n_agents: int

    @classmethod
    def of(cls, run: Run) -> Bag:
        n = run.mission.agents.count
        kinds = (topics.SIM_READING, topics.INBOX, topics.OUTBOX, topics.ACTION, topics.BELIEF)
        names = [topics.STATUS] + [
            f'{topics.agent_ns(i)}/{rel}' for i in range(1, n + 1) for rel in kinds
        ]
        msgs = read_topics(run.bag, names)
        res, nh = run.mission.grid.resolution_m, run.mission.agents.n_headings
        readings = {}
        for i in range(1, n + 1):
            for _, m in msgs[f'{topics.agent_ns(i)}/{topics.SIM_READING}']:
                r = conv.reading_from_msg(m, res, nh)
                assert r.agent_id == i and (i, r.seq) not in readings, (i, r.seq)
                readings[(i, r.seq)] = r
        return cls(msgs, readings, n)

    def of_agent(self, i: int, rel: str) -> list:
        return self.msgs[f'{topics.agent_ns(i)}/{rel}']

    def last_share(self, i: int):
        """Agent ``i``'s share of its last decision (the last of that step in the bag)."""
        shares = [m for _, m in self.of_agent(i, topics.OUTBOX)]
        top = max(m.step for m in shares)
        return [m for m in shares if m.step == top][-1]

    def share_of(self, i: int, step: int):
        return [m for _, m in self.of_agent(i, topics.OUTBOX) if m.step == step][-1]

    def status_ns(self) -> dict:
        """step -> when the recorder received the simulator's status of that step [ns]."""
        out = {}
        for t, m in self.msgs[topics.STATUS]:
            out.setdefault(int(m.step), t)
        return out


def horizon(final_step: int, delay: int) -> int:
    """The newest step whose readings an agent whose last decision is ``final_step`` must hold.

    A reading of step s is in its author's share of s, reaches a teammate's inbox at s + 1 + d
    and is in that teammate's digest of step s + 1 + d.  If the share misses the simulator (in
    realtime, a share that comes after the step has advanced is dropped, as agent 3's shares of
    the steps it worked through after the heal are) the teammate's digest of s + 1 + d lacks
    it, the author hears that digest at s + 2 + 2d, resends the reading in its share of that
    step (:meth:`AgentCore.resend`: readings up to the digest's step - 1 - d), and the teammate
    holds it at s + 3 + 3d.  The margin allows for that resend to miss the simulator once more
    (the author resends after a round trip of 2 (1 + d) steps): s <= final_step - 5 - 5d, i.e.
    final_step - 2 - d - (3 + 4d).
    """
    return final_step - 2 - delay - (3 + 4 * delay)


def delivered(bag: Bag, i: int, upto: int) -> set:
    """``{(agent, seq)}`` agent ``i`` was given up to its decision of step ``upto``, from what
    the simulator published alone: its own readings and the readings in the shares of its
    inboxes (what it fuses, duplicates once), whatever its digest says."""
    own = {k for k, r in bag.readings.items() if k[0] == i and r.step <= upto}
    relayed = {
        (int(r.agent_id), int(r.seq))
        for _, inbox in bag.of_agent(i, topics.INBOX)
        if inbox.step <= upto
        for share in inbox.messages
        for r in share.readings
    }
    return own | relayed


def coverage_gaps(bag: Bag, delay: int, holds) -> dict:
    """Agent -> the readings of steps up to its :func:`horizon` it lacks by ``holds(i, last)``
    (``last``: its last share): the set it is judged to hold."""
    out = {}
    for i in range(1, bag.n_agents + 1):
        last = bag.last_share(i)
        h = horizon(int(last.step), delay)
        due = {key for key, r in bag.readings.items() if r.step <= h}
        out[i] = due - holds(i, last)
    return out


def apart_steps(bag: Bag, run: Run) -> list:
    """The steps agent 3 missed: its share of step k reached host A only after the heal, when
    the simulator had already published step k + 1 (so the simulator could not relay it)."""
    status = bag.status_ns()
    return sorted(
        int(m.step)
        for t, m in bag.of_agent(3, topics.OUTBOX)
        if t > run.heal_ns and status.get(int(m.step) + 1, run.heal_ns) < run.heal_ns
    )


def rebuilt_maps(mission, readings) -> np.ndarray:
    belief = Belief(mission)
    for r in sorted(readings, key=lambda r: (r.step, r.agent_id, r.seq)):
        belief.apply(r)
    return belief.probabilities()


def check_run_basics(run: Run, bag: Bag) -> list:
    """What both runs must show: clean exits, the mission to its step limit, agents 1 and 2
    acting through the partition, agent 3 cut off for it and deciding to the end.  Returns
    the steps agent 3 missed (:func:`apart_steps`)."""
    assert all(code == 0 for code in run.codes.values()), (run.codes, run.logs)
    last = bag.msgs[topics.STATUS][-1][1]
    assert (last.step, last.state) == (STEPS, 3), 'the mission must run to its step limit'
    apart = apart_steps(bag, run)
    # the link was down for APART steps of the simulator; a step or two at each end may or may
    # not have gone through before the cut or after the heal
    assert len(apart) >= APART - 3 and run.heal_step - run.cut_step >= APART, (apart, run)
    assert apart == list(range(apart[0], apart[-1] + 1)), apart
    # nothing of agent 3 reached host A while its link was down...
    quiet = [
        m.step for t, m in bag.of_agent(3, topics.OUTBOX) if run.cut_ns + 0.5e9 < t < run.heal_ns
    ]
    assert quiet == [], quiet
    for i in (1, 2):  # ... while agents 1 and 2 decided every step of it, in time
        acted = {int(m.step) for t, m in bag.of_agent(i, topics.ACTION) if t < run.heal_ns}
        assert set(apart) <= acted, (i, sorted(set(apart) - acted))
    for i in (1, 2):  # and decided every step to the last
        steps = sorted(int(m.step) for _, m in bag.of_agent(i, topics.ACTION))
        assert steps == list(range(STEPS)), (i, steps)
    # agent 3 decided every step before the cut and, once back, every step to the last
    steps = sorted({int(m.step) for _, m in bag.of_agent(3, topics.ACTION)})
    assert set(range(run.cut_step)) <= set(steps), steps
    back = [k for k in steps if k > run.heal_step]
    assert back and back == list(range(back[0], STEPS)), steps
    return apart


def test_after_a_partition_of_separate_hosts_every_map_reconverges_exactly(hosts, tmp_path):
    run = run_partitioned(hosts, tmp_path / 'resync')
    bag = Bag.of(run)
    apart = check_run_basics(run, bag)
    cut_off = {key for key, r in bag.readings.items() if key[0] == 3 and r.step in apart}
    heard_apart = {key for key, r in bag.readings.items() if key[0] != 3 and r.step in apart}
    assert len(cut_off) == len(apart) and len(heard_apart) == 2 * len(apart)
    # at the heal, agents 1 and 2 held none of agent 3's readings of the partition
    for i in (1, 2):
        assert not cut_off & held(bag.share_of(i, run.heal_step)), i
    # they came back as agent 3's resends: in its shares of later steps, sent after the heal
    resent = {
        (int(r.agent_id), int(r.seq))
        for t, m in bag.of_agent(3, topics.OUTBOX)
        if t > run.heal_ns
        for r in m.readings
        if r.step < m.step
    }
    assert cut_off <= resent, sorted(cut_off - resent)

    # every reading up to the horizon, the partition's of both sides included, is in every
    # agent's last digest, and the digests list only readings the simulator gave
    assert coverage_gaps(bag, DELAY, lambda i, last: held(last)) == {1: set(), 2: set(), 3: set()}
    for i in (1, 2, 3):
        last = bag.last_share(i)
        assert int(last.step) == STEPS - 1
        assert horizon(int(last.step), DELAY) >= apart[-1]  # the check covers the partition
        assert cut_off | heard_apart <= held(last), i
        assert held(last) <= set(bag.readings), (i, sorted(held(last) - set(bag.readings)))
        # the digest tells what the agent was given, no more, no less
        given = delivered(bag, i, int(last.step))
        assert held(last) == given, (i, sorted(held(last) ^ given))

    # exact maps: the snapshot published after the last decision is the map of the digest's
    # readings; float32 snapshot against a double rebuild: one float32 epsilon, relative
    eps32 = np.finfo(np.float32)
    for i in (1, 2, 3):
        last = bag.last_share(i)
        keys = held(last)
        snaps = [m for _, m in bag.of_agent(i, topics.BELIEF) if m.step == last.step]
        assert snaps, f'no belief snapshot of agent {i} at step {last.step}'
        snap = snaps[-1]
        assert int(snap.version) == len(keys), (i, snap.version, len(keys))  # same readings
        want = rebuilt_maps(run.mission, [bag.readings[k] for k in keys])
        got = belief_layers(snap).astype(np.float64)
        assert_allclose(got, want, rtol=float(eps32.eps), atol=float(eps32.tiny), err_msg=i)


def test_without_resync_the_readings_of_the_cut_off_host_stay_lost(hosts, tmp_path):
    """The negative control: the same partition with ``comms.resync: false``.  The coverage
    check of the test above (on what each agent was given: without resync a share carries no
    digest) finds agents 1 and 2 missing every reading agent 3 took while cut off (agent 3
    itself holds them: it fused them when it worked through the steps it missed), and the maps
    check tells agent 1's map from the map of every reading."""
    run = run_partitioned(hosts, tmp_path / 'plain', resync=False)
    bag = Bag.of(run)
    apart = check_run_basics(run, bag)
    cut_off = {key for key, r in bag.readings.items() if key[0] == 3 and r.step in apart}
    assert len(cut_off) == len(apart)
    # no digests without resync: judge each agent by what it was given
    gaps = coverage_gaps(bag, DELAY, lambda i, last: delivered(bag, i, int(last.step)))
    assert cut_off <= gaps[1] and cut_off <= gaps[2], gaps
    assert not gaps[3] & cut_off
    for i in (1, 2, 3):  # nobody resends: every share carries its own step's reading only
        assert all(
            r.step == m.step for _, m in bag.of_agent(i, topics.OUTBOX) for r in m.readings
        ), i
    # and the maps check tells the difference: agent 1's last snapshot is the map of what it
    # was given, not the map of every reading
    eps32 = np.finfo(np.float32)
    last = bag.last_share(1)
    given = delivered(bag, 1, int(last.step))
    snap = [m for _, m in bag.of_agent(1, topics.BELIEF) if m.step == last.step][-1]
    assert int(snap.version) == len(given)
    got = belief_layers(snap).astype(np.float64)
    want = rebuilt_maps(run.mission, [bag.readings[k] for k in given])
    assert_allclose(got, want, rtol=float(eps32.eps), atol=float(eps32.tiny))
    every = rebuilt_maps(run.mission, [bag.readings[k] for k in given | cut_off])
    assert not np.allclose(got, every, rtol=float(eps32.eps), atol=float(eps32.tiny))
