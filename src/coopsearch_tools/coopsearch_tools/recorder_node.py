"""A recorder node: writes chosen topics into a rosbag2 bag (MCAP, metadata v9).

Usable on its own on a real robot team, where ``ros2 bag record`` may not be
available or where the bag must be kept small (user request: record what a
mission needs, not everything at full rate)::

    recorder_node --ros-args -p output:=bags/run1 -p topics:="['/mission/status',
    '/agent_1/state']"
    recorder_node --ros-args -p output:=bags/run1 -p config:=config/record.yaml
    recorder_node --ros-args -p output:=bags/run1 -p mission_file:=missions/demo.yaml

Topics whose type is not known in advance are subscribed once a publisher
appears; the subscription adopts the publishers' durability so latched topics
are recorded as latched.  Messages are stored as received (serialized CDR),
stamped with the receive time.
"""

from __future__ import annotations

import time

import rclpy
import yaml
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from coopsearch_agent import qos as cs_qos
from coopsearch_agent import topics as cs_topics
from coopsearch_agent.mission_io import load_mission
from coopsearch_tools.bag import BagWriter, message_class, rosbags_qos

DISCOVERY_PERIOD_S = 0.2


def _bag_qos(profile: QoSProfile):
    return rosbags_qos(
        profile.reliability == ReliabilityPolicy.RELIABLE,
        profile.durability == DurabilityPolicy.TRANSIENT_LOCAL,
        profile.depth,
    )


class RecorderNode(Node):
    def __init__(self, **kwargs):
        super().__init__('recorder', **kwargs)
        self.declare_parameter(
            'output',
            '',
            ParameterDescriptor(
                description='bag folder to create (must not exist)', read_only=True
            ),
        )
        self.declare_parameter(
            'topics',
            [''],
            ParameterDescriptor(
                description="topics to record, 'name' or 'name:pkg/msg/Type'", read_only=True
            ),
        )
        self.declare_parameter(
            'config',
            '',
            ParameterDescriptor(
                description="YAML file with a list 'topics' of names or {name, type}",
                read_only=True,
            ),
        )
        self.declare_parameter(
            'mission_file',
            '',
            ParameterDescriptor(description='record every topic of this mission', read_only=True),
        )
        output = self.get_parameter('output').value
        if not output:
            raise ValueError('parameter output is required (-p output:=bags/run1)')
        self.wanted: dict[str, tuple | None] = {}  # topic -> (type, qos) or None until discovered
        for item in self.get_parameter('topics').value:
            if item:
                name, _, typ = item.partition(':')
                self.wanted[name] = (typ, None) if typ else None
        config = self.get_parameter('config').value
        if config:
            with open(config) as fh:
                data = yaml.safe_load(fh) or {}
            for item in data.get('topics', []):
                if isinstance(item, dict):
                    self.wanted[item['name']] = (item['type'], None) if item.get('type') else None
                else:
                    self.wanted[str(item)] = None
        mission_file = self.get_parameter('mission_file').value
        if mission_file:
            mission = load_mission(mission_file)
            for name, (typ, prof) in cs_topics.mission_topics(mission.agents.count).items():
                self.wanted[name] = (typ, cs_qos.PROFILES[prof])
        if not self.wanted:
            raise ValueError('nothing to record: give topics, config or mission_file')
        self.bag = BagWriter(output)
        self.subs = {}
        self._subscribe_known()
        self.timer = self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self.get_logger().info(f'recording {len(self.wanted)} topics into {output}')

    def _subscribe(self, name: str, typ: str, profile: QoSProfile) -> None:
        self.bag.add_topic(name, typ, _bag_qos(profile))
        self.subs[name] = self.create_subscription(
            message_class(typ),
            name,
            lambda data, name=name: self._on_message(name, data),
            profile,
            raw=True,
        )

    def _subscribe_known(self) -> None:
        for name, spec in self.wanted.items():
            if spec is not None and spec[1] is not None and name not in self.subs:
                self._subscribe(name, spec[0], spec[1])

    def _discover(self) -> None:
        missing = [n for n in self.wanted if n not in self.subs]
        if not missing:
            self.timer.cancel()
            return
        types = dict(self.get_topic_names_and_types())
        for name in missing:
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue
            spec = self.wanted[name]
            typ = spec[0] if spec else types.get(name, [None])[0]
            if typ is None:
                continue
            latched = all(
                i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos
            )
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            profile = QoSProfile(
                depth=100,
                reliability=ReliabilityPolicy.RELIABLE
                if reliable
                else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL
                if latched
                else DurabilityPolicy.VOLATILE,
            )
            self._subscribe(name, typ, profile)
            self.get_logger().info(f'recording {name} [{typ}]')

    def _on_message(self, name: str, data: bytes) -> None:
        self.bag.write(name, time.time_ns(), data)

    def close(self) -> None:
        self.bag.close()
        total = sum(self.bag.counts.values())
        self.get_logger().info(f'bag closed: {total} messages on {len(self.bag.counts)} topics')


#: After a stop request, keep taking messages that already arrived for this long [s].
DRAIN_S = 0.5


def main(args=None):
    """Record until SIGINT/SIGTERM, then drain what has arrived and close the bag.

    rclpy's own SIGINT handler would shut the context down at once and drop the messages
    still queued; the recorder handles the signals itself so that nothing received is lost.
    """
    import signal
    import threading

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = None
    executor = SingleThreadedExecutor()
    try:
        node = RecorderNode()
        executor.add_node(node)
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        end = time.monotonic() + DRAIN_S
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)
    except ExternalShutdownException:
        pass
    finally:
        if node is not None:
            node.close()
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
