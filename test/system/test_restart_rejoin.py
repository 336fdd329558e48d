"""An agent killed with SIGKILL mid-mission and started again, and an agent that joins late,
through real processes (`coopsearch launch`, lockstep): each gets back every reading the team
took, from its teammates (comms.resync), and its maps equal to 1e-12 the maps of that set of
readings, as every teammate's do.

The readings are the simulator's own (`/agent_i/sim/reading` in the bag, unique by (agent,
seq)); each agent's set is the digest of its last share (`comms/outbox`); its maps are its
last `belief` snapshot of the same step, in double precision (`record.belief_precision`)."""

import os
import signal
import subprocess

import pytest
import yaml
from numpy.testing import assert_allclose
from system_helpers import Launched, our_processes
from testing_utils import wait_for

from coopsearch_agent.conversions import reading_from_msg, share_from_msg
from coopsearch_agent.core.belief.scenario import Belief
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.readers import belief_layers
from coopsearch_tools.launcher import mission_nodes
from coopsearch_tools.results import read_topics

pytestmark = pytest.mark.system

STEPS = 40
MISSION = {
    'name': 'restart',
    'seed': 4,
    'steps': STEPS,
    'grid': {'width': 16, 'height': 16},
    'targets': {'count': 2, 'region_size': 6},
    'agents': {'count': 3, 'speed': 2.0},
    # a weak sensor and a high threshold: the mission runs to its step limit
    'sensor': {'gamma': 0.7, 'epsilon': 0.2, 'footprint': 2},
    'belief': {'scenario': 7, 'threshold': 0.999999},
    'planner': {'T': 3, 'cooperation': 'geometric'},
    'comms': {'resync_batch': 16},
    'record': {'belief_every': 1, 'belief_precision': 'double'},
    # the restarted process must be up within this of the resume, or it is declared failed
    'timing': {'agent_timeout_s': 15.0},
}


def digest_set(share) -> set:
    return {(j, s) for j, ranges in share.digest for lo, hi in ranges for s in range(lo, hi + 1)}


def check_reconverged(out, ids, margin: int, lost=frozenset()) -> None:
    """Every agent's last digest holds every reading of steps <= its step - margin (but those
    in ``lost``: given to a process that was dead, fused by nobody), and its snapshot of that
    step is the map of its digest's readings (1e-12)."""
    mission = load_mission(out / 'config.yaml')
    res, nh = mission.grid.resolution_m, mission.agents.n_headings
    names = [f'/agent_{i}/{t}' for i in ids for t in ('sim/reading', 'comms/outbox', 'belief')]
    got = read_topics(out / 'bag', names)
    readings = {}
    for i in ids:
        for _, msg in got[f'/agent_{i}/sim/reading']:
            r = reading_from_msg(msg, res, nh)
            readings[(r.agent_id, r.seq)] = r
    for i in ids:
        last = share_from_msg(got[f'/agent_{i}/comms/outbox'][-1][1], res, nh)
        held = digest_set(last)
        want = {k for k, r in readings.items() if r.step <= last.step - margin} - lost
        assert want <= held, (i, sorted(want - held)[:10])
        assert held <= set(readings), i  # nothing it holds that the simulator did not give
        # the snapshot after its last decision, or the one it sends when the mission is over
        # (latched, depth 1: the recorder may keep only the later; nothing is fused between)
        snap = [m for _, m in got[f'/agent_{i}/belief'] if m.step >= last.step]
        assert snap and len(snap[-1].data64), i
        belief = Belief(mission)
        for key in sorted(held, key=lambda k: (readings[k].step, k)):
            belief.apply(readings[key])
        assert snap[-1].version == len(held)
        assert_allclose(belief_layers(snap[-1]), belief.probabilities(), rtol=0, atol=1e-12)


def test_an_agent_killed_and_started_again_rebuilds_the_teams_maps(tmp_path):
    """The operator pauses at step 12 (a lockstep team of two would finish before a new
    process is up), agent 2 is killed with SIGKILL and the same node started again, empty;
    on resume it takes up the step the simulator waits at (its topics' history holds that
    step's inputs) and gets the readings it lost from its teammates."""
    path = tmp_path / 'mission.yaml'
    path.write_text(yaml.safe_dump(MISSION))
    out = (tmp_path / 'launch').resolve()
    run = Launched(path, out)
    again, log = None, open(tmp_path / 'agent_2_again.log', 'w')
    try:
        held = run.pause_running(min_step=12)
        pids = our_processes(f'agent_node.*__ns:=/agent_2 .*{out}')
        assert len(pids) == 1, pids
        os.kill(pids[0], signal.SIGKILL)
        wait_for(lambda: not our_processes(f'agent_node.*__ns:=/agent_2 .*{out}'), 10,
                 what='agent 2 gone')  # fmt: skip
        # the same node again, as `ros2 run` starts it: empty maps, nothing fused
        config = out / 'config.yaml'
        spec = next(
            n for n in mission_nodes(load_mission(config), config, out / 'bag')
            if n.name == 'agent_2'
        )  # fmt: skip
        env = dict(os.environ, ROS_DOMAIN_ID=str(run.domain))
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        again = subprocess.Popen(spec.argv(), env=env, stdout=log, stderr=subprocess.STDOUT)
        run.spin_until(
            lambda: ' up: ' in (tmp_path / 'agent_2_again.log').read_text(), 60, 'agent 2 up'
        )
        ok, message = run.call('resume')
        assert ok, message
        assert run.finish() == 0, run.text()
        wait_for(lambda: again.poll() is not None, 30, what='the restarted agent to exit')
        assert again.returncode == 0, (tmp_path / 'agent_2_again.log').read_text()[-3000:]
    finally:
        if again is not None and again.poll() is None:
            again.kill()
            again.wait()
        log.close()
        run.stop()
    # agent 2 never left the team: every step's status has it
    status = read_topics(out / 'bag', ['/mission/status'])['/mission/status']
    assert all(2 in m.agent_ids for _, m in status) and held >= 12
    # the delay is 0: a reading of step s reaches every teammate at s + 1; a resend of a
    # batch of 16 per share takes a round trip (2 steps) more
    check_reconverged(out, (1, 2, 3), margin=3)


def test_an_agent_that_joins_late_learns_what_the_team_saw(tmp_path):
    raw = dict(MISSION, agents=dict(MISSION['agents'], join_steps=[0, 0, 15]))
    path = tmp_path / 'mission.yaml'
    path.write_text(yaml.safe_dump(raw))
    out = (tmp_path / 'launch').resolve()
    run = Launched(path, out)
    try:
        run.spin_until(lambda: run.status and run.status[-1].step >= 16, 90, 'step 16')
        assert list([s.agent_ids for s in run.status if s.step == 14][-1]) == [1, 2]
        assert 3 in run.status[-1].agent_ids
        assert run.finish() == 0, run.text()
    finally:
        run.stop()
    check_reconverged(out, (1, 2, 3), margin=3)
    rows = (out / 'steps.csv').read_text().splitlines()
    assert len(rows) == 1 + STEPS + 1
    got = read_topics(out / 'bag', ['/agent_3/comms/outbox'])['/agent_3/comms/outbox']
    assert min(m.step for _, m in got) == 15  # it said nothing before its step
