"""``coopsearch mission pause|resume|abort|recall --domain-id N [--timeout S]``: mission control.

Calls the simulator's ``std_srvs/Trigger`` service of the request (``/mission/pause``, ...,
see :mod:`coopsearch_sim.core.control`) in ROS domain ``N`` (the one ``coopsearch launch``
prints: ``launch: ... on ROS_DOMAIN_ID=N``) and prints its answer.

Exit status: 0 when the simulator took the request, 1 when it refused it (the message says
why: already paused, not paused, the mission is over, ...), 2 on bad arguments or when no
simulator answers within the timeout.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from coopsearch_tools.argtypes import domain_id, positive_float

HELP = 'pause, resume, abort or recall a launched mission'

#: The requests, in the order of ``--help`` (each a service of the simulator).
ACTIONS = ('pause', 'resume', 'abort', 'recall')
#: How long to wait for the service and for its answer, by default [s].
DEFAULT_TIMEOUT_S = 10.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('action', choices=ACTIONS, help='the request')
    parser.add_argument(
        '--domain-id',
        type=domain_id,
        default=None,
        help='ROS_DOMAIN_ID of the mission (default: $ROS_DOMAIN_ID)',
    )
    parser.add_argument(
        '--timeout',
        type=positive_float,
        default=DEFAULT_TIMEOUT_S,
        help=f'seconds to wait for the simulator to answer (default {DEFAULT_TIMEOUT_S:g})',
    )


def _domain(args) -> int | None:
    if args.domain_id is not None:
        return args.domain_id
    text = os.environ.get('ROS_DOMAIN_ID', '')
    try:
        value = int(text)
    except ValueError:
        return None
    return value if 0 <= value <= 101 else None


def main(args) -> int:
    domain = _domain(args)
    if domain is None:
        print(
            'coopsearch mission: which mission? pass --domain-id N (coopsearch launch prints '
            "'on ROS_DOMAIN_ID=N'), or set ROS_DOMAIN_ID to an integer in [0, 101]",
            file=sys.stderr,
        )
        return 2
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger

    from coopsearch_sim.core.control import SERVICES, Request

    name = SERVICES[Request(args.action)]
    # the launcher's setting: its nodes discover peers on this host only
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('coopsearch_mission', context=context)
    try:
        deadline = time.monotonic() + args.timeout
        client = node.create_client(Trigger, name)
        if not client.wait_for_service(timeout_sec=args.timeout):
            return _no_answer(name, domain, args.timeout, 'no simulator offers it')
        future = client.call_async(Trigger.Request())
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        remaining = max(0.0, deadline - time.monotonic())
        executor.spin_until_future_complete(future, timeout_sec=remaining)
        executor.shutdown()
        if not future.done() or future.result() is None:
            return _no_answer(name, domain, args.timeout, 'the simulator did not answer')
        reply = future.result()
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    if reply.success:
        print(f'{args.action}: {reply.message}')
        return 0
    print(f'coopsearch mission: {args.action} refused: {reply.message}', file=sys.stderr)
    return 1


def _no_answer(name: str, domain: int, timeout_s: float, why: str) -> int:
    print(
        f'coopsearch mission: no mission answered {name} on ROS_DOMAIN_ID={domain} within '
        f'{timeout_s:g} s ({why}): is a mission launched there and still running?',
        file=sys.stderr,
    )
    return 2
