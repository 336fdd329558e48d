"""Fakes the simulator node's tests drive it with (test_sim_node, test_mission_control_node,
test_mission_control_chapters): a monotonic clock moved by hand, an agent that answers on the
agent's topics, and an operator calling the mission control services."""

from testing_utils import wait_for

from coopsearch_agent import qos
from coopsearch_msgs.msg import (
    AgentAction,
    AgentState,
    MissionStatus,
    SensorReading,
    TeamInbox,
    TeamShare,
)

#: The ``timing.failure`` of missions whose agents are fakes or nodes in the test's own process:
#: they offer no liveliness the simulator can hear (a fake has no ``alive`` writer, and one
#: participant tracks none of its own), so the silence rule is theirs; under the default
#: ``liveliness`` the start would wait ``timing.liveliness_lease_s`` of the simulator's clock,
#: which a hand-moved clock never passes.
UNHEARD = 'silence'


class Lifeline:
    """One process's ``alive`` writer in namespace ``ns``, as an agent's node holds it
    (``node_main.offer_liveliness``), in a DDS participant of its own: the middleware tracks no
    liveliness within one participant.  :meth:`die` takes it away as a process that exits."""

    def __init__(self, ros, ns, lease_s):
        import rclpy

        from coopsearch_agent import node_main

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=ros.domain)
        self.node = rclpy.create_node('fake_life', namespace=ns, context=self.context)
        self.writer = node_main.offer_liveliness(self.node, lease_s)

    def die(self):
        import rclpy

        if self.context.ok():
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)


class FakeClock:
    """Monotonic seconds that move only when a test says so; counts the node's reads."""

    def __init__(self, t=0.0):
        self.t, self.reads = t, 0

    def __call__(self):
        self.reads += 1
        return self.t

    def ticks(self, ros, n=3):
        """Spin until the node has read the clock ``n`` more times (its timer ran)."""
        until = self.reads + n
        wait_for(lambda: self.reads >= until, 10, ros.spin, f'{n} timer ticks')


class FakeAgent:
    """Agent ``i``: records what the simulator sends it and answers with bare shares and
    actions (every per-agent topic of the simulator has its subscriber, so it can start)."""

    def __init__(self, ros, i):
        self.i = i
        n = self.node = ros.node(f'fake_agent_{i}', namespace=f'/agent_{i}')
        self.state = n.create_publisher(AgentState, 'state', qos.STEP)
        self.action = n.create_publisher(AgentAction, 'action', qos.STEP)
        self.outbox = n.create_publisher(TeamShare, 'comms/outbox', qos.STEP)
        self.readings, self.inboxes, self.states, self.status = [], [], [], []
        n.create_subscription(SensorReading, 'sim/reading', self.readings.append, qos.STEP)
        n.create_subscription(TeamInbox, 'comms/inbox', self.inboxes.append, qos.STEP)
        n.create_subscription(AgentState, 'sim/state', self.states.append, qos.STEP)
        n.create_subscription(MissionStatus, '/mission/status', self.status.append, qos.STEP)

    def ready(self):
        self.state.publish(AgentState(agent_id=self.i, mode=AgentState.MODE_READY))

    def offer_liveliness(self, ros, lease_s):
        """A writer of ``alive``, as the agent node has (:class:`Lifeline`)."""
        self.life = Lifeline(ros, f'/agent_{self.i}', lease_s)

    def die(self):
        self.life.die()

    def act(self, step, turn=0):
        self.outbox.publish(TeamShare(agent_id=self.i, step=step))
        self.action.publish(AgentAction(agent_id=self.i, step=step, turn=turn, plan=[turn]))


class Operator:
    """``coopsearch mission`` in the test's executor: one client per service; a call returns
    the reply's ``(success, message)``."""

    def __init__(self, ros):
        from std_srvs.srv import Trigger

        self.ros, self.trigger = ros, Trigger
        node = ros.node('operator')
        self.clients = {
            name: node.create_client(Trigger, f'/mission/{name}')
            for name in ('pause', 'resume', 'abort', 'recall')
        }

    def __call__(self, name):
        client = self.clients[name]
        wait_for(client.service_is_ready, 10, self.ros.spin, f'/mission/{name}')
        future = client.call_async(self.trigger.Request())
        wait_for(future.done, 10, self.ros.spin, f'the answer of /mission/{name}')
        return future.result().success, future.result().message
