"""System tests: real processes, started the way `coopsearch launch` starts them."""

import os
import pathlib
import re
import shutil
import signal
import subprocess
import time

import pytest
import yaml
from testing_utils import Ros, next_domain, wait_for

ROOT = pathlib.Path(__file__).resolve().parents[1]


def coopsearch_cmd():
    exe = shutil.which('coopsearch')
    if exe is None:
        pytest.skip('the coopsearch command is not on PATH (run through `make test`)')
    return exe


def run_cli(args, domain, timeout=240, **kw):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.run(
        [coopsearch_cmd(), *args], env=env, capture_output=True, text=True, timeout=timeout, **kw
    )


def write_mission(path: pathlib.Path, **overrides) -> pathlib.Path:
    raw = {
        'name': 'system-test',
        'seed': 21,
        'steps': 25,
        'grid': {'width': 24, 'height': 24},
        'targets': {'count': 2, 'region_size': 8},
        'agents': {'count': 3, 'speed': 2.0},
        'sensor': {'gamma': 0.9, 'epsilon': 0.05, 'footprint': 2},
        'record': {'belief_every': 5},
    }
    for key, value in overrides.items():
        raw[key] = {**raw.get(key, {}), **value} if isinstance(value, dict) else value
    path.write_text(yaml.safe_dump(raw))
    return path


def our_processes(marker: str) -> list:
    """PIDs of processes whose command line mentions ``marker`` (e.g. a run's folder)."""
    out = subprocess.run(['pgrep', '-f', marker], capture_output=True, text=True).stdout.split()
    return [int(p) for p in out if int(p) != os.getpid()]


class Launched:
    """``coopsearch launch MISSION`` in the background in its own domain, and this process's
    view of it: /mission/status and /clock, the topics of ``watch`` (``{topic: (type, qos)}``,
    collected in :attr:`got`), and a client of every mission control service.

    ``record``: False launches with ``--no-record`` (nothing is rebuilt from a bag: the test
    judges what it received).
    """

    def __init__(self, mission, out, record: bool = True, watch=None):
        from rosgraph_msgs.msg import Clock
        from std_srvs.srv import Trigger

        from coopsearch_agent import qos
        from coopsearch_msgs.msg import MissionStatus

        self.out, self.domain = out, next_domain()
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain))
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.log = open(out.parent / f'{out.name}.launch.log', 'w')
        argv = [coopsearch_cmd(), 'launch', str(mission), '--out', str(out)]
        self.proc = subprocess.Popen(
            argv + ([] if record else ['--no-record']),
            env=env,
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        self.ros = Ros(self.domain)
        node = self.ros.node('operator')
        self.status, self.clock = [], []
        node.create_subscription(MissionStatus, '/mission/status', self.status.append, qos.STEP)
        node.create_subscription(Clock, '/clock', self.clock.append, qos.CLOCK)
        self.got = {}
        for topic, (kind, profile) in (watch or {}).items():
            self.got[topic] = []
            node.create_subscription(kind, topic, self.got[topic].append, profile)
        self.clients = {
            n: node.create_client(Trigger, f'/mission/{n}')
            for n in ('pause', 'resume', 'abort', 'recall')
        }
        self.trigger = Trigger

    def alive(self) -> bool:
        return self.proc.poll() is None

    def spin_until(self, predicate, timeout_s: float, what: str) -> None:
        def check():
            if not self.alive():
                pytest.fail(f'the launch ended waiting for {what}: {self.text()}')
            return predicate()

        wait_for(check, timeout_s, self.ros.spin, what)

    def call(self, name: str):
        client = self.clients[name]
        self.spin_until(client.service_is_ready, 60, f'/mission/{name}')
        future = client.call_async(self.trigger.Request())
        self.spin_until(future.done, 10, f'the answer of /mission/{name}')
        return future.result().success, future.result().message

    def pause_running(self, min_step: int) -> int:
        """Pause once the mission has reached ``min_step``; returns the step it holds."""
        self.spin_until(lambda: self.clients['pause'].service_is_ready(), 60, 'the services')
        self.spin_until(
            lambda: any(s.step >= min_step for s in self.status), 60, f'step {min_step}'
        )
        ok, message = self.call('pause')
        assert ok, message
        return int(re.match(r'paused at step (\d+)', message).group(1))

    def newest_step(self) -> int:
        return max(s.step for s in self.status)

    def watch(self, seconds: float) -> None:
        """Spin for ``seconds`` taking whatever arrives (a window of observation, with a
        monotonic deadline)."""
        end = time.monotonic() + seconds
        wait_for(lambda: time.monotonic() > end, seconds + 5, self.ros.spin, 'the window')

    def mission_cli(self, *args):
        return run_cli(['mission', *args, '--domain-id', str(self.domain)], self.domain)

    def finish(self, timeout_s: float = 240) -> int:
        """Wait for the launch to end by itself; its exit status.  The live view stops
        first: call :meth:`spin_until` before this for what must still arrive."""
        self.close()
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            pytest.fail(f'the launch did not end within {timeout_s} s: {self.text()}')
        wait_for(lambda: our_processes(str(self.out)) == [], 20, what='every node to exit')
        return self.proc.returncode

    def close(self) -> None:
        if self.ros is not None:
            self.ros.close()
            self.ros = None

    def stop(self) -> None:
        """After a failed test: stop the launch (SIGINT: it stops its nodes), then kill."""
        self.close()
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()

    def text(self) -> str:
        self.log.flush()
        return (self.out.parent / f'{self.out.name}.launch.log').read_text()
