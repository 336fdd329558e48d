"""``coopsearch run`` of chapter 6 missions (coopsearch_tools.vorsearch_runner and
vorsearch_outputs).

The runner calls the cores in the nodes' order with the nodes' message round trips; the core's
own in-process loop (:func:`coopsearch_sim.core.vorsearch_world.simulate_config`, written for the
experiments, without any round trip) is an independent oracle: on the same mission both must
give the same scans, poses, commands, modes and clamps bit for bit.  The outputs are checked
against that oracle's numbers (times to fractions of E0, saturated share, mode switches) and
against the spec's invariants (E non-increasing, |u| <= u_max)."""

import csv
import io
import json
import math

import numpy as np
import pytest
import yaml

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.mission_io import dump_mission
from coopsearch_sim.core.vorsearch_world import simulate_config
from coopsearch_tools import cli
from coopsearch_tools import vorsearch_outputs as vout
from coopsearch_tools.vorsearch_runner import run_vorsearch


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
