"""A fake simulator for one agent node, and the inputs the agent node tests feed it."""

import numpy as np

from coopsearch_agent import conversions as conv
from coopsearch_agent import qos
from coopsearch_agent.core.types import Reading, Share
from coopsearch_msgs.msg import (
    AgentAction,
    AgentState,
    MissionStatus,
    SensorReading,
    TeamInbox,
    TeamShare,
)


class FakeSim:
    """Publishes one agent's inputs, input by input, and collects its outputs."""

    def __init__(self, ros, mission, agent_id=1):
        self.mission, self.agent_id = mission, agent_id
        self.res, self.dt = mission.grid.resolution_m, mission.timing.dt_s
        self.nh = mission.agents.n_headings
        self.node = ros.node('fake_sim', namespace=f'/agent_{agent_id}')
        n = self.node
        self.state = n.create_publisher(AgentState, 'sim/state', qos.STEP)
        self.reading = n.create_publisher(SensorReading, 'sim/reading', qos.STEP)
        self.inbox = n.create_publisher(TeamInbox, 'comms/inbox', qos.STEP)
        self.status = n.create_publisher(MissionStatus, '/mission/status', qos.STEP)
        self.actions, self.shares, self.states = [], [], []
        n.create_subscription(AgentAction, 'action', self.actions.append, qos.STEP)
        n.create_subscription(TeamShare, 'comms/outbox', self.shares.append, qos.STEP)
        n.create_subscription(AgentState, 'state', self.states.append, qos.STEP)

    # one message per input; each returns what the agent's core will see after conversion
    def send_state(self, step, x, y, h):
        msg = conv.state_msg(
            self.agent_id,
            step,
            x,
            y,
            h,
            self.nh,
            3.0,
            AgentState.MODE_SEARCHING,
            self.res,
            self.dt,
        )
        self.state.publish(msg)
        return conv.state_from_msg(msg, self.res)[2:]

    def send_reading(self, reading: Reading):
        msg = conv.reading_msg(reading, self.res, self.dt, self.nh)
        self.reading.publish(msg)
        return conv.reading_from_msg(msg, self.res, self.nh)

    def send_inbox(self, step, shares=()):
        msgs = [conv.share_msg(s, self.res, self.dt, self.nh, 3.0, 2) for s in shares]
        self.inbox.publish(conv.inbox_msg(self.agent_id, step, msgs, self.dt))
        return [conv.share_from_msg(m, self.res, self.nh) for m in msgs]


def _reading(step, seq, x, y, h, cells, outcomes):
    return Reading(
        1, step, seq, x, y, h, np.asarray(cells, np.int64), np.asarray(outcomes, np.int64)
    )


def _key(a: AgentAction):
    return (a.step, a.turn, list(a.plan), a.expected_gain, [(p.x, p.y) for p in a.plan_positions])


def _decision_key(d):
    return (d.step, d.turn, list(d.plan), d.expected_gain, [(x, y) for x, y in d.plan_positions])


#: Three steps of input: own pose, own reading (positives at distinct cells, so the maps and the
#: decisions depend on which reading is fused when) and a teammate's share in the inbox of 1.
STEPS = [
    dict(pose=(3.0, 0.5, 2), cells=[3, 4, 19, 20], outcomes=[0, 1, 0, 0]),
    dict(pose=(3.0, 2.0, 2), cells=[35, 36, 51, 52], outcomes=[1, 0, 0, 0]),
    dict(pose=(3.5, 3.0, 3), cells=[67, 68, 83, 84], outcomes=[0, 0, 1, 1]),
]
TEAMMATE = Share(
    2,
    0,
    12.0,
    0.5,
    2,
    readings=(Reading(2, 0, 1, 12.0, 0.5, 2, np.array([76, 77, 92, 93]), np.array([1, 1, 0, 0])),),
)
