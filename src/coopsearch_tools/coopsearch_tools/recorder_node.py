"""A recorder node: writes chosen topics into a rosbag2 bag (MCAP, metadata v9).

Usable on its own on a real robot team, where ``ros2 bag record`` may not be
available or where the bag must be kept small (user request: record what a
mission needs, not everything at full rate)::

    recorder_node --ros-args -p output:=bags/run1 -p topics:="['/mission/status',
    '/agent_1/state']"
    recorder_node --ros-args -p output:=bags/run1 -p config:=config/record.yaml
    recorder_node --ros-args -p output:=bags/run1 -p mission_file:=missions/demo.yaml

A topic is an absolute name, optionally with its type (``/agent_1/state:coopsearch_msgs/msg/
AgentState``); a ``config`` file holds a list ``topics`` of such strings or of mappings
``{name: ..., type: ...}`` (``config/record.yaml``).  A malformed entry, or a given type that is
not installed, stops the node at start-up with a ``ValueError`` naming it.

Topics of the mission file are subscribed at once with their QoS profiles; the others once a
publisher appears, adopting the publishers' durability so latched topics are recorded as
latched (a discovered type that cannot be recorded is skipped with a warning).  Messages are
stored as received (serialized CDR), stamped with the receive time.
"""

from __future__ import annotations

import re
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
from coopsearch_tools.bag import BagWriter, message_class, rosbags_qos, typestore

DISCOVERY_PERIOD_S = 0.2
_TYPE = re.compile(r'[A-Za-z][A-Za-z0-9_]*/msg/[A-Z][A-Za-z0-9]*')


def parse_topic(item: str, where: str = 'topics') -> tuple:
    """``'name'`` or ``'name:pkg/msg/Type'`` as ``(name, type or None)``.

    Raises ``ValueError`` naming ``where`` for an empty or relative name or a malformed type
    (ROS names cannot hold a colon, so the first one separates the type).
    """
    name, sep, typ = str(item).partition(':')
    if sep:
        return _check_topic(name, typ, where)
    return _check_topic(name, None, where)


def _check_topic(name, typ, where: str) -> tuple:
    if not isinstance(name, str) or not name.startswith('/') or len(name) < 2:
        raise ValueError(f'{where}: topic name must be absolute (/name), got {name!r}')
    if typ is not None and not (isinstance(typ, str) and _TYPE.fullmatch(typ)):
        raise ValueError(f'{where}: type of {name} must be pkg/msg/Type, got {typ!r}')
    return name, typ


def load_config(path) -> list:
    """The ``topics`` list of a recorder YAML file as ``[(name, type or None), ...]``.

    Each entry is a name (``/agent_1/state``), ``name:pkg/msg/Type``, or a mapping
    ``{name: ..., type: ...}`` (``type`` optional); anything else raises ``ValueError``.
    """
    with open(path) as fh:
        data = yaml.safe_load(fh)
    items = data.get('topics') if isinstance(data, dict) else None
    if not isinstance(items, list) or not items:
        raise ValueError(f"config: {path} must hold a non-empty list 'topics', got {data!r}")
    out = []
    for k, item in enumerate(items):
        where = f'config: {path}: topics[{k}]'
        if isinstance(item, dict):
            extra = set(item) - {'name', 'type'}
            if extra or 'name' not in item:
                raise ValueError(
                    f'{where}: keys must be name and (optionally) type, got {sorted(item)}'
                )
            out.append(_check_topic(item['name'], item.get('type'), where))
        elif isinstance(item, str):
            out.append(parse_topic(item, where))
        else:
            raise ValueError(f'{where}: must be a topic name or {{name, type}}, got {item!r}')
    return out


def _recordable(msgtype: str, store) -> bool:
    """Whether rclpy can subscribe to ``msgtype`` and the bag can hold its definition."""
    try:
        message_class(msgtype)
    except (ImportError, AttributeError, ValueError):
        return False
    return msgtype in store.fielddefs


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
                name, typ = parse_topic(item)
                self.wanted[name] = (typ, None) if typ else None
        config = self.get_parameter('config').value
        if config:
            for name, typ in load_config(config):
                self.wanted[name] = (typ, None) if typ else None
        mission_file = self.get_parameter('mission_file').value
        if mission_file:
            mission = load_mission(mission_file)
            if mission.hex.enabled:
                every = cs_topics.hex_topics(mission)
            elif mission.vorsearch.enabled:
                every = cs_topics.vorsearch_topics(mission)
            elif mission.coverage.service_count:
                every = cs_topics.coverage_topics(mission)
            else:
                every = cs_topics.mission_topics(mission.agents.count)
            for name, (typ, prof) in every.items():
                self.wanted[name] = (typ, cs_qos.PROFILES[prof])
        if not self.wanted:
            raise ValueError('nothing to record: give topics, config or mission_file')
        store = typestore()
        for name, spec in self.wanted.items():
            if spec is not None and not _recordable(spec[0], store):
                raise ValueError(f'topics: type {spec[0]} of {name} is not installed')
        self.bag = BagWriter(output, store)
        self.skipped: set[str] = set()  # discovered topics of a type we cannot record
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
            if typ is None or name in self.skipped:
                continue
            if not _recordable(typ, self.bag.store):
                self.skipped.add(name)
                self.get_logger().warning(f'not recording {name}: type {typ} is not installed')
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

    from coopsearch_agent.node_main import die_with_launcher

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    die_with_launcher()  # the launcher's death: SIGTERM, handled above (drain, close the bag)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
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
