"""rosbag2 bags (metadata version 9, MCAP storage) written and read without rosbag2.

The embedded ROS 2 install has no rosbag2, so bags are written with the
``rosbags`` library: one schema per type (``pkg/msg/Type``, ``ros2msg``
encoding, the full definition with its dependencies), ``cdr`` channels with
their offered QoS profiles, chunk indexes and statistics.  ``ros2 bag info``,
``ros2 bag play`` and Foxglove read them on a real Jazzy install.  Because every bag carries
its message definitions, ``rosbags.highlevel.AnyReader`` reads it back without the message
packages (see :mod:`coopsearch_tools.results`); writing needs them, from the sourced workspace.
"""

from __future__ import annotations

import importlib
import os
import pathlib

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

BAG_VERSION = 9
#: rmw's "infinite" duration as rosbag2 writes it in metadata.yaml
_INFINITE = QosTime(sec=9223372036, nsec=854775807)


def _package_share(pkg: str) -> pathlib.Path | None:
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        share = pathlib.Path(prefix) / 'share' / pkg
        if (share / 'msg').is_dir():
            return share
    return None


def typestore(extra_packages=('coopsearch_msgs',)):
    """A Jazzy typestore plus our own message packages, read from their installed .msg files."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for pkg in extra_packages:
        share = _package_share(pkg)
        if share is None:
            raise RuntimeError(
                f'message package {pkg} not found on AMENT_PREFIX_PATH (source the workspace)'
            )
        for msg_file in sorted((share / 'msg').glob('*.msg')):
            types.update(get_types_from_msg(msg_file.read_text(), f'{pkg}/msg/{msg_file.stem}'))
    store.register(types)
    return store


def rosbags_qos(reliable: bool, transient_local: bool, depth: int) -> Qos:
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=int(depth),
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=_INFINITE,
        lifespan=_INFINITE,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_INFINITE,
        avoid_ros_namespace_conventions=False,
    )


class BagWriter:
    """Writes serialized messages into a new rosbag2 folder (MCAP, version 9)."""

    def __init__(self, path, store=None):
        self.path = pathlib.Path(path)
        if self.path.exists():
            raise FileExistsError(f'bag folder {self.path} exists; choose a new one')
        self.store = store or typestore()
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections = {}
        self.counts: dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str, qos: Qos) -> None:
        if topic in self._connections:
            return
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.store, offered_qos_profiles=[qos]
        )
        self.counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        self._writer.write(self._connections[topic], int(timestamp_ns), data)
        self.counts[topic] += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Type``."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
