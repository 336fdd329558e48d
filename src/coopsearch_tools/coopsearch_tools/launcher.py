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

import dataclasses
import json
import math
import os
import pathlib
import signal
import subprocess
import sys
import time

from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.mission_io import dump_mission, load_mission
from coopsearch_sim.core.world import FINAL_STATES

#: How long processes get to exit after SIGINT before they are killed [s].
GRACE_S = 10.0


#: Processes whose exit is the simulator's business (its watchdog takes a silent one out);
#: the others (recorder, wheeled robots' DFL nodes) must live as long as the mission.
TEAM = ('agent_', 'service_')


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


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """One process of a mission: what ``ros2 run`` (or a launch file's ``Node``) starts."""

    name: str  # the process's name (its log file)
    package: str
    executable: str
    namespace: str  # '' for the global nodes
    params: dict

    def argv(self) -> list:
        out = [executable(self.package, self.executable), '--ros-args']
        if self.namespace:
            out += ['-r', f'__ns:=/{self.namespace}']
        for key, value in self.params.items():
            out += ['-p', f'{key}:={value}']
        return out


def mission_nodes(mission: Mission, config_path, bag_dir=None, status_subscribers=0) -> list:
    """Every node of a mission, in start order: the recorder (when recording), the simulator
    (``coverage_sim_node`` for a chapter 4 mission, ``hex_sim_node`` for chapter 5,
    ``vorsearch_sim_node`` for chapter 6), one ``agent_node`` (``hex_agent_node``,
    ``vorsearch_agent_node``) per search agent, and per service agent a
    ``service_node``; beside every wheeled robot's agent (a chapter 4 service agent or a
    chapter 6 agent of kind ``unicycle``) a ``wmr_node`` in the same namespace (lockstep,
    reliable odometry, the mission's DFL limits and control period).  ``coopsearch launch``
    and the ROS 2 launch file ``mission.launch.py`` both start these."""

    def wmr_node(j: int, w, dt_s: float) -> NodeSpec:
        params = {
            'xi0': w.xi0,
            'xi_min': w.xi_min,
            'v_max': w.v_max,
            'w_max': w.w_max,
            'cmd_timeout_s': w.cmd_timeout_s,
            'substeps': w.substeps,
            'dt_s': dt_s,
            'mode': 'lockstep',
            'odom_reliability': 'reliable',
            'liveliness_lease_s': mission.timing.liveliness_lease_s,
        }
        return NodeSpec(f'wmr_{j}', 'coopsearch_agent', 'wmr_node', f'agent_{j}', params)

    extra = 1 if bag_dir is not None else 0
    config = str(config_path)
    nodes = []
    if bag_dir is not None:
        nodes.append(
            NodeSpec(
                'recorder',
                'coopsearch_tools',
                'recorder_node',
                '',
                {'output': str(bag_dir), 'mission_file': config},
            )
        )
    c = mission.coverage
    sim = 'coverage_sim_node' if c.service_count else 'sim_node'
    agent = 'agent_node'
    if mission.hex.enabled:
        sim, agent = 'hex_sim_node', 'hex_agent_node'
    if mission.vorsearch.enabled:
        sim, agent = 'vorsearch_sim_node', 'vorsearch_agent_node'
    # the launcher's own progress display listens to /mission/status (status_subscribers)
    sim_params = {'mission_file': config, 'extra_subscribers': extra}
    if status_subscribers:
        sim_params['status_subscribers'] = status_subscribers
    nodes.append(NodeSpec('sim', 'coopsearch_sim', sim, '', sim_params))
    x = mission.vorsearch
    wheeled = {i for i, k in enumerate(x.kinds, 1) if k == 'unicycle'} if x.enabled else set()
    for i in range(1, mission.agents.count + 1):
        nodes.append(
            NodeSpec(
                f'agent_{i}',
                'coopsearch_agent',
                agent,
                f'agent_{i}',
                {'agent_id': i, 'mission_file': config, 'extra_subscribers': extra},
            )
        )
        if i in wheeled:
            nodes.append(wmr_node(i, x.wmr, x.dt_s))
    kinds = c.kinds or ('double_integrator',) * c.service_count
    for k, kind in enumerate(kinds):
        j = mission.agents.count + 1 + k
        nodes.append(
            NodeSpec(
                f'service_{j}',
                'coopsearch_agent',
                'service_node',
                f'agent_{j}',
                {'agent_id': j, 'mission_file': config, 'extra_subscribers': extra},
            )
        )
        if kind == 'unicycle':
            nodes.append(wmr_node(j, c.wmr, c.dt_s))
    return nodes


def mission_steps(mission: Mission) -> int:
    """The most steps a mission runs: ``steps``, or a chapter 6 mission's cap in steps."""
    if mission.vorsearch.enabled:
        return int(round(mission.vorsearch.cap_s / mission.vorsearch.dt_s))
    return mission.steps


def parse_node_params(items) -> dict:
    """``{node: {parameter: value}}`` of ``NODE.PARAMETER=VALUE`` texts (``coopsearch launch
    --param``): ``agent_2.min_decision_s=0.5``,
    ``agent_1.qos_overrides./agent_1/sim/reading.subscription.reliability=best_effort``."""
    out: dict = {}
    for item in items or ():
        node, dot, rest = str(item).partition('.')
        name, eq, value = rest.partition('=')
        if not (node and dot and name and eq):
            raise ValueError(f'--param: expected NODE.PARAMETER=VALUE, got {item!r}')
        out.setdefault(node, {})[name] = value
    return out


def process_specs(
    mission: Mission,
    config_path: pathlib.Path,
    bag_dir: pathlib.Path | None,
    node_params: dict | None = None,
) -> list:
    """``[(name, argv), ...]`` of :func:`mission_nodes` with their installed executables; the
    simulator also waits for the launcher's status subscriber.  ``node_params``: ``{node name:
    {parameter: value}}`` added to (or replacing) those nodes' parameters."""
    nodes = mission_nodes(mission, config_path, bag_dir, 1)
    extra = dict(node_params or {})
    unknown = sorted(set(extra) - {n.name for n in nodes})
    if unknown:
        raise ValueError(
            f'--param: no node {unknown[0]!r} in this mission; its nodes are '
            f'{[n.name for n in nodes]}'
        )
    return [
        (n.name, dataclasses.replace(n, params={**n.params, **extra.get(n.name, {})}).argv())
        for n in nodes
    ]


class ProcessGroup:
    """Child processes in their own sessions, so a terminal Ctrl-C reaches only us.  Each
    child learns the launcher's pid (``node_main.PARENT_ENV``) and asks the kernel to stop it
    when the launcher dies (:func:`coopsearch_agent.node_main.die_with_launcher`): no
    ``preexec_fn``, which is unsafe once the launcher has threads."""

    def __init__(self, env: dict, log_dir: pathlib.Path):
        self.env = env
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs = []

    def start(self, name: str, argv: list) -> None:
        log = open(self.log_dir / f'{name}.log', 'w')
        self._logs.append(log)
        from coopsearch_agent.node_main import PARENT_ENV

        self.procs[name] = subprocess.Popen(
            argv,
            env={**self.env, PARENT_ENV: str(os.getpid())},
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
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


#: On a pipe or a CI log, the progress bar is redrawn at most this often [s].
LOG_INTERVAL_S = 2.0
#: The states of a mission's last status (FINISHED, TIMED_OUT, ABORTED, RECALLED), by name.
_FINAL_STATES = tuple(s.name for s in FINAL_STATES)


class _LogLines:
    """Where the bar is drawn when the stream is not a terminal: one line per redraw.

    tqdm starts every redraw with a carriage return to overwrite the last one, which a log file
    or a CI page shows as one ever-growing line; here each redraw becomes a line of its own.
    """

    def __init__(self, stream):
        self.stream = stream
        self.last = None

    def write(self, text: str) -> int:
        line = text.replace('\r', '').rstrip()
        if line and line != self.last:  # a final redraw repeats the last line
            self.stream.write(line + '\n')
            self.last = line
        return len(text)

    def flush(self) -> None:
        self.stream.flush()


class Progress:
    """A tqdm bar over a mission's steps: step k/N, targets found (and falsely found), live
    agents and the mission state.

    Called with every step record; the bar appears with the first record and closes itself
    with the last one (``FINISHED``, ``TIMED_OUT``, ``ABORTED`` or ``RECALLED``), or on
    :meth:`close`.  On a terminal it redraws in place; elsewhere one line every
    :data:`LOG_INTERVAL_S` and at the end.
    """

    def __init__(self, total_steps: int, stream=None):
        self.total = int(total_steps)
        self.stream = sys.stderr if stream is None else stream
        self.bar = None
        self.finished = False

    def __call__(self, rec) -> None:
        from tqdm import tqdm

        if self.finished:
            return
        # chapters 4 to 6 have no targets to find (their own bars report what they do)
        found = (
            f'found {rec.found_true}/{rec.n_targets} (+{rec.found_false} false)  '
            if rec.n_targets or rec.found_false
            else ''
        )
        desc = f'{found}live agents {rec.live_agents}  [{rec.state.name}]'
        if self.bar is None:
            tty = self.stream.isatty()
            self.bar = tqdm(
                total=self.total,
                initial=rec.step,
                desc=desc,
                file=self.stream if tty else _LogLines(self.stream),
                bar_format='step {n}/{total}  {desc}  |{bar:20}| {elapsed}',
                ascii=not tty,
                dynamic_ncols=tty,
                mininterval=0.1 if tty else LOG_INTERVAL_S,
                leave=True,
            )
        else:
            self.bar.set_description_str(desc, refresh=False)
            self.bar.update(rec.step - self.bar.n)
        if rec.state.name in _FINAL_STATES:
            self.finished = True
            self.close()

    def close(self) -> None:
        """Draw the last record and end the line (idempotent)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None


#: Why the progress monitor left a /mission/status message out (the keys of
#: :attr:`StatusMonitor.dropped`): a fixed set, the offending values are not kept.
MONITOR_DROPS = (
    'malformed',  # an unknown state, per-agent arrays of the wrong length, ... (a reader's)
    'not this mission',  # agents, targets, positions or step outside the mission (results')
    'before this launch',  # published before this launch began: latched by an earlier one
    'out of order',  # a step before the newest one shown, anything after a final status, or
    # a second status of the newest step that is not that step ended
)


class StatusMonitor:
    """Follows ``/mission/status`` on ``node`` for the progress line (:attr:`latest`: the
    newest record of ``mission`` received) and the simulator's pauses (``topics.PAUSED`` of
    :mod:`coopsearch_sim.sim_node`), so that :meth:`mission_time` leaves them out.

    Anyone on the domain can publish there, and a status latched (transient-local) by an
    earlier launch reaches a later one in the same domain: a message that is malformed (an
    unknown state, mismatched arrays), cannot be this mission's
    (:func:`coopsearch_tools.results.status_problem`), was published before ``since_ns`` (its
    source timestamp, the publisher's wall clock: this launch's simulator starts after the
    monitor) or goes back (a step before the newest one, anything after a final status) is left
    out and counted in :attr:`dropped` by reason (:data:`MONITOR_DROPS`), and the monitor
    carries on.  A pause announced before ``since_ns`` is ignored, and one still held when a
    newer step comes in ends there: the simulator advances no step while paused.

    ``since_ns``: the wall clock [ns] at which the launch began (default: now); ``monotonic``:
    the clock of :meth:`mission_time` [s].
    """

    def __init__(self, node, mission: Mission, since_ns: int | None = None, monotonic=None):
        from collections import Counter

        from std_msgs.msg import Bool

        from coopsearch_agent import qos, topics
        from coopsearch_msgs.msg import MissionStatus
        from coopsearch_sim.core.control import MissionControl

        self.mission = mission
        self.latest = None
        self.dropped: Counter = Counter()
        self.since_ns = time.time_ns() if since_ns is None else int(since_ns)
        self.monotonic = time.monotonic if monotonic is None else monotonic
        #: The simulator's pauses as it announces them (the same bookkeeping as its own).
        self.control = MissionControl(self.monotonic())
        self._paused_at_ns = 0  # the source timestamp of the pause held
        # transient-local, unlike the nodes' STEP_IN: a status latched by an earlier mission
        # on the domain is then heard, and left out by its timestamp (_before)
        self.sub = qos.subscription(node, MissionStatus, topics.STATUS, self._on_status, qos.STEP)
        self.sub_paused = qos.subscription(node, Bool, topics.PAUSED, self._on_paused, qos.LATCHED)

    def mission_time(self) -> float:
        """The monotonic time [s] without the simulator's pauses: it stands still while the
        mission is paused."""
        return self.control.mission_time(self.monotonic())

    def _before(self, info) -> bool:
        """Published before this launch began (0: a middleware without source timestamps)."""
        return 0 < info['source_timestamp'] < self.since_ns

    def _hold(self, paused: bool, at_ns: int) -> None:
        from coopsearch_sim.core.control import Request
        from coopsearch_sim.core.world import MissionState

        step = 0 if self.latest is None else self.latest.step
        request = Request.PAUSE if paused else Request.RESUME
        # refused (and nothing changes) when already so
        reply = self.control.request(request, self.monotonic(), True, MissionState.RUNNING, step)
        if reply.success and paused:
            self._paused_at_ns = at_ns

    def _on_paused(self, msg, info) -> None:
        if not self._before(info):
            self._hold(bool(msg.data), info['source_timestamp'])

    def _on_status(self, msg, info) -> None:
        from coopsearch_agent.readers import ConversionError
        from coopsearch_sim.readers import status_from_msg
        from coopsearch_tools.results import status_problem

        try:
            rec = status_from_msg(msg)
        except ConversionError:
            self.dropped['malformed'] += 1
            return
        why = status_problem(rec, self.mission)
        if why is None and self._before(info):
            why = 'before this launch'
        last = self.latest
        if why is None and last is not None and (last.state.final or rec.step < last.step):
            why = 'out of order'
        if why is None and last is not None and rec.step == last.step:
            # a second status of a step only ends it and is otherwise the first (an abort, a
            # recall with nothing left to do): any other would end the bar, or move it back
            if not (rec.state.final and dataclasses.replace(rec, state=last.state) == last):
                why = 'out of order'
        if why is not None:
            self.dropped[why] += 1
            return
        sent_ns = info['source_timestamp']
        if self.control.paused and last is not None and rec.step > last.step:
            if sent_ns > self._paused_at_ns:  # a step taken after the pause: it is over
                self._hold(False, sent_ns)
        self.latest = rec


def _monitor_node(mission: Mission, since_ns: int):
    """An rclpy node of our own with a :class:`StatusMonitor`, for the progress line and the
    deadline."""
    import rclpy

    rclpy.init()
    node = rclpy.create_node('launcher')
    return rclpy, node, StatusMonitor(node, mission, since_ns)


def _exit_text(code: int) -> str:
    """``exited with code 1`` or ``was killed by SIGKILL`` (Popen's negative return codes)."""
    if code < 0:
        try:
            return f'was killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'was killed by signal {-code}'
    return f'exited with code {code}'


def launch(
    mission_path,
    out: pathlib.Path,
    domain_id: int | None = None,
    record: bool = True,
    timeout_s: float | None = None,
    stream=None,
    node_params: dict | None = None,
) -> int:
    """Run a mission as separate processes; returns the exit status.

    0: the mission completed (and, when recording, its results were rebuilt from the bag);
    1: a process failed (the simulator exited non-zero, the recorder died), the mission did not
    finish within ``timeout_s`` (default: the start timeout plus every step's agent timeout;
    the time the operator held the mission paused, ``coopsearch mission pause``, is not
    counted), or the bag misses steps; 130: interrupted.  Every process is stopped in each
    case.
    """
    stream = sys.stderr if stream is None else stream
    mission = resolve(load_mission(mission_path))  # validated before anything starts
    t = mission.timing
    if timeout_s is None:
        timeout_s = t.start_timeout_s + mission_steps(mission) * t.agent_timeout_s
    elif not 0 < timeout_s < math.inf:
        raise ValueError(f'timeout_s must be in (0, inf) [s], got {timeout_s}')
    domain_id = default_domain_id() if domain_id is None else domain_id
    if not 0 <= domain_id <= 232:
        raise ValueError(f'domain_id must be in [0, 232], got {domain_id}')
    out.mkdir(parents=True, exist_ok=True)
    logs = out / 'logs'
    logs.mkdir(exist_ok=True)
    bag_dir = out / 'bag' if record else None
    if bag_dir is not None and bag_dir.exists():
        import shutil

        shutil.rmtree(bag_dir)
    config_path = (out / 'config.yaml').resolve()
    config_path.write_text(dump_mission(mission))
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env = ros_env(domain_id)
    specs = process_specs(
        mission, config_path, bag_dir.resolve() if bag_dir else None, node_params
    )
    group = ProcessGroup(env, logs)
    progress = Progress(mission_steps(mission), stream)
    t0 = time.perf_counter()
    status = 1
    codes = {}
    rclpy, node, monitor = _monitor_node(mission, time.time_ns())
    shown = None

    def show_latest() -> None:
        nonlocal shown
        rec = monitor.latest
        if rec is not None and rec is not shown:
            progress(rec)
            shown = rec

    def step_label() -> str:
        return f' at step {shown.step}' if shown is not None else ' before the first step'

    try:
        for name, argv in specs:
            group.start(name, argv)
        stream.write(
            f'launch: {len(specs)} processes on ROS_DOMAIN_ID={domain_id}, logs in {logs}\n'
        )
        start = monitor.mission_time()  # the deadline leaves the mission's pauses out
        failed = None
        while group.alive('sim'):
            rclpy.spin_once(node, timeout_sec=0.05)
            show_latest()
            # a dead agent is the simulator's business (its watchdog takes it out of the team);
            # any other process dying ends the run
            dead = [
                n
                for n in group.procs
                if n != 'sim' and not n.startswith(TEAM) and not group.alive(n)
            ]
            if dead:
                name, code = dead[0], group.procs[dead[0]].returncode
                failed = f'the {name} {_exit_text(code)}{step_label()}; see {logs / name}.log'
                break
            if monitor.mission_time() - start > timeout_s:
                held = monitor.control.paused_total_s
                paused = f', {held:.1f} s paused not counted' if held else ''
                failed = (
                    f'the mission did not finish within {timeout_s:g} s (timeout{paused})'
                    f'{step_label()}'
                )
                break
        end = time.monotonic() + 0.5  # take the last status messages for the progress line
        while time.monotonic() < end and (shown is None or shown.state.name not in _FINAL_STATES):
            rclpy.spin_once(node, timeout_sec=0.05)
            show_latest()
        sim_code = group.procs['sim'].poll()
        agents = [n for n in group.procs if n.startswith(TEAM)]
        drivers = [n for n in group.procs if n.startswith('wmr_')]  # never leave by themselves
        if failed is None and sim_code == 0:
            # agents leave by themselves once the mission is over; give them the grace period
            end = time.monotonic() + GRACE_S
            while any(group.alive(n) for n in agents) and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
        codes = group.stop(agents + drivers + ['sim'])
        if record:
            codes.update(group.stop(['recorder']))
            if failed is None and codes['recorder'] != 0:
                failed = (
                    f'the recorder {_exit_text(codes["recorder"])}; the bag may be incomplete, '
                    f'see {logs / "recorder.log"}'
                )
        progress.close()
        if failed is not None:
            stream.write(f'launch: {failed}; every process stopped\n')
        elif sim_code != 0:
            stream.write(
                f'launch: the simulator {_exit_text(sim_code)}{step_label()}; '
                f'see {logs / "sim.log"}\n'
            )
        else:
            status = 0
    except KeyboardInterrupt:
        progress.close()
        stream.write('\nlaunch: interrupted, stopping every process\n')
        codes = group.stop()
        status = 130
    finally:
        group.close()
        node.destroy_node()
        rclpy.try_shutdown()
    wall = time.perf_counter() - t0
    if record and status == 0:
        from coopsearch_agent import topics
        from coopsearch_tools.results import mission_outputs, read_topic, step_records

        try:
            if shown is None or shown.state.name not in _FINAL_STATES:
                # the live feed missed the end (our monitor matched the simulator late, or
                # not at all before it left): the bag has every step, show the last one
                progress(step_records(read_topic(bag_dir, topics.STATUS), bag_dir, mission)[-1])
            extra = {
                'mode': 'launch',
                'wall_time_s': wall,
                'domain_id': domain_id,
                'exit_codes': codes,
            }
            _, lines = mission_outputs(mission, bag_dir, out, extra)
        except RuntimeError as exc:
            stream.write(f'launch: cannot rebuild the results: {exc}\n')
            return 1
        lines[-2] += f', wall time {wall:.1f} s'
        if monitor.dropped:
            why = ', '.join(f'{n} {reason}' for reason, n in sorted(monitor.dropped.items()))
            lines.insert(
                0,
                f'the progress line ignored {sum(monitor.dropped.values())} '
                f'/mission/status messages ({why})',
            )
        stream.write(''.join(f'launch: {line}\n' for line in lines))
    elif status == 0:
        (out / 'metrics.json').write_text(
            json.dumps({'mode': 'launch', 'wall_time_s': wall, 'exit_codes': codes}, indent=2)
            + '\n'
        )
    return status
