"""``coopsearch replay BAG [--rate R]``: republish a recorded bag with its original timing.

Each topic is published with the QoS it was recorded with (latched topics stay
latched), as serialized CDR, so a mission can be watched or re-analysed with
the usual tools.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

from coopsearch_tools.argtypes import positive_float
from coopsearch_tools.bag import message_class


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', type=pathlib.Path, help='rosbag2 folder (metadata.yaml + .mcap)')
    parser.add_argument(
        '--rate', type=positive_float, default=1.0, help='playback speed factor (> 0)'
    )
    parser.add_argument('--topics', nargs='*', default=None, help='only these topics')
    parser.add_argument(
        '--wait-subscribers',
        type=float,
        default=0.0,
        help='seconds to wait for a subscriber on every topic before playing',
    )


def _qos(conn):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    profiles = conn.ext.offered_qos_profiles
    p = profiles[0] if profiles else None
    latched = p is not None and p.durability.name == 'TRANSIENT_LOCAL'
    best_effort = p is not None and p.reliability.name == 'BEST_EFFORT'
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(getattr(p, 'depth', 10), 10),
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def run(args) -> int:
    import rclpy
    from rosbags.highlevel import AnyReader

    if not (args.bag / 'metadata.yaml').is_file():
        print(f'replay: {args.bag} is not a rosbag2 folder (no metadata.yaml)', file=sys.stderr)
        return 2
    rclpy.init()
    node = rclpy.create_node('replay')
    published = 0
    try:
        with AnyReader([args.bag]) as reader:
            conns = [
                c for c in reader.connections if args.topics is None or c.topic in args.topics
            ]
            pubs = {}
            for c in conns:
                try:
                    cls = message_class(c.msgtype)
                except (ImportError, AttributeError, ValueError):
                    node.get_logger().warning(
                        f'skipping {c.topic}: type {c.msgtype} is not installed'
                    )
                    continue
                pubs[c.id] = node.create_publisher(cls, c.topic, _qos(c))
            if not pubs:
                # an empty selection would mean "every topic" to AnyReader.messages
                have = sorted(c.topic for c in reader.connections)
                print(
                    f'replay: nothing to play: {args.bag} holds none of the requested topics '
                    f'with an installed type (it has {have})',
                    file=sys.stderr,
                )
                return 2
            deadline = time.monotonic() + args.wait_subscribers
            while (
                args.wait_subscribers
                and time.monotonic() < deadline
                and not all(p.get_subscription_count() for p in pubs.values())
            ):
                rclpy.spin_once(node, timeout_sec=0.05)
            t_bag0 = None
            t_wall0 = time.monotonic()
            for conn, t_ns, data in reader.messages(
                connections=[c for c in conns if c.id in pubs]
            ):
                if t_bag0 is None:
                    t_bag0 = t_ns
                wait = t_wall0 + (t_ns - t_bag0) * 1e-9 / args.rate - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                pubs[conn.id].publish(bytes(data))
                published += 1
            # let reliable readers take the last messages before the writers go away
            end = time.monotonic() + 0.5
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(f'replay: published {published} messages')
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='replay', description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
