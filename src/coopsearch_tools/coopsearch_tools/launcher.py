"""``coopsearch launch``: the sim node and one agent node per robot, each its own OS process.

The embedded ROS 2 install has no ``ros2 launch``; this is its launcher (real
installs can use ``launch/mission.launch.py`` instead).  It validates the
mission before anything starts, gives the run its own ``ROS_DOMAIN_ID``
(localhost discovery only), records every mission topic into a rosbag2 bag,
shows progress, and shuts every process down on completion, failure or Ctrl-C.
Results are then rebuilt from the bag, which doubles as a check that the bag
holds the whole mission.
"""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.mission_io import dump_mission, load_mission

#: How long processes get to exit after SIGINT before they are killed [s].
GRACE_S = 10.0


def executable(pkg: str, exe: str) -> str:
    """``<prefix>/lib/<pkg>/<exe>``, the layout ``ros2 run`` uses."""
    from ament_index_python.packages import get_package_prefix

    path = pathlib.Path(get_package_prefix(pkg)) / 'lib' / pkg / exe
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(
            f'{path} not found: build the workspace (make setup) and source it'
        )
    return str(path)


def ros_env(domain_id: int) -> dict:
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['PYTHONUNBUFFERED'] = '1'
    return env


def default_domain_id() -> int:
    if os.environ.get('ROS_DOMAIN_ID'):
        return int(os.environ['ROS_DOMAIN_ID'])
    return 1 + os.getpid() % 100


def process_specs(
    mission: Mission, config_path: pathlib.Path, bag_dir: pathlib.Path | None
) -> list:
    """``[(name, argv), ...]`` for the recorder (if any), the sim and every agent."""
    extra = 1 if bag_dir is not None else 0
    specs = []
    if bag_dir is not None:
        specs.append(
            (
                'recorder',
                [
                    executable('coopsearch_tools', 'recorder_node'),
                    '--ros-args',
                    '-p',
                    f'output:={bag_dir}',
                    '-p',
                    f'mission_file:={config_path}',
                ],
            )
        )
    specs.append(
        (
            'sim',
            [
                executable('coopsearch_sim', 'sim_node'),
                '--ros-args',
                '-p',
                f'mission_file:={config_path}',
                '-p',
                f'extra_subscribers:={extra}',
            ],
        )
    )
    for i in range(1, mission.agents.count + 1):
        specs.append(
            (
                f'agent_{i}',
                [
                    executable('coopsearch_agent', 'agent_node'),
                    '--ros-args',
                    '-r',
                    f'__ns:=/agent_{i}',
                    '-p',
                    f'agent_id:={i}',
                    '-p',
                    f'mission_file:={config_path}',
                    '-p',
                    f'extra_subscribers:={extra}',
                ],
            )
        )
    return specs


def _die_with_parent() -> None:
    """In the child before exec: get SIGTERM if the launcher dies, even by SIGKILL (Linux),
    so that no node outlives it."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class ProcessGroup:
    """Child processes in their own sessions, so a terminal Ctrl-C reaches only us."""

    def __init__(self, env: dict, log_dir: pathlib.Path):
        self.env = env
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs = []

    def start(self, name: str, argv: list) -> None:
        log = open(self.log_dir / f'{name}.log', 'w')
        self._logs.append(log)
        self.procs[name] = subprocess.Popen(
            argv,
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=_die_with_parent if sys.platform == 'linux' else None,
        )

    def alive(self, name: str) -> bool:
        return self.procs[name].poll() is None

    def stop(self, names=None, grace_s: float = GRACE_S) -> dict:
        names = list(self.procs) if names is None else names
        for n in names:
            if self.procs[n].poll() is None:
                self.procs[n].send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace_s
        for n in names:
            try:
                self.procs[n].wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(self.procs[n].pid, signal.SIGKILL)
                self.procs[n].wait()
        return {n: self.procs[n].returncode for n in names}

    def close(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        for log in self._logs:
            log.close()


class Progress:
    """One status line, rewritten in place on a terminal, every few steps otherwise."""

    def __init__(self, total_steps: int, stream=sys.stderr):
        self.total = total_steps
        self.stream = stream
        self.tty = stream.isatty()
        self.last_printed = -1

    def __call__(self, rec) -> None:
        line = (
            f'step {rec.step:4d}/{self.total}  found {rec.found_true}/{rec.n_targets}'
            f' (+{rec.found_false} false)  live agents {rec.live_agents}  [{rec.state.name}]'
        )
        if self.tty:
            self.stream.write('\r' + line)
            if rec.state.name in ('FINISHED', 'TIMED_OUT'):
                self.stream.write('\n')
        elif (
            self.last_printed < 0
            or rec.step - self.last_printed >= 10
            or rec.state.name in ('FINISHED', 'TIMED_OUT')
        ):
            self.stream.write(line + '\n')
            self.last_printed = rec.step
        self.stream.flush()


def _monitor_node():
    """An rclpy node of our own that follows /mission/status for the progress line."""
    import rclpy

    from coopsearch_agent import qos, topics
    from coopsearch_msgs.msg import MissionStatus
    from coopsearch_sim.conversions import status_from_msg

    rclpy.init()
    node = rclpy.create_node('launcher')
    latest = {}
    node.create_subscription(
        MissionStatus, topics.STATUS, lambda msg: latest.update(rec=status_from_msg(msg)), qos.STEP
    )
    return rclpy, node, latest


def launch(
    mission_path,
    out: pathlib.Path,
    domain_id: int | None = None,
    record: bool = True,
    timeout_s: float | None = None,
    stream=sys.stderr,
) -> int:
    """Run a mission as separate processes; returns the exit status (0 = mission completed)."""
    mission = resolve(load_mission(mission_path))  # validated before anything starts
    out.mkdir(parents=True, exist_ok=True)
    (out / 'logs').mkdir(exist_ok=True)
    bag_dir = out / 'bag' if record else None
    if bag_dir is not None and bag_dir.exists():
        import shutil

        shutil.rmtree(bag_dir)
    config_path = (out / 'config.yaml').resolve()
    config_path.write_text(dump_mission(mission))
    domain_id = default_domain_id() if domain_id is None else domain_id
    if not 0 <= domain_id <= 232:
        raise ValueError(f'domain_id must be in [0, 232], got {domain_id}')
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env = ros_env(domain_id)
    specs = process_specs(mission, config_path, bag_dir.resolve() if bag_dir else None)
    group = ProcessGroup(env, out / 'logs')
    progress = Progress(mission.steps, stream)
    t = mission.timing
    timeout_s = timeout_s or (t.start_timeout_s + mission.steps * t.agent_timeout_s)
    t0 = time.perf_counter()
    status = 1
    codes = {}
    rclpy, node, latest = _monitor_node()
    shown = None
    try:
        for name, argv in specs:
            group.start(name, argv)
        stream.write(
            f'launch: {len(specs)} processes on ROS_DOMAIN_ID={domain_id}, '
            f'logs in {out / "logs"}\n'
        )
        deadline = time.monotonic() + timeout_s
        failed = None
        while group.alive('sim'):
            rclpy.spin_once(node, timeout_sec=0.05)
            rec = latest.get('rec')
            if rec is not None and rec is not shown:
                progress(rec)
                shown = rec
            dead = [
                n
                for n in group.procs
                if n != 'sim'
                and not group.alive(n)
                and group.procs[n].returncode not in (0, None)
                and not n.startswith('agent')
            ]
            if dead:
                failed = f'{dead[0]} exited with {group.procs[dead[0]].returncode}'
                break
            if time.monotonic() > deadline:
                failed = f'mission did not finish within {timeout_s:.0f} s'
                break
        end = time.monotonic() + 0.5  # take the last status messages for the progress line
        while time.monotonic() < end and (
            shown is None or shown.state.name not in ('FINISHED', 'TIMED_OUT')
        ):
            rclpy.spin_once(node, timeout_sec=0.05)
            rec = latest.get('rec')
            if rec is not None and rec is not shown:
                progress(rec)
                shown = rec
        sim_code = group.procs['sim'].poll()
        agents = [n for n in group.procs if n.startswith('agent_')]
        if failed is None:
            # agents leave by themselves once the mission is over; give them the grace period
            end = time.monotonic() + GRACE_S
            while any(group.alive(n) for n in agents) and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
        codes = group.stop(agents + ['sim'])
        if record:
            codes.update(group.stop(['recorder']))
        if failed is not None:
            stream.write(f'launch: {failed}; see {out / "logs"}\n')
        elif sim_code != 0:
            stream.write(
                f'launch: the simulator exited with {sim_code}; see {out / "logs" / "sim.log"}\n'
            )
        else:
            status = 0
    except KeyboardInterrupt:
        stream.write('\nlaunch: interrupted, stopping every process\n')
        codes = group.stop()
        status = 130
    finally:
        group.close()
        node.destroy_node()
        rclpy.try_shutdown()
    wall = time.perf_counter() - t0
    if record and status == 0:
        from coopsearch_tools.results import outputs_from_bag

        summary = outputs_from_bag(
            mission,
            bag_dir,
            out,
            {'mode': 'launch', 'wall_time_s': wall, 'domain_id': domain_id, 'exit_codes': codes},
        )
        stream.write(
            f'launch: {summary["outcome"]} at step {summary["steps"]}: '
            f'{summary["found_true"]}/{summary["n_targets"]} targets found '
            f'({summary["found_false"]} falsely), wall time {wall:.1f} s\n'
            f'launch: results in {out}/ (steps.csv, metrics.json, summary.png, bag/)\n'
        )
    elif status == 0:
        (out / 'metrics.json').write_text(
            json.dumps({'mode': 'launch', 'wall_time_s': wall, 'exit_codes': codes}, indent=2)
            + '\n'
        )
    return status
