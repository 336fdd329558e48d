"""Chapter 4 experiments: the statistics and acceptance checks on known rows, and a whole
(shrunk) experiment end to end through the same code path as `coopsearch experiment`."""

import json

import numpy as np
import pytest

from coopsearch_tools.experiments import ch4

TIMES = [float(t) for t in range(0, 241, 40)] + [120.0, 160.0, 200.0]


def _row(label, seed, level, found=None):
    """A run whose H(t) = level(t); report times must be in its time axis."""
    times = sorted(set(TIMES))
    cost = [level(t) for t in times]
    return {
        'variant': label,
        'seed': seed,
        'time_s': times,
        'cost': cost,
        'found_true': found or [0] * len(times),
        'found_false': [0] * len(times),
    }


def _rows(scale):
    rows = []
    for seed in range(3):
        for label, s in scale.items():
            rows.append(
                _row(
                    label,
                    seed,
                    lambda t, s=s, k=seed: 10.0 if t == 0 else (s + 0.01 * k) * (2.0 - t / 240.0),
                    found=[0, 0, 1, 1, 2, 2, 3, 3, 3][: len(set(TIMES))],
                )
            )
    return rows


GOOD = {
    'no limit': 1.0,
    '200 m': 1.05,
    '100 m': 1.1,
    'heterogeneous [75, 200] m': 1.15,
    '75 m': 1.18,
}


def test_acceptance_on_rows_that_meet_every_check():
    rows = _rows(GOOD)
    checks = ch4.acceptance(ch4.TABLE41, ch4.summarise(ch4.TABLE41, rows), rows)
    by = {c['check']: c for c in checks}
    assert all(c['met'] for c in checks), [c for c in checks if not c['met']]
    ratio = by['no limit: H(120)/H(240) in [1.1, 1.8] (thesis 1.244)']['value']
    assert ratio == pytest.approx((2.0 - 0.5) / (2.0 - 1.0))
    gap = by['75 m within 20 % of no limit at 240 s (thesis +7.9 %)']['value']
    assert gap == pytest.approx(1.19 / 1.01 - 1.0)


@pytest.mark.parametrize(
    'change, failing',
    [
        pytest.param(
            {'200 m': 0.99},
            'at 120 s: no limit < 200 m < 100 m < heterogeneous < 75 m',
            id='order',
        ),
        pytest.param(
            {'75 m': 1.5}, '75 m within 20 % of no limit at 240 s (thesis +7.9 %)', id='gap'
        ),
    ],
)
def test_acceptance_names_the_check_that_fails(change, failing):
    rows = _rows({**GOOD, **change})
    checks = ch4.acceptance(ch4.TABLE41, ch4.summarise(ch4.TABLE41, rows), rows)
    assert [c['check'] for c in checks if not c['met']] == [failing]


def test_rising_cost_and_no_detection_are_reported_not_hidden():
    rows = [_row(label, s, lambda t: 1.0 + t / 240.0) for s in range(2) for label in GOOD]
    checks = ch4.acceptance(ch4.TABLE41, ch4.summarise(ch4.TABLE41, rows), rows)
    failed = {c['check'] for c in checks if not c['met']}
    assert (
        'no limit: seed-average H non-increasing over '
        "['0', '120', '160', '200', '240'] s" in failed
    )
    spearman = next(c for c in checks if c['check'].startswith('Spearman'))
    assert not spearman['met'] and 'no target was detected' in spearman['value']


def test_interval_of_the_mean_at_a_report_time_is_students_t():
    rows = _rows(GOOD)
    s = ch4.summarise(ch4.TABLE41, rows)['no limit']['cost_at']['240']
    x = np.array([1.0, 1.01, 1.02])
    from scipy import stats

    half = stats.t.ppf(0.975, 2) * x.std(ddof=1) / np.sqrt(3)
    assert s['mean'] == pytest.approx(x.mean())
    assert (s['low'], s['high']) == pytest.approx((x.mean() - half, x.mean() + half))


SMALL = {
    'name': 'ch4-small',
    'steps': 20,
    'grid': {'width': 16, 'height': 16, 'resolution_m': 10.0},
    'targets': {'count': 2, 'region_size': 5},
    'agents': {
        'count': 2,
        'speed': 2.0,
        'phi_deg': 15.0,
        'n_headings': 24,
        'start': [[0.5, 0.5, 3], [1.5, 0.5, 3]],
    },
    'sensor': {'gamma': 0.9, 'epsilon': 0.1, 'footprint': 2},
    'planner': {'kind': 'dp', 'T': 2, 'cooperation': 'geometric'},
    'record': {'belief_every': 1},
    'coverage': {
        'service_count': 3,
        'sigma_m': 30.0,
        'search_start_s': 2.0,
        'decision_period_s': 1.0,
        'duration_s': 4.0,
        'metrics_period_s': 1.0,
    },
}


def test_a_shrunk_experiment_runs_end_to_end(tmp_path, monkeypatch):
    exp = ch4.CoverageExperiment(
        name='ch4-test',
        title='shrunk',
        mission_file='small.yaml',
        variants={'no limit': {}, '25 m': {'coverage': {'range_m': 25.0}}},
        runs=2,
        report_times_s=(0.0, 2.0, 4.0),
        snapshot_times_s=(2.0, 4.0),
        thesis='-',
    )
    monkeypatch.setattr(ch4, 'EXPERIMENTS', (exp,))
    monkeypatch.setattr(ch4, 'read_mission_file', lambda name: dict(SMALL))
    result = ch4.run_coverage_experiment('ch4-test', 2, 1, tmp_path, seed=5)
    saved = json.loads((tmp_path / 'results.json').read_text())
    assert saved['summary'].keys() == {'no limit', '25 m'}
    assert [r['seed'] for r in saved['runs']] == [5, 6, 5, 6]
    # the rows are paired: equal bases and targets, so equal H(0) for the same seed
    h0 = {(r['variant'], r['seed']): r['cost'][0] for r in saved['runs']}
    assert h0[('no limit', 5)] == h0[('25 m', 5)] and h0[('no limit', 6)] == h0[('25 m', 6)]
    for name in ('ch4_test.png', 'ch4_test_snapshot.png', 'table.md'):
        assert (tmp_path / name).stat().st_size > 500
    assert len(list((tmp_path / 'runs').glob('*.csv'))) == 4
    assert result['acceptance'][0]['met']
