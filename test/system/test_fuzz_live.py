"""Fuzzing a live launched mission: at least 10,000 malformed or implausible messages, drawn
from a seeded numpy Generator, published from this process into every input topic of every
node (each agent's sim/state, sim/reading and comms/inbox; the simulator's action,
comms/outbox and state of every agent; /mission/status, which the agents, the launcher's
progress monitor and the recorder read) while the mission runs.  Nothing may die, and the
launch's steps.csv (and agents.csv, where the chapter writes one) must equal that of an
undisturbed ``coopsearch run`` of the same mission byte for byte, and its metrics.json key for
key but for how each was run (processes, domain, bag, wall times): the results are rebuilt from
the bag, which holds every forged message too.

Every message carries at least one defect a node can see without knowing who sent it (plain
DDS names no sender): a non-finite number, a cell or pose outside the grid, a heading, turn,
kind, state or outcome out of range, arrays of the wrong length (up to 1e5 elements), an
unknown or another agent's id, a step already past or too far ahead, a sequence number
already fused or beyond the plausible window, a found target outside the mission.  A
well-formed forgery of the genuine next message of a step is not among them: plain DDS cannot
tell it from the real one (README, security).

The publishers use ``qos.STEP``, the profile of the nodes' own writers (one every reader of
theirs matches), and the test first checks that every node's subscription matched them (a
misspelt topic would make it pass for nothing); the nodes' final drop summaries and the bag's
forged statuses show the messages arrived.  The fuzzer spreads its messages over the mission
in small timer bursts at an even rate, aimed at the genuine step of /clock (which it does not
forge) and the next few, so that they keep meeting inputs of steps still to come; it holds
the mission with ``/mission/pause`` until every node has matched it and while it is behind
its share of a step (a pause changes no result), so that the count does not depend on how
fast the machine is.
"""

from __future__ import annotations

import array
import json
import math
import os
import re
import subprocess
import time

import numpy as np
import pytest
from system_helpers import coopsearch_cmd, our_processes, run_cli, write_mission
from testing_utils import Ros, next_domain, wait_for

pytestmark = pytest.mark.system

#: How many messages the fuzzer publishes at least, and how many it aims at.
MIN_MESSAGES = 10_000
TARGET = 11_000
STEPS = 30
AGENTS = 2
WIDTH = HEIGHT = 24
#: The fuzzer aims to have published all TARGET messages by this step.
DONE_BY_STEP = STEPS - 8
#: The fuzzer must have matched every node by this step (else it fuzzed too little).
MATCHED_BY = 8
#: Messages per timer tick (the tick is 10 ms) until TARGET, and after it.
BURST, BURST_MIN = 15, 2
#: The largest array the fuzzer sends [elements].
HUGE = 100_000
#: Steps ahead of the genuine one beyond which an input is too far ahead
#: (coopsearch_agent.core.lockstep.MAX_STEPS_AHEAD).
FAR = 1000
U32 = 2**32 - 1


def _mission(tmp_path):
    return write_mission(
        tmp_path / 'mission.yaml',
        name='fuzz',
        seed=5,
        steps=STEPS,
        grid={'width': WIDTH, 'height': HEIGHT},
        agents={'count': AGENTS, 'speed': 2.0},
        planner={'cooperation': 'intent', 'T': 3},
        # a loaded machine must not fail a busy agent by the wall clock (not the subject here)
        timing={'agent_timeout_s': 120.0},
    )


#: How long a mission control call may go unanswered before it is asked again [s].
ANSWER_S = 2.0


class Holder:
    """Holds the mission paused from this process or lets it run (``/mission/pause`` and
    ``/mission/resume``), one asynchronous call at a time: :meth:`want` each tick."""

    def __init__(self, node):
        from std_srvs.srv import Trigger

        self.trigger = Trigger
        self.clients = {
            n: node.create_client(Trigger, f'/mission/{n}') for n in ('pause', 'resume')
        }
        self.paused, self.pending, self.asked, self.asked_at = False, None, None, 0.0

    def want(self, paused: bool, started: bool = True) -> None:
        """Ask for the mission to be ``paused`` (or running), unless the last call is still
        out; a pause before the start (``started`` False) is not asked, a refused one is
        asked again."""
        if self.pending is not None:
            if not self.pending.done():
                # a loaded machine can lose a service answer (the server may answer before it
                # has matched this client's reply reader): ask again after a while
                if time.monotonic() - self.asked_at > ANSWER_S:
                    self.pending = None
                    self.paused = not paused  # not known: ask for what is wanted
                else:
                    return
        if self.pending is not None:
            answer, self.pending = self.pending.result(), None
            if self.asked == 'resume':
                self.paused = False  # resumed, or it was not paused
            elif answer.success or answer.message.startswith('already paused'):
                self.paused = True
        if self.paused == paused or (paused and not started):
            return
        self.asked = 'pause' if paused else 'resume'
        if self.clients[self.asked].service_is_ready():
            self.pending = self.clients[self.asked].call_async(self.trigger.Request())
            self.asked_at = time.monotonic()


class Fuzzer:
    """Malformed messages for every input topic of a chapters 2-3 mission (module docstring).

    ``step`` is the genuine step, from /clock; every message is built around it."""

    def __init__(self, node, rng: np.random.Generator, qos):
        from coopsearch_agent import topics
        from coopsearch_msgs.msg import (
            AgentAction,
            AgentState,
            MissionStatus,
            SensorReading,
            TeamInbox,
            TeamShare,
        )

        self.rng, self.step, self.published = rng, None, 0
        self.n_cells = WIDTH * HEIGHT
        # topic -> (publisher, make(agent id) -> message, agent id, expected subscribers)
        self.targets = []
        for i in range(1, AGENTS + 1):
            ns = topics.agent_ns(i)
            for rel, cls, make in (
                (topics.SIM_STATE, AgentState, self._agent_state),
                (topics.SIM_READING, SensorReading, self._reading),
                (topics.INBOX, TeamInbox, self._inbox),
                (topics.ACTION, AgentAction, self._action),
                (topics.OUTBOX, TeamShare, self._outbox),
                (topics.STATE, AgentState, self._sim_state),
            ):
                # every topic has its reader (the agent or the simulator) and the recorder
                pub = node.create_publisher(cls, f'{ns}/{rel}', qos.STEP)
                self.targets.append((pub, make, i, 2))
        pub = node.create_publisher(MissionStatus, topics.STATUS, qos.STEP)
        # the agents, the launcher's progress monitor and the recorder
        self.targets.append((pub, self._status, 0, AGENTS + 2))
        self.kinds = {
            'AgentState': AgentState,
            'SensorReading': SensorReading,
            'TeamShare': TeamShare,
            'TeamInbox': TeamInbox,
            'AgentAction': AgentAction,
            'MissionStatus': MissionStatus,
        }
        self.per_topic = {pub.topic_name: 0 for pub, *_ in self.targets}

    def matched(self) -> bool:
        return all(pub.get_subscription_count() >= n for pub, _, _, n in self.targets)

    def burst(self, n: int) -> None:
        for _ in range(n):
            pub, make, i, _ = self.targets[self.rng.integers(len(self.targets))]
            pub.publish(make(i))
            self.published += 1
            self.per_topic[pub.topic_name] += 1

    # ---- pieces ----------------------------------------------------------------------------
    def _pick(self, options):
        return options[self.rng.integers(len(options))]

    def _bad_number(self) -> float:
        return float(self._pick([math.nan, math.inf, -math.inf]))

    def _near_step(self) -> int:
        """The genuine step or one of the next few (inputs still to come)."""
        return self.step + int(self.rng.integers(0, 4))

    def _bad_step(self) -> int:
        """A step already past (stale) or too far ahead (or the last representable one)."""
        k = self.step
        if k >= 1 and self.rng.random() < 0.5:
            return int(self.rng.integers(0, k))
        return int(self._pick([k + FAR + 1 + int(self.rng.integers(0, 10**6)), U32]))

    def _other_id(self, i: int) -> int:
        """An id that is not agent ``i``'s: unknown, or a teammate's."""
        options = [0, AGENTS + 1 + int(self.rng.integers(0, 1000)), U32]
        options += [j for j in range(1, AGENTS + 1) if j != i]
        return int(self._pick(options))

    def _in_grid(self) -> tuple:
        return (
            float(self.rng.uniform(0.5, WIDTH - 0.5)),
            float(self.rng.uniform(0.5, HEIGHT - 0.5)),
        )

    def _outside(self) -> tuple:
        x, y = self._in_grid()
        far = float(self._pick([-0.5, -1e6, WIDTH + 0.5, 1e12]))
        return (far, y) if self.rng.random() < 0.5 else (x, far)

    def _huge(self) -> int:
        return int(self.rng.integers(HEIGHT * WIDTH, HUGE + 1))

    # ---- well-formed bases (each gets one or more defects) -------------------------------
    def _base_state(self, i: int, step: int):
        msg = self.kinds['AgentState'](agent_id=i, step=step, heading_index=0, speed=2.0)
        msg.pose.x, msg.pose.y = self._in_grid()
        msg.mode = msg.MODE_SEARCHING
        return msg

    def _base_reading(self, i: int, step: int):
        msg = self.kinds['SensorReading'](agent_id=i, step=step, seq=step + 1, kind=0)
        msg.sensor_pose.x, msg.sensor_pose.y = self._in_grid()
        c = int(self.rng.integers(0, self.n_cells - 5))
        msg.cells = list(range(c, c + 5))
        msg.outcomes = [0] * 5
        return msg

    def _base_share(self, i: int, step: int):
        msg = self.kinds['TeamShare'](agent_id=i, step=step, plan=[0, 0, 0])
        msg.state = self._base_state(i, step)
        return msg

    # ---- defects -----------------------------------------------------------------------------
    def _state_defect(self, msg, i: int, steps: bool = True) -> None:
        """One defect of a state (``steps``: False, not its step)."""
        d = self.rng.integers(6)
        if d == 4 and not steps:
            d = 5
        if d == 0:
            setattr(msg.pose, self._pick(['x', 'y', 'theta']), self._bad_number())
        elif d == 1:
            msg.pose.x, msg.pose.y = self._outside()
        elif d == 2:
            msg.heading_index = int(self._pick([-1, 8, 1000, -(2**31)]))
        elif d == 3:
            msg.agent_id = self._other_id(i)
        elif d == 4:
            msg.step = self._bad_step()
        else:
            msg.speed = self._bad_number()

    def _reading_defect(self, msg, i: int) -> None:
        d = self.rng.integers(10)
        if d == 0:
            setattr(msg.sensor_pose, self._pick(['x', 'y', 'theta']), self._bad_number())
        elif d == 1:  # cells outside the grid
            msg.cells = [int(self.n_cells + self.rng.integers(0, U32 - self.n_cells))] * 1
            msg.outcomes = [0]
        elif d == 2:  # huge
            n = self._huge()
            msg.cells = _array('I', np.arange(n))
            msg.outcomes = _array('B', np.zeros(n))
        elif d == 3:  # mismatched
            msg.outcomes = _array('B', np.zeros(int(self._pick([0, 4, 6, self._huge()]))))
        elif d == 4:
            msg.kind = int(self.rng.integers(2, 256))
        elif d == 5:
            msg.outcomes = [int(self.rng.integers(2, 256))] * 5
        elif d == 6:  # duplicate or unsorted cells
            msg.cells = [msg.cells[0]] * 5 if self.rng.random() < 0.5 else msg.cells[::-1]
        elif d == 7:  # sequence number already fused (the first), or far beyond the window
            msg.seq = 1 if self.step >= 2 else 2**63
            if self.rng.random() < 0.5:
                msg.seq = int(
                    self._pick([2**63, 2**64 - 1, 10**6 + int(self.rng.integers(10**6))])
                )
        elif d == 8:
            msg.agent_id = self._other_id(i)
        else:
            msg.step = self._bad_step()

    def _share_defect(self, msg, i: int, receiver: int | None) -> None:
        """One of a share's defects (``receiver``: the agent whose inbox will carry it)."""
        from geometry_msgs.msg import Point

        from coopsearch_msgs.msg import FoundTarget

        d = self.rng.integers(10)
        if d == 0:
            # (a share of an earlier step in an inbox of the genuine step is not a defect the
            # agent can see: with delay compensation 'estimated' shares come late)
            self._state_defect(msg.state, i, steps=receiver is None)
            if msg.state.step != msg.step or msg.state.agent_id != msg.agent_id:
                msg.step, msg.agent_id = msg.state.step, msg.state.agent_id
        elif d == 1:
            bad = int(self._pick([5, -3, 127]))
            msg.plan = [0, bad, 0] if self.rng.random() < 0.5 else _array('b', [0] * self._huge())
        elif d == 2:
            p = Point(x=self._bad_number(), y=1.0)
            if self.rng.random() < 0.5:
                p = Point(x=1e9, y=-1e9)
            msg.intent = [Point(x=1.5, y=1.5), p]
        elif d == 3:
            r = self._base_reading(i, msg.step)
            self._reading_defect(r, i)
            r.agent_id, r.step = i, msg.step
            if r.seq < 2**62:  # a defect the share still shows
                r.cells = [self.n_cells + 7]
                r.outcomes = [0]
            msg.readings = [r]
        elif d == 4:
            f = FoundTarget(target_id=1, cell=0, probability=0.95, step=msg.step, agent_id=i)
            which = self.rng.integers(3)
            if which == 0:
                f.probability = self._bad_number()
            elif which == 1:
                f.cell = int(self.n_cells + self.rng.integers(0, 1000))
            else:
                f.target_id = int(self._pick([0, 99, U32]))
            msg.found = [f]
        elif d == 5:  # digest arrays of different lengths, or a range that ends before it starts
            if self.rng.random() < 0.5:
                msg.digest_agent, msg.digest_lo, msg.digest_hi = [1, 2], [1], [3, 4, 5]
            else:
                msg.digest_agent, msg.digest_lo, msg.digest_hi = [1], [10], [2]
        elif d == 6:
            msg.agent_id = msg.state.agent_id = self._other_id(i)
        elif d == 7 and receiver is not None:  # a share of the receiver itself
            msg.agent_id = msg.state.agent_id = receiver
        elif d == 8:  # a share from a step not reached yet
            msg.step = msg.state.step = self.step + FAR + 1
        elif receiver is None:
            msg.step = msg.state.step = self._bad_step()
        else:
            msg.step = msg.state.step = int(self._pick([msg.step + 1, U32]))

    # ---- messages per topic --------------------------------------------------------------
    def _agent_state(self, i: int):
        msg = self._base_state(i, self._near_step())
        self._state_defect(msg, i)
        return msg

    def _reading(self, i: int):
        msg = self._base_reading(i, self._near_step())
        self._reading_defect(msg, i)
        return msg

    def _inbox(self, i: int):
        step = self._near_step()
        msg = self.kinds['TeamInbox'](agent_id=i, step=step)
        d = self.rng.integers(4)
        if d == 0:
            msg.agent_id = self._other_id(i)
        elif d == 1:
            msg.step = self._bad_step()
        if d <= 1:
            return msg
        mates = [j for j in range(1, AGENTS + 1) if j != i]
        shares = [self._base_share(int(self._pick(mates)), max(step - 1, 0))]
        self._share_defect(shares[0], shares[0].agent_id, i)
        if d == 3:  # the bad share among many (a long inbox)
            extra = int(self.rng.integers(1, 50))
            shares = [self._base_share(mates[0], max(step - 1, 0))] * extra + shares
        msg.messages = shares
        return msg

    def _action(self, i: int):
        from geometry_msgs.msg import Point

        from coopsearch_msgs.msg import FoundTarget

        msg = self.kinds['AgentAction'](agent_id=i, step=self._near_step(), turn=0, plan=[0, 0, 0])
        msg.plan_positions = [Point(x=1.5, y=1.5)] * 3
        d = self.rng.integers(8)
        if d == 0:
            msg.turn = int(self._pick([2, -2, 127, -128]))
        elif d == 1:
            msg.agent_id = self._other_id(i)
        elif d == 2:
            msg.step = self._bad_step()
        elif d == 3:
            f = FoundTarget(target_id=1, cell=0, probability=0.95, step=msg.step, agent_id=i)
            which = self.rng.integers(5)
            if which == 0:
                f.probability = self._bad_number()
            elif which == 1:
                f.cell = int(self.n_cells + self.rng.integers(0, 1000))
            elif which == 2:
                f.target_id = int(self._pick([0, 99, U32]))
            elif which == 3:
                f.agent_id = self._other_id(i)
            else:
                f.step = self._bad_step()
            msg.newly_found = [f]
        elif d == 4:
            msg.expected_gain = self._bad_number()
        elif d == 5:
            msg.plan_positions = [Point(x=self._bad_number(), y=0.0)]
        elif d == 6:  # plans that are not the turn's: a turn out of range, another first turn
            msg.plan = self._pick([[0, 5, 0], [1, 0, 0], _array('b', [0] * self._huge())])
        else:
            msg.decision_time_s = self._bad_number()
        return msg

    def _outbox(self, i: int):
        msg = self._base_share(i, self._near_step())
        self._share_defect(msg, i, None)
        if msg.agent_id == i and msg.step < self.step + 4 and self.rng.random() < 0.2:
            msg.agent_id = self._other_id(i)  # or on another agent's topic
        return msg

    def _sim_state(self, i: int):
        msg = self._base_state(i, self._near_step())
        msg.mode = int(self._pick([msg.MODE_READY, msg.MODE_SEARCHING, 9]))
        self._state_defect(msg, i)
        return msg

    def _status(self, _):
        cls = self.kinds['MissionStatus']
        n = AGENTS
        msg = cls(step=self.step, state=cls.STATE_RUNNING, n_targets=2, live_agents=n)
        msg.agent_ids = list(range(1, n + 1))
        xy = [self._in_grid() for _ in range(n)]
        msg.x, msg.y = [p[0] for p in xy], [p[1] for p in xy]
        msg.heading_index = [0] * n
        d = self.rng.integers(9)
        if d == 0:
            msg.state = int(self.rng.integers(7, 256))
        elif d == 1:  # mismatched arrays
            field = self._pick(['agent_ids', 'x', 'y', 'heading_index'])
            size = int(self._pick([0, 1, n + 1, self._huge()]))
            setattr(msg, field, [1] * size if field != 'x' and field != 'y' else [1.5] * size)
        elif d == 2:
            msg.x = [self._bad_number()] + list(msg.x[1:])
        elif d == 3:
            msg.agent_ids = self._pick([[0, 1], [1, 99], [2, 1], [1, 1]])[:n] + [1] * (n - 2)
        elif d == 4:
            msg.x[0], msg.y[0] = self._outside()
        elif d == 5:
            msg.heading_index = [0, 8][:n] + [0] * (n - 2)
        elif d == 6:
            msg.n_targets = int(self._pick([0, 3, U32]))
        elif d == 7:  # a status of a step already past (two behind the genuine one or more),
            # saying that the mission ended, or that it runs
            msg.step = int(self.rng.integers(0, max(self.step - 1, 1)))
            msg.state = self._pick(
                [cls.STATE_FINISHED, cls.STATE_TIMED_OUT, cls.STATE_ABORTED, cls.STATE_RUNNING]
            )
            if self.step < 2:
                msg.step = U32
        else:  # a step beyond any the mission can reach, ended or running
            msg.step = int(self._pick([10**6, U32]))
            msg.state = self._pick([cls.STATE_FINISHED, cls.STATE_RUNNING, cls.STATE_RECALLED])
        return msg


_DTYPES = {'I': np.uint32, 'B': np.uint8, 'b': np.int8}


def _array(code: str, values) -> array.array:
    """A message's numeric array (typecode ``code``), fast to build for 1e5 elements."""
    return array.array(code, np.asarray(values, dtype=_DTYPES[code]).tobytes())


def _drop_total(log: str) -> int:
    m = re.search(r'(\d+) inputs dropped', log)
    return int(m.group(1)) if m else 0


def test_fuzzing_a_live_mission_changes_nothing(tmp_path):
    from rosgraph_msgs.msg import Clock

    from coopsearch_agent import qos
    from coopsearch_tools.results import LAUNCH_KEYS, bag_counts

    mission = _mission(tmp_path)
    ran = tmp_path / 'run'
    proc = run_cli(['run', str(mission), '--out', str(ran)], next_domain())
    assert proc.returncode == 0, proc.stderr

    out = (tmp_path / 'launch').resolve()
    domain = next_domain()
    # the fuzzer comes up first, so that the nodes discover its publishers as they start (the
    # mission does not wait for it)
    ros = Ros(domain)
    launch, log = None, open(tmp_path / 'launch.log', 'w+')
    try:
        node = ros.node('fuzzer')
        fuzz = Fuzzer(node, np.random.default_rng(20261215), qos)
        dt = 1.0  # the mission's timing.dt_s
        matched_at = []
        pause = Holder(node)

        def on_clock(msg):
            k = round((msg.clock.sec + msg.clock.nanosec * 1e-9) / dt)
            fuzz.step = max(fuzz.step or 0, k)

        node.create_subscription(Clock, '/clock', on_clock, qos.CLOCK)

        def tick():
            if not matched_at:
                if not fuzz.matched():
                    # the mission does not wait for this process's publishers to be discovered:
                    # held paused until they are (a pause changes no result)
                    pause.want(True, started=fuzz.step is not None)
                    return
                matched_at.append(fuzz.step or 0)
            fuzz.step = fuzz.step or 0
            k, m = fuzz.step, matched_at[0]
            due = TARGET * min(1.0, (k - m + 1) / (DONE_BY_STEP - m))
            # an even rate, which the nodes' queues absorb (a flood faster than a node takes
            # its messages would push genuine ones out of its keep-last history: see README,
            # security); the mission is held while the fuzzer is behind its share of a step
            pause.want(fuzz.published + BURST < due)
            fuzz.burst(BURST if fuzz.published < TARGET else BURST_MIN)

        node.create_timer(0.01, tick)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        launch = subprocess.Popen(
            [coopsearch_cmd(), 'launch', str(mission), '--out', str(out)],
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )

        def started():
            assert launch.poll() is None, ('the launch ended first', fuzz.step, fuzz.per_topic)
            return bool(matched_at)

        # every node's subscription matched the fuzzer's publishers before a message went out
        wait_for(started, 120, ros.spin, 'the mission to start, every input matched')
        assert matched_at[0] <= MATCHED_BY, f'every node matched the fuzzer at step {matched_at}'
        wait_for(lambda: launch.poll() is not None, 150, ros.spin, 'the launch to end')
    finally:
        ros.close()
        if launch is not None and launch.poll() is None:
            launch.kill()
        if launch is not None:
            launch.wait()
        log.seek(0)
        text = log.read()
        log.close()
    assert launch.returncode == 0, text
    assert fuzz.published >= MIN_MESSAGES, (fuzz.published, fuzz.step)
    assert min(fuzz.per_topic.values()) >= 100, fuzz.per_topic
    for name in ('steps.csv', 'agents.csv'):
        if (ran / name).exists():
            assert (out / name).read_bytes() == (ran / name).read_bytes(), name
    got, want = (json.loads((d / 'metrics.json').read_text()) for d in (out, ran))
    assert set(got['exit_codes'].values()) == {0}, got['exit_codes']  # no process died
    # every key but how each was run: the launch's processes, domain and bag, wall times
    for key in (*LAUNCH_KEYS, 'bag_message_counts', 'decision_time_max_s', 'decision_time_mean_s'):
        got.pop(key, None), want.pop(key, None)
    assert got == want
    assert int(want['steps']) == STEPS  # the fuzzing covered the whole mission
    logs = {p.stem: p.read_text() for p in (out / 'logs').glob('*.log')}
    for name, body in {**logs, 'launch': text}.items():
        assert 'Traceback' not in body, (name, body)
    # the messages reached the nodes: each refused hundreds, for fixed reasons
    for i in range(1, AGENTS + 1):
        body = logs[f'agent_{i}']
        assert _drop_total(body) >= 100, body
        for kind in ('state', 'reading', 'inbox', 'status'):
            assert re.search(rf'\d+ {kind} \(', body), (kind, body)
    for kind in ('state', 'action', 'share'):
        assert re.search(rf'\d+ {kind} \(', logs['sim']), (kind, logs['sim'])
    # the bag holds the forged statuses, and the results rebuild left them out
    assert bag_counts(out / 'bag')['/mission/status'] > STEPS + 100
    assert re.search(r'left out \d{3,} /mission/status messages', text), text
    wait_for(lambda: our_processes(str(out)) == [], 20, what='every node to exit')
