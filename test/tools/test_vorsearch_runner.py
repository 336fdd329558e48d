"""``coopsearch run`` of chapter 6 missions (coopsearch_tools.vorsearch_runner and
vorsearch_outputs).

The runner calls the cores in the nodes' order with the nodes' message round trips; the core's
own in-process loop (:func:`coopsearch_sim.core.vorsearch_world.simulate_config`, written for the
experiments, without any round trip) is an independent oracle: on the same mission both must
give the same scans, poses, commands, modes and clamps bit for bit.  The outputs are checked
against that oracle's numbers (times to fractions of E0, saturated share, mode switches) and
against the spec's invariants (E non-increasing, |u| <= u_max).

Wheeled robots (vorsearch.kinds): the agents' commands go through the DFL compensator, whose
job is to make a unicycle a double integrator; the oracle is a double integrator driven open
loop by the same commands, which the unicycles must follow to first order in the substep."""

import csv
import io
import json
import math
import pathlib

import numpy as np
import pytest
import yaml

from coopsearch_agent.core.control.dfl import DflController
from coopsearch_agent.core.mission.schema import parse_mission, replace
from coopsearch_agent.mission_io import dump_mission, load_mission
from coopsearch_sim.core.vorsearch_world import simulate_config
from coopsearch_tools import cli
from coopsearch_tools import vorsearch_outputs as vout
from coopsearch_tools.vorsearch_runner import run_vorsearch, wmr_controller


def mission(seed=1, n=3, **keys):
    return parse_mission(
        {
            'name': 'ch6-runner-test',
            'seed': seed,
            'agents': {'count': n},
            'vorsearch': {
                'enabled': True,
                'width_m': 2.0,
                'height_m': 2.0,
                'total': 400.0,
                'cap_s': 20.0,
                **keys,
            },
        }
    )


CASES = [
    pytest.param(mission(), id='uniform-random-starts'),
    pytest.param(mission(seed=3, n=2, scenario='gaussians', sigma_m=0.6, starts='corner',
                         conflict='priority', cap_s=8.0), id='gaussians-corner-priority'),
    pytest.param(mission(seed=2, n=4, width_m=3.0, height_m=2.0, cell_m=0.2, total=150.0,
                         k_u=0.0, cap_s=6.0), id='point-masses-4-agents'),
]  # fmt: skip


@pytest.mark.parametrize('m', CASES)
def test_the_runner_equals_the_cores_own_loop_bit_for_bit(m):
    got = run_vorsearch(m)
    want = simulate_config(m.vorsearch, m.agents.count, m.seed)
    recs = got.records
    assert [r.step for r in recs] == list(range(len(want.t_s)))
    assert np.array_equal([r.error for r in recs], want.error)
    assert np.array_equal([r.min_distance for r in recs], want.min_distance)
    assert np.array_equal([r.collisions for r in recs], want.collisions)
    assert np.array_equal([r.phi_min for r in recs], want.phi_min)
    assert np.array_equal([[r.x, r.y] for r in recs], want.positions.transpose(0, 2, 1))
    assert [r.clamps for r in recs[1:]] == list(want.clamps)
    assert recs[0].clamps == 0 and recs[-1].clamps_total == int(want.clamps.sum())
    assert all(r.error0 == want.e0 for r in recs) and [r.done for r in recs][-2:] == [False, True]
    n = m.agents.count
    by = sorted(got.agent_records, key=lambda r: (r.step, r.agent_id))
    assert len(by) == n * (len(recs) - 1)
    u = np.array([math.sqrt(r.ux * r.ux + r.uy * r.uy) for r in by]).reshape(-1, n)
    assert np.array_equal(u, want.u_norm)
    assert np.array_equal(np.array([r.mode for r in by]).reshape(-1, n), want.modes)
    assert np.array_equal(np.array([r.saturated for r in by]).reshape(-1, n), want.saturated)
    assert np.array_equal(np.array([r.stalled for r in by]).reshape(-1, n), want.stalled)


def test_the_outputs_hold_the_runs_numbers(tmp_path):
    m = mission()
    got = run_vorsearch(m)
    want = simulate_config(m.vorsearch, 3, 1)
    summary = vout.write_vorsearch_outputs(
        tmp_path, got.records, got.agent_records, 3, 0.1, {'mode': 'run'}
    )
    rows = list(csv.DictReader(io.StringIO((tmp_path / 'steps.csv').read_text())))
    assert len(rows) == len(want.t_s) and rows[0]['step'] == '0'
    err = [float(r['error']) for r in rows]
    assert err == list(want.error) and all(a >= b for a, b in zip(err, err[1:]))  # 3.3 invariant
    assert [float(r['t_s']) for r in rows] == pytest.approx(list(want.t_s), abs=1e-12)
    assert float(rows[5]['error_fraction']) == want.error[5] / want.e0
    for j in (1, 2, 3):
        assert [float(r[f'agent_{j}_x']) for r in rows] == list(want.positions[:, j - 1, 0])
        assert [float(r[f'agent_{j}_u']) for r in rows[:-1]] == list(want.u_norm[:, j - 1])
        assert max(float(r[f'agent_{j}_u']) for r in rows[:-1]) <= 0.5 + 1e-12
        assert {r[f'agent_{j}_mode'] for r in rows[:-1]} <= {'NOMINAL', 'PERTURB', 'CONFLICT'}
        # no command after the last scan
        assert (rows[-1][f'agent_{j}_mode'], rows[-1][f'agent_{j}_u']) == ('', '')
    agents = list(csv.DictReader(io.StringIO((tmp_path / 'agents.csv').read_text())))
    assert len(agents) == 3 * (len(rows) - 1)
    assert {a['q_star_x'] == '' for a in agents if a['mode'] == 'NOMINAL'} == {True}
    assert {a['q_star_x'] == '' for a in agents if a['mode'] != 'NOMINAL'} == {False}
    on_disk = json.loads((tmp_path / 'metrics.json').read_text())
    assert on_disk == summary
    assert summary['reached_zero'] == want.reached_zero is True
    for f in (0.5, 0.1, 0.01, 0.0):
        assert summary[f'time_to_{f:g}_s'] == pytest.approx(want.time_to(f), abs=1e-12)
    assert summary['saturated_fraction'] == pytest.approx(want.saturated_fraction, rel=1e-15)
    assert summary['mode_switches'] == list(want.mode_switches)
    assert summary['clamps'] == int(want.clamps.sum()) > 0
    assert summary['min_distance'] == float(want.min_distance.min())
    assert summary['mean_u'] == pytest.approx(float(want.u_norm.mean()), rel=1e-12)
    assert summary['mean_v'] == pytest.approx(float(want.v_norm.mean()), rel=1e-12)
    assert sum(summary['mode_steps'].values()) == want.modes.size


def test_a_lone_agent_has_no_distance_and_the_metrics_stay_json(tmp_path):
    m = mission(n=1, cap_s=1.0)
    got = run_vorsearch(m)
    summary = vout.write_vorsearch_outputs(tmp_path, got.records, got.agent_records, 1, 0.1, {})
    assert summary['min_distance'] is None and summary['time_to_0_s'] is None
    json.loads((tmp_path / 'metrics.json').read_text())  # strict JSON: no Infinity, no NaN
    assert (tmp_path / 'steps.csv').read_text().splitlines()[1].split(',')[5] == 'inf'


def test_coopsearch_run_dispatches_a_chapter_6_mission(tmp_path, capsys):
    path = tmp_path / 'ch6.yaml'
    path.write_text(dump_mission(mission(cap_s=2.0)))
    assert cli.main(['run', str(path), '--out', str(tmp_path / 'out')]) == 0
    assert 'run: 2 s, E = ' in capsys.readouterr().out
    out = tmp_path / 'out'
    assert yaml.safe_load((out / 'config.yaml').read_text())['vorsearch']['enabled'] is True
    rows = (out / 'steps.csv').read_text().splitlines()
    assert len(rows) == 1 + 21  # header, scans 0..20


# ----------------------------------------------------------------------------- wheeled robots

MISSIONS = pathlib.Path(__file__).resolve().parents[2] / 'missions'


def wheeled(seed=3, cap_s=3.0, **wmr):
    """Three unicycles in the 3 x 3 m room of missions/ch6_wmr.yaml."""
    return mission(seed=seed, width_m=3.0, height_m=3.0, total=900.0, cap_s=cap_s,
                   kinds=['unicycle'] * 3, wmr=wmr)  # fmt: skip


def dfl_tracking_error(m):
    """Largest gap [m] between the unicycles' positions and a double integrator driven open loop
    by the same commands (the agents' records), from the start at the DFL's initial velocity
    ``xi0`` along the heading each robot starts with (facing the room's centre); every agent's
    smallest speed on the way [m/s]; the run."""
    run = run_vorsearch(m)
    recs = run.records
    p = np.array([recs[0].x, recs[0].y]).T
    th0 = np.arctan2(1.5 - p[:, 1], 1.5 - p[:, 0])
    v = m.vorsearch.wmr.xi0 * np.column_stack([np.cos(th0), np.sin(th0)])
    u = np.zeros((len(recs) - 1, 3, 2))
    for r in run.agent_records:
        u[r.step, r.agent_id - 1] = (r.ux, r.uy)
    gap, slowest = 0.0, np.inf
    for k in range(len(recs) - 1):
        p, v = p + 0.1 * v + 0.005 * u[k], v + 0.1 * u[k]  # (4-9), exact
        gap = max(gap, float(np.abs(p - np.array([recs[k + 1].x, recs[k + 1].y]).T).max()))
        slowest = min(slowest, float(np.sqrt((v * v).sum(axis=1)).min()))
    return gap, slowest, run


def test_the_dfl_chain_makes_the_unicycles_double_integrators():
    # (4-16)* is exact while no limit is active and |xi| > xi_min; its only error is the Euler
    # step of xi, first order in dt / substeps (core/control/dfl.py).  Wide limits, 3 s, seed 3:
    # the robots travel about 0.9 m, never touch a wall and never slow below 0.05 m/s.
    gap10, slowest, run = dfl_tracking_error(wheeled(substeps=10, v_max=5.0, w_max=100.0))
    gap100, _, _ = dfl_tracking_error(wheeled(substeps=100, v_max=5.0, w_max=100.0))
    assert run.records[-1].clamps_total == 0 and slowest > 0.02  # the preconditions
    travel = max(abs(a - b) for a, b in zip(run.records[-1].x, run.records[0].x))
    assert travel > 0.5
    assert 1e-4 < gap10 < 0.03  # 1.6 cm measured
    assert gap100 < gap10 / 5  # first order: 1.6 mm measured
    # (with the mission's own limits the start saturates w: from xi0 = 0.05 m/s, w = u_perp /
    # xi0 reaches 10 rad/s > w_max = 3, and the gap is 9 cm after 1 s: limits, not the chain)


def test_a_wheeled_team_clears_the_room_within_its_walls():
    m = load_mission(MISSIONS / 'ch6_wmr.yaml')
    assert m.vorsearch.kinds == ('unicycle',) * 3 and m.agents.count == 3
    run = run_vorsearch(m)
    recs = run.records
    xy = np.array([[r.x, r.y] for r in recs])  # (K, 2, n)
    v = np.hypot([r.vx for r in recs], [r.vy for r in recs])
    assert recs[-1].error == 0.0 and recs[-1].step < round(m.vorsearch.cap_s / 0.1)
    assert all(a.error >= b.error for a, b in zip(recs, recs[1:]))  # spec 3.3 invariant
    assert np.all((xy >= 0.0) & (xy <= 3.0))  # the walls hold
    assert recs[-1].clamps_total > 0 and np.any((xy == 0.0) | (xy == 3.0))  # and were hit
    assert np.all(v <= m.vorsearch.wmr.v_max + 1e-12)  # the speed is the DFL's, clipped
    paths = np.sqrt((np.diff(xy, axis=0) ** 2).sum(axis=1)).sum(axis=0)
    assert np.all(paths > 1.0)  # every robot moved (1.6 to 3.9 m)
    assert max(math.hypot(r.ux, r.uy) for r in run.agent_records) <= 0.5 + 1e-12
    assert min(r.min_distance for r in recs) > 2 * m.vorsearch.r_o_m
    # the same team as double integrators: other paths (the plant is not bypassed), about the
    # same time to clear the room (39.4 s against 35.2 s)
    points = run_vorsearch(replace(m, vorsearch={'kinds': []}))
    assert points.records[-1].error == 0.0
    assert [r.x for r in points.records[:20]] != [r.x for r in recs[:20]]
    assert recs[-1].step < 1.5 * points.records[-1].step


def test_the_runners_controller_is_the_wmr_nodes_with_the_missions_limits():
    w = wheeled(xi0=0.1, xi_min=0.03, v_max=0.4, w_max=2.0, cmd_timeout_s=0.5, substeps=7)
    dfl = wmr_controller(w.vorsearch.wmr)
    assert (dfl.xi, dfl.substeps) == (0.1, 7)
    ref = DflController(xi0=0.1, xi_min=0.03, v_max=0.4, w_max=2.0, cmd_timeout_s=0.5,
                        substeps=7)  # fmt: skip
    for k in range(5):
        u, th = (0.3 * (-1) ** k, 0.2), 0.4 * k
        assert np.array_equal(dfl.step(u, th, 0.1), ref.step(u, th, 0.1))
    with pytest.raises(ValueError, match='config must be a WmrConfig'):
        wmr_controller(w.vorsearch)
