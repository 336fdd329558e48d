"""Chapter 6 experiments: shrunk runs end to end through the code path of `coopsearch
experiment ch6-*` (files, seed pairing, CSVs holding the runs), the per-run invariants and the
saturation count on hand-made records (each shown to flag what breaks it), and the acceptance
bars of spec 3.7 on hand-made numbers, met and not met."""

import argparse
import json

import numpy as np
import pytest

from coopsearch_sim.core.vorsearch_world import simulate_config
from coopsearch_tools.experiments import ch6
from coopsearch_tools.verbs import experiment as verb

CAP_S = 6.0  # 60 steps: the machinery, not the search


# ---- whole experiments ---------------------------------------------------------------------


@pytest.fixture(scope='module', params=['ch6-uniform', 'ch6-gaussian'])
def shrunk(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param)
    result = ch6.run_vorsearch_experiment(
        request.param, 2, 1, out, seed=4, sensitivity_runs=1, cap_s=CAP_S
    )
    return request.param, out, result


def test_a_shrunk_experiment_writes_its_files(shrunk):
    name, out, _ = shrunk
    exp = ch6.get(name)
    saved = json.loads((out / 'results.json').read_text())
    labels = {ch6.label_of(g, n) for g in exp.groups for n in exp.teams}
    assert set(saved['summary']) == labels
    assert all(saved['summary'][k]['runs'] == 2 for k in labels)
    assert set(saved['sensitivity']) == {
        f'mass_scale {s:g}, {n} agents' for s in (1, 10, 100) for n in exp.teams
    }
    assert all(s['runs'] == 1 for s in saved['sensitivity'].values())
    stem = name.replace('-', '_')
    for f in (f'{stem}.png', f'{stem}_control.png', f'{stem}_snapshots.png', 'table.md'):
        assert (out / f).stat().st_size > 1000, f
    assert saved['snapshot_replay_matches'] == [True, True]  # the replayed maps are the runs'
    table = (out / 'table.md').read_text()
    assert 'Acceptance (spec 3.7)' in table and '1 runs per row' in table
    n_runs = len(labels) * 2 + len(exp.sensitivity) * len(exp.teams)
    assert len(saved['runs']) == n_runs == len(list((out / 'runs').glob('*.csv')))
    # every run keeps its invariants at this length too
    assert all(all(r['invariants']['held'].values()) for r in saved['runs'])


def test_variants_are_paired_by_seed(shrunk):
    name, _, result = shrunk
    exp = ch6.get(name)
    runs = result['runs']
    for label, s in result['summary'].items():
        assert s['seeds'] == [4, 5], label
    for seed in (4, 5):
        mine = [r for r in runs if r['seed'] == seed]
        # one density per seed: the Gaussian centres are the same in every variant
        assert len({json.dumps(r['centres']) for r in mine}) == 1
        by = {(r['group'], r['n_agents']): r for r in mine}
        for group in exp.groups:
            small, big = by[(group, 3)], by[(group, 5)]
            if name == 'ch6-uniform':  # the 5-agent team's first three start where the 3 do
                assert big['start_positions'][:3] == small['start_positions']
            assert small['e0'] == big['e0']
        full, pm = by[(exp.main, 3)], by[(exp.ablation, 3)]
        assert full['start_positions'] == pm['start_positions']
        assert (full['k_u'], pm['k_u']) == (0.5, 0.0)
    if name == 'ch6-gaussian':
        corner = [r for r in runs if r['group'] == exp.main]
        spaced = [r for r in runs if r['group'] == exp.spaced]
        assert all(r['starts_inside_band'] for r in corner)  # 1.1 m < 2 r_gamma
        assert not any(r['starts_inside_band'] for r in spaced)  # 2.2 m >= 2 r_gamma


def test_a_run_csv_holds_the_run(shrunk):
    name, out, result = shrunk
    exp = ch6.get(name)
    m = ch6.mission_for(exp, exp.main, 5, 5, CAP_S)
    run = simulate_config(m.vorsearch, 5, 5)
    text = (out / 'runs' / 'full_law_5_agents_seed5.csv').read_text().splitlines()
    head = text[0].split(',')
    table = np.array([[float(v) for v in line.split(',')] for line in text[1:]])
    assert len(table) == len(run.t_s) == int(CAP_S / 0.1) + 1
    np.testing.assert_allclose(table[:, head.index('E')], run.error, rtol=1e-6)
    np.testing.assert_allclose(table[:, head.index('x5_m')], run.positions[:, 4, 0], atol=1e-6)
    np.testing.assert_allclose(table[:-1, head.index('u2')], run.u_norm[:, 1], rtol=1e-6)
    assert np.isnan(table[-1, head.index('u2')])  # no command after the last scan
    row = next(
        r for r in result['runs'] if r['variant'] == 'full law, 5 agents' and r['seed'] == 5
    )
    assert row['min_distance_m'] == pytest.approx(float(run.min_distance.min()))
    assert row['mode_switches'] == run.mode_switches.tolist()


def test_sensitivity_runs_only_for_chapter_6():
    parser = argparse.ArgumentParser()
    verb.add_arguments(parser)
    args = parser.parse_args(['ch5-refuel', '--sensitivity-runs', '3'])
    with pytest.raises(SystemExit, match='only for'):
        verb.main(args)
    assert {'ch6-uniform', 'ch6-gaussian'} <= set(verb.NAMES)


# ---- per-run checks ------------------------------------------------------------------------


def _good():
    error = np.array([9000.0, 8000.0, 8000.0, 10.0, 0.0])
    phi_min = np.array([1.0, 0.2, 0.1, 0.0, 0.0])
    u = np.array([[0.1, 0.5], [0.5, 0.0], [0.2, 0.3], [0.0, 0.0]])
    return error, phi_min, u


def test_invariants_hold_on_good_records():
    inv = ch6.invariants(*_good())
    assert inv['held'] == {
        'error_non_increasing': True,
        'phi_non_negative': True,
        'u_bounded': True,
    }
    assert inv['error_rise_max'] == 0.0 and inv['u_norm_max'] == 0.5


@pytest.mark.parametrize(
    'which, index, value, broken',
    [
        ('error', 2, 8000.5, 'error_non_increasing'),
        ('phi', 3, -1e-300, 'phi_non_negative'),
        ('u', (1, 1), 0.5 + 1e-9, 'u_bounded'),
        ('u', (0, 0), np.nan, 'u_bounded'),
        ('error', 1, np.nan, 'error_non_increasing'),
    ],
)
def test_invariants_flag_each_broken_record(which, index, value, broken):
    error, phi_min, u = _good()
    {'error': error, 'phi': phi_min, 'u': u}[which][index] = value
    held = ch6.invariants(error, phi_min, u)['held']
    assert not held[broken]
    if not np.isnan(value):  # a NaN anywhere spoils every check; otherwise only the broken one
        assert [k for k, v in held.items() if not v] == [broken]


def test_invariants_allow_rounding_on_the_bound_only():
    error, phi_min, u = _good()
    u[0, 1] = 0.5 + 1e-13
    assert ch6.invariants(error, phi_min, u)['held']['u_bounded']


def test_saturation_counts_the_bursts_switches_start():
    # one agent, 12 steps: NOMINAL, PERTURB from step 2, a redraw at step 9, NOMINAL from 6
    modes = np.array([0, 0, 1, 1, 1, 1, 0, 0, 0, 2, 2, 0])[:, None]
    u = np.array([0.1, 0.5, 0.5, 0.5, 0.3, 0.5, 0.5, 0.5, 0.1, 0.5, 0.5, 0.5])[:, None]
    near = np.zeros_like(u, dtype=bool)
    near[5] = True
    stalled = np.zeros_like(near)
    sat = u >= 0.5
    s = ch6.saturation(u, sat, modes, stalled, near)
    # bursts: 2-3 (to PERTURB), 6-7 (back), 9-10 (to CONFLICT), 11 (back); left: 1 (other),
    # 5 (PERTURB, at the bound but not in the burst its switch began: near a teammate)
    assert (s['commands'], s['saturated'], s['at_max']) == (12, 9, 9)
    assert (s['switches_to_perturb'], s['switches_to_nominal']) == (2, 2)
    assert (s['after_switch_to_perturb'], s['after_switch_to_nominal']) == (4, 3)
    assert (s['near_teammate'], s['other']) == (1, 1)
    assert s['fraction'] == 9 / 12 and s['outside_switch_fraction'] == 2 / 12


def test_saturation_a_redraw_starts_a_burst():
    modes = np.array([1, 1, 1, 1])[:, None]
    u = np.array([0.2, 0.5, 0.5, 0.1])[:, None]
    stalled = np.array([False, True, False, False])[:, None]
    none = np.zeros_like(stalled)
    s = ch6.saturation(u, u >= 0.5, modes, stalled, none)
    # step 0 is a switch into PERTURB (from the initial NOMINAL) but not at the bound
    assert s['switches_to_perturb'] == 2 and s['after_switch_to_perturb'] == 2
    assert s['outside_switch_fraction'] == 0.0
    without = ch6.saturation(u, u >= 0.5, modes, none, none)
    assert without['after_switch_to_perturb'] == 0 and without['other'] == 2


# ---- acceptance ----------------------------------------------------------------------------

T = np.round(np.arange(0, 401) * 0.1, 10)  # 40 s of scans


def _variant(n, *, e=None, zero=50, sat=0.03, outside=0.01, close=0, outside_runs=50, t1=100.0,
             held=50, runs=50):  # fmt: skip
    if e is None:
        e = np.maximum(0.0, 9000.0 * (1 - T / (30.0 if n == 5 else 38.0)))
    return {
        'runs': runs,
        'reached_zero': zero,
        'curves': {'time_s': T.tolist(), 'error_mean': list(e)},
        'saturation': {'fraction': sat, 'outside_switch_fraction': outside},
        'distance': {
            'all': {'runs_at_or_below_2ro': close},
            'starts_outside_band': {'runs': outside_runs, 'runs_at_or_below_2ro': close},
        },
        'time_to': {'0.01': {'median_s': t1}},
        'invariants': {
            'runs_held': {
                k: held for k in ('error_non_increasing', 'phi_non_negative', 'u_bounded')
            }  # fmt: skip
        },
    }


def _uniform(**changes):
    """Hand-made summaries of ch6-uniform; ``changes``: label -> _variant keywords."""
    exp = ch6.UNIFORM
    out = {}
    for group in exp.groups:
        for n in exp.teams:
            label = ch6.label_of(group, n)
            kw = {'t1': 100.0 if n == 3 else 70.0}
            kw.update(changes.get(label, {}))
            out[label] = _variant(n, **kw)
    return out


def _failing(checks):
    return [(c['variant'], c['check']) for c in checks if not c['met']]


def test_acceptance_met_on_good_numbers():
    checks = ch6.acceptance(ch6.UNIFORM, _uniform())
    assert all(c['met'] for c in checks), _failing(checks)
    kinds = [c['check'] for c in checks]
    # the full law's bars, and again for the braking governor (beyond the thesis)
    assert sum('below 3 agents' in k for k in kinds) == 2
    assert sum('E reaches 0' in k for k in kinds) == 4
    assert sum(k.startswith('saturated steps') for k in kinds) == 4
    assert sum(k.startswith('diagnostic') for k in kinds) == 4
    assert sum(k.startswith('no run with min distance') for k in kinds) == 4
    assert sum('point mass' in k for k in kinds) == 2
    assert sum(k.startswith('invariant') for k in kinds) == 3
    faster = next(c for c in checks if 'below 3 agents' in c['check'])
    # the 3-agent line reaches 0 at 38 s: checked from 10.1 s to 37.9 s
    assert faster['value']['checked_until_s'] == pytest.approx(37.9)
    assert faster['value']['times_checked'] == 379 - 101 + 1


F3, F5 = 'full law, 3 agents', 'full law, 5 agents'
PM3 = 'point mass (k_u = 0), 3 agents'


def test_the_governor_groups_collision_bar_counts_every_run_even_from_inside_the_band():
    exp = ch6.GAUSSIAN
    summary = {}
    for group in exp.groups:
        for n in exp.teams:
            kw = {'t1': 100.0 if n == 3 else 70.0}
            if group in exp.governed:  # a collision in a run that started inside the band
                kw.update(close=1, outside_runs=0)
            summary[ch6.label_of(group, n)] = _variant(n, **kw)
    failing = _failing(ch6.acceptance(exp, summary))
    distance = [(v, c) for v, c in failing if c.startswith('no run with min distance')]
    assert sorted(distance) == sorted(
        (ch6.label_of(g, n), 'no run with min distance <= 2 r_o (every run)')
        for g in exp.governed
        for n in exp.teams
    )
    # the thesis law's bar looks at the runs whose starts are outside the band only
    checks = ch6.acceptance(exp, summary)
    full = [c['check'] for c in checks if c['variant'] == F3 and 'min distance' in c['check']]
    assert full == ['no run with min distance <= 2 r_o (runs whose starts are >= 2 r_gamma apart)']


def _slower_after(t0):
    e3 = np.maximum(0.0, 9000.0 * (1 - T / 38.0))
    return np.where(T >= t0, e3 + 1.0, np.maximum(0.0, 9000.0 * (1 - T / 30.0)))


@pytest.mark.parametrize(
    'changes, failing',
    [
        ({F5: {'e': _slower_after(12.0)}}, [('full law', 'mean E(t), 5 agents below 3 agents')]),
        ({F5: {'zero': 44}}, [(F5, 'E reaches 0 within the cap in >= 90% of runs')]),
        ({F3: {'sat': 0.051}}, [(F3, 'saturated steps <= 5% ')]),
        ({F3: {'outside': 0.06}}, [(F3, 'diagnostic, not the bar')]),
        ({F5: {'close': 1}}, [(F5, 'no run with min distance <= 2 r_o ')]),
        ({PM3: {'t1': 126.0}}, [('3 agents', 'point mass ')]),
        ({PM3: {'t1': 74.0}}, [('3 agents', 'point mass ')]),
        ({PM3: {'t1': None}}, [('3 agents', 'point mass ')]),
        ({PM3: {'held': 49}}, [('all variants', 'invariant in every run')] * 3),
    ],
    ids=[
        'slower',
        'zero',
        'saturated',
        'diagnostic',
        'distance',
        'ablation-slow',
        'ablation-fast',
        'ablation-never',
        'invariants',
    ],  # fmt: skip
)
def test_acceptance_names_the_bar_that_fails(changes, failing):
    got = _failing(ch6.acceptance(ch6.UNIFORM, _uniform(**changes)))
    assert len(got) == len(failing), got
    for (variant, check), (want_variant, prefix) in zip(got, failing):
        assert variant == want_variant and check.startswith(prefix), (variant, check)


@pytest.mark.parametrize(
    'changes',
    [
        {F5: {'e': _slower_after(-1.0) * (T <= 10.0) + _slower_after(99) * (T > 10.0)}},
        {F5: {'zero': 45}},  # exactly 90 %
        {F3: {'sat': 0.05}},  # exactly 5 %
        {PM3: {'t1': 124.0}},
        {PM3: {'t1': 76.0}},
    ],
    ids=['slower-before-10s', 'zero-90', 'saturated-5', 'ablation-24', 'ablation-minus-24'],
)
def test_acceptance_bars_hold_at_their_edges(changes):
    checks = ch6.acceptance(ch6.UNIFORM, _uniform(**changes))
    assert all(c['met'] for c in checks), _failing(checks)


def test_acceptance_counts_the_extra_runs_in_the_invariants_only():
    broken = _variant(3, held=9, runs=10, zero=0, sat=0.9)  # a mass-scale row: slow, saturated
    checks = ch6.acceptance(ch6.UNIFORM, _uniform(), [broken])
    assert [c['check'] for c in checks if not c['met']] == [
        'invariant in every run: E non-increasing',
        'invariant in every run: phi >= 0',
        'invariant in every run: |u| <= u_max + 1e-12',
    ]
    assert checks[-1]['value'] == '409 of 410 runs'  # 4 groups x 2 teams x 50, and the 10


def test_acceptance_gaussian_checks_distance_only_where_starts_are_outside_the_band():
    exp = ch6.GAUSSIAN
    summary = {}
    for group in exp.groups:
        for n in exp.teams:
            # corner starts: every run inside the band, where the thesis law may collide (the
            # governor's groups may not, from any start)
            corner = group not in (exp.spaced, ch6.BRAKE_SPACED)
            kw = {'close': 3 if corner else 0, 'outside_runs': 0 if corner else 50}
            if group in exp.governed:
                kw['close'] = 0
            kw['t1'] = 100.0 if n == 3 else 70.0
            summary[ch6.label_of(group, n)] = _variant(n, **kw)
    checks = ch6.acceptance(exp, summary)
    dist = [c for c in checks if 'min distance' in c['check']]
    assert [(c['variant'], c['met']) for c in dist] == [
        ('full law, 3 agents', None),
        ('full law, 5 agents', None),
        (f'{ch6.SPACED}, 3 agents', True),
        (f'{ch6.SPACED}, 5 agents', True),
        (f'{ch6.BRAKE}, 3 agents', True),
        (f'{ch6.BRAKE}, 5 agents', True),
        (f'{ch6.BRAKE_SPACED}, 3 agents', True),
        (f'{ch6.BRAKE_SPACED}, 5 agents', True),
    ]
    assert all(c['met'] is not False for c in checks), _failing(checks)
    spaced5 = summary[f'{ch6.SPACED}, 5 agents']['distance']['starts_outside_band']
    spaced5['runs_at_or_below_2ro'] = 1
    checks = ch6.acceptance(exp, summary)
    assert [c['variant'] for c in checks if c['met'] is False] == [f'{ch6.SPACED}, 5 agents']


def test_the_wheeled_group_runs_coopsearch_runs_engine_which_agrees_with_the_experiments():
    # ch6-uniform's wheeled group: every agent a unicycle through its DFL compensator, run by
    # coopsearch run's engine; read back, a team of double integrators gives the experiment
    # engine's run to the bit, so the two engines' numbers compare
    from coopsearch_agent.core.mission.schema import parse_mission
    from coopsearch_tools.vorsearch_runner import run_vorsearch

    exp = ch6.UNIFORM
    raw = ch6.raw_mission(exp, ch6.WHEELED, 3, 4, CAP_S)
    assert raw['vorsearch']['kinds'] == ['unicycle'] * 3
    assert ch6.raw_mission(exp, ch6.WHEELED, 5, 4, CAP_S)['vorsearch']['kinds'] == ['unicycle'] * 5
    m = parse_mission(ch6.raw_mission(exp, ch6.FULL, 3, 4, CAP_S))
    ours = ch6.run_of_result(run_vorsearch(m))
    theirs = simulate_config(m.vorsearch, 3, m.seed)
    for field in ('t_s', 'error', 'min_distance', 'collisions', 'phi_min', 'u_norm', 'v_norm',
                  'modes', 'saturated', 'stalled', 'governed', 'infeasible', 'clamps',
                  'positions', 'start_positions', 'centres'):  # fmt: skip
        a, b = getattr(ours, field), getattr(theirs, field)
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), field
    assert (ours.e0, ours.scenario, ours.starts) == (theirs.e0, theirs.scenario, theirs.starts)
    wheeled = ch6.run_one(('ch6-uniform', ch6.WHEELED, 3, 4, False, CAP_S))
    plain = ch6.run_one(('ch6-uniform', ch6.FULL, 3, 4, False, CAP_S))
    assert wheeled['start_positions'] == plain['start_positions']  # the same seed's starts
    assert wheeled['error'].tobytes() != plain['error'].tobytes()  # other plants, other runs
    assert all(wheeled['invariants']['held'].values())
