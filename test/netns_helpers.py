"""Separate hosts on one machine: Linux network namespaces joined by veth pairs and a bridge.

:class:`Hosts` builds the topology a multi-host test runs on::

    netns <prefix>a (host A)           netns <prefix>br            netns <prefix>b (host B)
    lo, <prefix>av 10.231.0.1/24 ─veth─ <prefix>ap ┐
                                                   ├ br0 (bridge)
    lo, <prefix>bv 10.231.0.2/24 ─veth───────────── <prefix>bp ┘      (one pair per host)

Each host is a namespace of its own with its loopback up and one veth into the bridge's
namespace, so processes on different hosts can only talk over IP: Fast DDS cannot use shared
memory between them (and ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` keeps it from trying), and its
discovery runs by multicast on the subnet (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``).
:meth:`Hosts.cut` takes a host's link down at both ends (a radio out of range),
:meth:`Hosts.heal` brings it back.  Names carry the pytest process's pid and a counter, so two
runs on one machine never share a namespace; :meth:`Hosts.teardown` kills whatever still runs
in them (only our processes can: the namespaces are ours) and deletes them, which also
destroys their veth pairs and the bridge.

Run as a script in a host's namespace, this module is the test's eye on the mission::

    ip netns exec NS python test/netns_helpers.py watch-status

prints ``<step> <state>`` for every ``/mission/status`` it receives (one line each, flushed)
and leaves after a final state.  It needs the built workspace (``source scripts/env.sh``).

Importing this module needs no ROS.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

#: The hosts' subnet: private, and only ever seen inside our namespaces (each topology has a
#: bridge namespace of its own, so two topologies with the same subnet never meet).
SUBNET = '10.231.0'
PREFIX_LEN = 24
#: How long one ``ip`` command may take [s] (they take milliseconds; a hang must fail).
IP_TIMEOUT_S = 20.0

_TOPOLOGIES = itertools.count()


def namespaces_unavailable() -> str | None:
    """Why this machine cannot create network namespaces (the reason a test skips), or None.

    Not root, no ``ip`` command, or ``ip netns add`` refused (a container without
    ``CAP_SYS_ADMIN`` / ``CAP_NET_ADMIN``).  A probe namespace is created and deleted.
    """
    if not sys.platform.startswith('linux'):
        return f'network namespaces need Linux, this is {sys.platform}'
    if os.geteuid() != 0:
        return 'network namespaces need root (run the test as root, as CI does)'
    if shutil.which('ip') is None:
        return 'the ip command (iproute2) is not installed'
    probe = f'csprobe{os.getpid()}'
    made = subprocess.run(
        ['ip', 'netns', 'add', probe], capture_output=True, text=True, timeout=IP_TIMEOUT_S
    )
    if made.returncode != 0:
        return f'ip netns add failed: {made.stderr.strip()}'
    subprocess.run(['ip', 'netns', 'del', probe], capture_output=True, timeout=IP_TIMEOUT_S)
    return None


def ip(*args: str) -> None:
    """``ip ARGS``; raises RuntimeError with its stderr when it fails."""
    done = subprocess.run(['ip', *args], capture_output=True, text=True, timeout=IP_TIMEOUT_S)
    if done.returncode != 0:
        raise RuntimeError(f'ip {" ".join(args)} failed: {done.stderr.strip()}')


@dataclasses.dataclass(frozen=True)
class Host:
    """One simulated machine: its namespace, its end of the veth pair (``dev``, in
    ``netns``), the bridge's end (``port``, in the bridge namespace) and its address."""

    name: str
    netns: str
    dev: str
    port: str
    address: str


class Hosts:
    """Hosts ``names`` (e.g. ``('a', 'b')``) on one bridge, each in a namespace of its own.

    Build with :meth:`build` (a failure half-way leaves what exists for :meth:`teardown`);
    start processes with :meth:`popen`; always call :meth:`teardown` (a fixture's finalizer).
    """

    def __init__(self, names=('a', 'b')):
        if not names or len(set(names)) != len(names) or not all(str(n).isalnum() for n in names):
            raise ValueError(f'names must be distinct alphanumeric host names, got {names!r}')
        if len(names) > 250:
            raise ValueError(f'names: at most 250 hosts on a /24, got {len(names)}')
        # interface names have at most 15 characters: 'cs' + pid (<= 7 digits) + 'x' + k
        self.prefix = f'cs{os.getpid()}x{next(_TOPOLOGIES)}'
        if len(self.prefix) + max(len(str(n)) for n in names) + 1 > 15:
            raise ValueError(f'names: host names too long for interface names, got {names!r}')
        self.bridge_ns = f'{self.prefix}br'
        self.hosts = {
            n: Host(
                name=n,
                netns=f'{self.prefix}{n}',
                dev=f'{self.prefix}{n}v',
                port=f'{self.prefix}{n}p',
                address=f'{SUBNET}.{k}',
            )
            for k, n in enumerate(names, 1)
        }
        self.procs: list[subprocess.Popen] = []
        self._made: list[str] = []  # namespaces created, for teardown

    def netns(self, host: str) -> str:
        return self.hosts[host].netns

    def build(self) -> Hosts:
        """Create the bridge namespace and bridge, then each host's namespace and veth pair."""
        ip('netns', 'add', self.bridge_ns)
        self._made.append(self.bridge_ns)
        ip('-n', self.bridge_ns, 'link', 'add', 'br0', 'type', 'bridge')
        ip('-n', self.bridge_ns, 'link', 'set', 'br0', 'up')
        for h in self.hosts.values():
            ip('netns', 'add', h.netns)
            self._made.append(h.netns)
            # created in the host's namespace, the bridge's end then moved to the bridge
            ip('-n', h.netns, 'link', 'add', h.dev, 'type', 'veth', 'peer', 'name', h.port)
            ip('-n', h.netns, 'link', 'set', h.port, 'netns', self.bridge_ns)
            ip('-n', self.bridge_ns, 'link', 'set', h.port, 'master', 'br0')
            ip('-n', self.bridge_ns, 'link', 'set', h.port, 'up')
            ip('-n', h.netns, 'addr', 'add', f'{h.address}/{PREFIX_LEN}', 'dev', h.dev)
            ip('-n', h.netns, 'link', 'set', 'lo', 'up')
            ip('-n', h.netns, 'link', 'set', h.dev, 'up')
        for h in self.hosts.values():  # a node started before its link has carrier binds to lo
            deadline = time.monotonic() + 10.0
            while (
                'LOWER_UP'
                not in subprocess.run(
                    ['ip', '-n', h.netns, '-o', 'link', 'show', 'dev', h.dev],
                    capture_output=True,
                    text=True,
                    timeout=IP_TIMEOUT_S,
                ).stdout
            ):
                if time.monotonic() > deadline:
                    raise RuntimeError(f'{h.dev} in {h.netns} has no carrier after 10 s')
                time.sleep(0.05)  # polling the kernel's link state, not waiting for an event
        return self

    def cut(self, host: str) -> None:
        """Take ``host``'s link down at both ends: nothing reaches it or leaves it."""
        h = self.hosts[host]
        ip('-n', h.netns, 'link', 'set', h.dev, 'down')
        ip('-n', self.bridge_ns, 'link', 'set', h.port, 'down')

    def heal(self, host: str) -> None:
        """Bring ``host``'s link back up at both ends (its address and route come back)."""
        h = self.hosts[host]
        ip('-n', self.bridge_ns, 'link', 'set', h.port, 'up')
        ip('-n', h.netns, 'link', 'set', h.dev, 'up')

    def link_up(self, host: str) -> bool:
        """Whether ``host``'s end of its link is administratively up."""
        h = self.hosts[host]
        out = subprocess.run(
            ['ip', '-n', h.netns, '-o', 'link', 'show', h.dev],
            capture_output=True,
            text=True,
            timeout=IP_TIMEOUT_S,
        ).stdout
        flags = out.split('<', 1)[1].split('>', 1)[0].split(',') if '<' in out else []
        return 'UP' in flags

    def popen(self, host: str, argv: list, env: dict, stdout, stderr=subprocess.STDOUT):
        """Start ``argv`` in ``host``'s namespace (``ip netns exec`` execs it in place: the
        pid is the command's), in a session of its own."""
        proc = subprocess.Popen(
            ['ip', 'netns', 'exec', self.netns(host), *argv],
            env=env,
            stdout=stdout,
            stderr=stderr,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            text=True,
        )
        self.procs.append(proc)
        return proc

    def pids(self) -> list:
        """The pids of every process in our namespaces (``ip netns pids``)."""
        out = []
        for ns in self._made:
            done = subprocess.run(
                ['ip', 'netns', 'pids', ns], capture_output=True, text=True, timeout=IP_TIMEOUT_S
            )
            out += [int(p) for p in done.stdout.split()]
        return out

    def teardown_processes(self) -> None:
        """Kill our processes: those we started (by their session), then any other pid still
        in our namespaces (only ours can be there)."""
        for proc in self.procs:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait(timeout=30)
        for pid in self.pids():
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + 30
        while self.pids() and time.monotonic() < deadline:
            time.sleep(0.05)  # a killed process leaves at once; waiting for the kernel only

    def teardown(self) -> None:
        """:meth:`teardown_processes`, then delete the namespaces (with them their veth pairs
        and the bridge); raises RuntimeError if one is left."""
        self.teardown_processes()
        left = []
        for ns in reversed(self._made):
            done = subprocess.run(
                ['ip', 'netns', 'del', ns], capture_output=True, text=True, timeout=IP_TIMEOUT_S
            )
            if done.returncode != 0:
                left.append(f'{ns}: {done.stderr.strip()}')
        self._made.clear()
        if left:
            raise RuntimeError(f'network namespaces not removed: {left}')


class StatusLines:
    """The ``<step> <state>`` lines of a :func:`watch_status` process, read by a thread:
    :attr:`steps` in arrival order (step, state, time.monotonic() at arrival)."""

    def __init__(self, stream):
        self.steps: list[tuple[int, int, float]] = []
        self.other: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        for line in stream:
            parts = line.split()
            if len(parts) == 2 and all(p.isdigit() for p in parts):
                self.steps.append((int(parts[0]), int(parts[1]), time.monotonic()))
            else:
                self.other.append(line.rstrip())

    @property
    def newest(self) -> int:
        """The newest step reported (-1 before the first)."""
        return self.steps[-1][0] if self.steps else -1

    def join(self, timeout_s: float) -> None:
        self._thread.join(timeout_s)


def watch_status() -> int:
    """The ``watch-status`` command (see the module docstring)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from coopsearch_agent import node_main, qos, topics
    from coopsearch_msgs.msg import MissionStatus

    node_main.die_with_launcher()  # with COOPSEARCH_LAUNCHER_PID set, it dies with the test

    final = (
        MissionStatus.STATE_FINISHED,
        MissionStatus.STATE_TIMED_OUT,
        MissionStatus.STATE_ABORTED,
        MissionStatus.STATE_RECALLED,
    )
    rclpy.init()
    node = rclpy.create_node('netns_status_watch')
    over = []

    def on_status(msg) -> None:
        print(f'{msg.step} {msg.state}', flush=True)
        if msg.state in final:
            over.append(msg.step)

    node.create_subscription(MissionStatus, topics.STATUS, on_status, qos.STEP)
    try:
        while not over:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    if sys.argv[1:] != ['watch-status']:
        raise SystemExit('usage: netns_helpers.py watch-status')
    raise SystemExit(watch_status())
