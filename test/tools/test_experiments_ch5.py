"""Chapter 5 experiments: shrunk runs end to end through the code path of `coopsearch
experiment ch5-*`, the pairing of the variants, the per-run invariants (each shown to fail on
records that break it), the acceptance checks on hand-made numbers, and `coopsearch figure
ch5-cases`."""

import dataclasses
import json

import numpy as np
import pytest

from coopsearch_agent.core.hex.grid import HexGrid
from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_sim.core.hex_structures import hex_truth_layout
from coopsearch_tools import cli
from coopsearch_tools.experiments import ch5
from coopsearch_tools.experiments.spec import merge, read_mission_file
from coopsearch_tools.hex_runner import run_hex

SMALL_GRID = (12, 10)
SMALL_STEPS = 35  # snapshots at t = 0 and 30


# ---- whole experiments ---------------------------------------------------------------------


@pytest.fixture(scope='module')
def refuel_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('ch5_refuel')
    result = ch5.run_hex_experiment(
        'ch5-refuel', 2, 1, out, seed=3, grid=SMALL_GRID, steps=SMALL_STEPS,
        structures=('open', 'scattered'),
    )  # fmt: skip
    return out, result


def test_a_shrunk_refuel_experiment_writes_its_files(refuel_run):
    out, result = refuel_run
    saved = json.loads((out / 'results.json').read_text())
    assert saved['summary'].keys() == {'open', 'scattered', 'pooled'}
    assert set(saved['summary']['pooled']) == set(ch5.REFUEL.variants)
    assert saved['summary']['pooled'][ch5.REFUEL_LABEL]['runs'] == 4
    for name in ('ch5_refuel.png', 'ch5_refuel_snapshots.png', 'table.md'):
        assert (out / name).stat().st_size > 1000, name
    csvs = sorted((out / 'runs').glob('*.csv'))
    assert len(csvs) == 2 * 2 * 2  # structures x variants x runs
    # a run's CSV is its steps.csv: one row per record, the final found count as in the JSON
    run = saved['runs'][0]
    name = f'{run["structure"]}_refuelling_fuel_150_seed{run["seed"]}.csv'
    lines = (out / 'runs' / name).read_text().splitlines()
    head = lines[0].split(',')
    assert len(lines) == SMALL_STEPS + 2
    assert int(lines[-1].split(',')[head.index('found_true')]) == run['found_true_final']
    # the pooled curve is the mean of the four runs at every step
    band = saved['summary']['pooled'][ch5.REFUEL_LABEL]['uncertainty']
    finals = [r['uncertainty_final'] for r in saved['runs'] if r['variant'] == ch5.REFUEL_LABEL]
    assert len(band['mean']) == SMALL_STEPS + 1
    assert band['mean'][-1] == pytest.approx(np.mean(finals), rel=1e-12)
    assert band['low'][-1] < band['mean'][-1] < band['high'][-1]
    table = (out / 'table.md').read_text()
    assert 'Acceptance (spec 2.7)' in table and 'invariant: fuel never negative' in table
    assert {c['group'] for c in result['acceptance']} == {
        'open',
        'scattered',
        'pooled',
        'all runs',
    }


def test_refuel_runs_are_paired_by_seed_and_structure(refuel_run):
    _, result = refuel_run
    runs = result['runs']
    assert sorted({r['seed'] for r in runs}) == [3, 4]
    by = {(r['structure'], r['seed'], r['variant']): r for r in runs}
    for s in ('open', 'scattered'):
        for seed in (3, 4):
            a, b = (by[(s, seed, v)] for v in ch5.REFUEL.variants)
            assert a['targets'] == b['targets'] and a['obstacles'] == b['obstacles']
        # different seeds draw different targets (the pairing is by seed, not a constant)
        assert by[(s, 3, ch5.REFUEL_LABEL)]['targets'] != by[(s, 4, ch5.REFUEL_LABEL)]['targets']
    # the 'scattered' obstacles are the structure's, fixed across seeds (O5-2)
    assert by[('scattered', 3, ch5.REFUEL_LABEL)]['obstacles'] == by[
        ('scattered', 4, ch5.REFUEL_LABEL)]['obstacles'] != []  # fmt: skip
    assert by[('open', 3, ch5.REFUEL_LABEL)]['obstacles'] == []


def test_the_single_agent_baseline_meets_the_teams_terrain_and_targets():
    """One agent has one base, so its own 'scattered' draw is another layout (the draw skips
    the base cells) and its own target draw differs: both are pinned to the base mission's."""
    kw = dict(grid=SMALL_GRID, steps=5)
    base = parse_mission(ch5.raw_mission(ch5.COMM, 'scattered', None, 7, **kw))
    own = parse_mission(ch5.raw_mission(ch5.COMM, 'scattered', ch5.SINGLE, 7, **kw))
    team = hex_truth_layout(base).blocked
    assert not np.array_equal(hex_truth_layout(own).blocked, team)  # the pin is needed
    single = ch5.mission_for(ch5.COMM, 'scattered', ch5.SINGLE, 7, **kw)
    assert single.agents.count == 1
    assert np.array_equal(hex_truth_layout(single).blocked, team)
    limited = ch5.mission_for(ch5.COMM, 'scattered', ch5.WITH_R, 7, **kw)
    assert single.targets.positions == limited.targets.positions
    assert limited.hex.comm_range == 20.0 and limited.hex.comm_constraint == 'all'


def test_a_shrunk_comm_experiment_is_the_same_on_two_workers(tmp_path):
    kw = dict(grid=SMALL_GRID, steps=20, structures=('rooms',))
    one = ch5.run_hex_experiment('ch5-comm', 2, 1, tmp_path / 'one', seed=0, **kw)
    two = ch5.run_hex_experiment('ch5-comm', 2, 2, tmp_path / 'two', seed=0, **kw)
    strip = [{k: v for k, v in r.items() if k != 'wall_time_s'} for r in one['runs']]
    assert strip == [{k: v for k, v in r.items() if k != 'wall_time_s'} for r in two['runs']]
    assert set(one['summary']['rooms']) == set(ch5.COMM.variants)
    assert one['invariants'][ch5.WITH_R]['range_checked_runs'] == 2
    assert one['invariants'][ch5.NO_LIMIT]['range_checked_runs'] == 0
    assert not (tmp_path / 'one' / 'ch5_comm_snapshots.png').exists()


# ---- invariants ------------------------------------------------------------------------------

FUEL = 20.0


@pytest.fixture(scope='module')
def refuelling_run():
    """A small scattered mission whose agents refuel several times (fuel 20)."""
    raw = merge(
        read_mission_file('ch5_refuel.yaml'),
        {
            'grid': {'width': 10, 'height': 8},
            'steps': 80,
            'seed': 0,
            'targets': {'count': 8, 'region_size': 5},
            'hex': {'fuel': FUEL, 'structure': 'scattered'},
        },
    )
    return run_hex(parse_mission(raw))


def _check(result, records=None, agent_records=None, trails=None, **over):
    kw = dict(
        grid=HexGrid(10, 8),
        bases=result.bases,
        obstacles=result.obstacles,
        fuel=FUEL,
        refuel_steps=5,
        comm_range=0.0,
        constraint='none',
    )
    kw.update(over)
    return ch5.invariants(
        result.records if records is None else records,
        result.agent_records if agent_records is None else agent_records,
        result.trails if trails is None else trails,
        **kw,
    )


def _with_metrics(records, k, **changes):
    out = list(records)
    out[k] = out[k]._replace(metrics=dataclasses.replace(out[k].metrics, **changes))
    return out


def test_a_real_run_holds_every_invariant_and_is_not_vacuous(refuelling_run):
    inv = _check(refuelling_run)
    assert all(inv['held'].values()), inv
    assert inv['refuel_episodes'] >= 3 and inv['refuels_good'] >= 3
    assert (
        inv['refuels_good'] == inv['refuels_world'] == refuelling_run.records[-1].metrics.refuels
    )
    assert len(refuelling_run.obstacles) > 0 and 0.0 <= inv['min_fuel'] < FUEL


def _refuel_episode(result):
    """(agent, last step) of the first REFUEL episode that ends in refuelling."""
    for a in sorted(result.agent_records, key=lambda a: (a.agent, a.step)):
        nxt = [b for b in result.agent_records if b.agent == a.agent and b.step == a.step + 1]
        if a.mode == 1 and nxt and nxt[0].mode == 2:
            return a.agent, a.step
    raise AssertionError('no REFUEL episode in the run')


def _countdown(result):
    """(agent, first record, last record) of the first complete refuel countdown."""
    left = np.array([r.metrics.refuel_left for r in result.records])
    for i in range(left.shape[1]):
        on = np.flatnonzero(left[:, i] > 0)
        if on.size:
            return i, int(on[0]), int(on[0]) + 4
    raise AssertionError('no refuel in the run')


def test_each_broken_invariant_is_reported(refuelling_run):
    r = refuelling_run
    n = len(r.trails)

    def broken(inv):
        return {k for k, v in inv['held'].items() if not v}

    # fuel below zero in one record
    recs = _with_metrics(r.records, 10, min_fuel=-0.5)
    assert broken(_check(r, records=recs)) == {'fuel_non_negative'}
    # a fuel-out counted by the world
    recs = _with_metrics(r.records, len(r.records) - 1, fuel_outs=1)
    assert broken(_check(r, records=recs)) == {'no_fuel_outs'}
    # a REFUEL episode that ends one cell away from the base
    i, k = _refuel_episode(r)
    trails = [list(t) for t in r.trails]
    away = next(c for c in range(80) if c not in r.obstacles and c not in r.bases)
    trails[i][k + 1] = away
    inv = _check(r, trails=trails)
    assert 'refuel_ends_at_base' in broken(inv) and inv['refuel_episodes_away'] == 1
    # an episode still under way at the end: open while the agent can move, else stranded
    last = len(r.records) - 1
    agents = [dataclasses.replace(a, mode=1) if a.agent == 0 and a.step >= last - 3 else a
              for a in r.agent_records]  # fmt: skip
    trails = [list(t) for t in r.trails]
    trails[0][last] = away
    for fuel, key in ((10.0, 'refuel_episodes_open'), (0.5, 'refuel_episodes_stranded')):
        f = list(r.records[last].metrics.fuel)
        f[0] = fuel
        recs = _with_metrics(r.records, last, fuel=f, min_fuel=min(f))
        inv = _check(r, records=recs, agent_records=agents, trails=trails)
        assert inv[key] == 1 and inv['refuel_episodes_away'] == 0
        assert ('refuel_ends_at_base' in broken(inv)) is (fuel < 1.0)
    # a refuel that does not restore the fuel, and one that skips a step of the countdown
    i, a, b = _countdown(r)
    fuel = list(r.records[b + 1].metrics.fuel)
    fuel[i] = FUEL - 1.0
    recs = _with_metrics(r.records, b + 1, fuel=tuple(fuel))
    assert broken(_check(r, records=recs)) == {'refuel_restores_fuel'}
    left = list(r.records[a + 2].metrics.refuel_left)
    left[i] = 2
    recs = _with_metrics(r.records, a + 2, refuel_left=tuple(left))
    assert broken(_check(r, records=recs)) == {'refuel_restores_fuel'}
    # an agent in an obstacle cell
    trails = [list(t) for t in r.trails]
    trails[n - 1][20] = r.obstacles[0]
    assert 'no_obstacle_entered' in broken(_check(r, trails=trails))
    # two agents in one cell
    trails = [list(t) for t in r.trails]
    trails[1][30] = trails[0][30]
    inv = _check(r, trails=trails)
    assert broken(inv) == {'no_shared_cell'} and inv['shared_cells'] == 1
    # the range: only checked where the constraint is 'all'
    recs = _with_metrics(r.records, 40, range_violations=1)
    assert broken(_check(r, records=recs, comm_range=20.0, constraint='all')) == {'range_held'}
    assert broken(_check(r, records=recs, comm_range=20.0, constraint='none')) == set()
    # agents farther apart than R in the trails (R = 1: neighbours are exactly 1 apart)
    inv = _check(r, comm_range=1.0, constraint='all')
    assert 'range_held' in broken(inv) and inv['range_violations_trails'] > 0


def test_separation_counts_steps_beyond_r_against_the_geometry(refuelling_run):
    r = refuelling_run
    g = HexGrid(30, 30)
    far = g.index(29, 29)  # the far corner: distance sqrt(29.5^2 + (29 sqrt(3)/2)^2)
    recs = [
        rec._replace(metrics=dataclasses.replace(rec.metrics, cells=(0, far if k % 2 else 1, 2)))
        for k, rec in enumerate(r.records[:11])
    ]
    sep = ch5.separation(recs, g)
    assert sep['steps_beyond_r'] == 5
    assert sep['max_pair_distance'] == pytest.approx(np.hypot(29.5, 29 * np.sqrt(3) / 2))
    one = [rec._replace(metrics=dataclasses.replace(rec.metrics, cells=(0,))) for rec in recs]
    assert ch5.separation(one, g)['steps_beyond_r'] == 0


def test_found_targets_resolve_a_step_with_two_agents_on_targets(refuelling_run):
    """Two agents stand on targets 20 and 23 at step 1 but one find is declared; the agent on
    20 is there again at step 2 when the second find comes: 23 was found at step 1."""
    base = refuelling_run.records[:4]

    def rec(k, cells, found):
        m = dataclasses.replace(base[k].metrics, cells=cells)
        return base[k]._replace(metrics=m, score=base[k].score._replace(true_first=found))

    recs = [rec(0, (5, 6, 7), 0), rec(1, (20, 23, 4), 0), rec(2, (20, 12, 3), 1),
            rec(3, (21, 12, 3), 2)]  # fmt: skip
    found, exact = ch5.found_targets(recs, [20, 23, 50])
    assert exact and found == [set(), {23}, {20, 23}, {20, 23}]
    # with no second visit the two readings are indistinguishable
    recs[2] = rec(2, (21, 12, 3), 1)
    recs[3] = rec(3, (22, 12, 3), 1)
    found, exact = ch5.found_targets(recs, [20, 23, 50])
    assert not exact and len(found[-1]) == 1


# ---- acceptance ------------------------------------------------------------------------------


def _refuel_checks(a, b):
    return ch5.acceptance(ch5.REFUEL, {'pooled': {ch5.REFUEL_LABEL: a, ch5.NO_REFUEL_LABEL: b}})


@pytest.mark.parametrize(
    'a, b, met',
    [(0.86, 1.0, True), (0.84, 1.0, False), (1.14, 1.0, True), (1.16, 1.0, False),
     (0.0, 0.0, True), (0.1, 0.0, False)],
)  # fmt: skip
def test_refuelling_within_15_percent(a, b, met):
    (c,) = _refuel_checks(a, b)
    assert c['met'] is met and c['group'] == 'pooled'
    if b:
        assert c['value']['relative'] == pytest.approx((a - b) / b)


def _comm(no_limit, with_r, without_r, single):
    f = {ch5.NO_LIMIT: no_limit, ch5.WITH_R: with_r, ch5.WITHOUT_R: without_r,
         ch5.SINGLE: single}  # fmt: skip
    order, single_check = ch5.acceptance(ch5.COMM, {'open': f})
    return order['met'], single_check['met']


def test_the_communication_ordering_and_the_single_agent_gap():
    assert _comm(2.0, 1.5, 1.0, 0.9) == (True, True)
    assert _comm(2.0, 2.0, 2.0, 1.7) == (True, True)  # ties are >=; 2 / 1.7 = +17.6 %
    assert _comm(1.5, 2.0, 1.0, 1.0) == (False, True)  # the constraint beats no limit
    assert _comm(2.0, 0.9, 1.0, 1.0) == (False, True)  # without beats with
    assert _comm(2.0, 1.5, 1.0, 0.7) == (True, False)  # +43 % over one agent
    assert _comm(2.0, 1.5, 1.0, 1.4) == (True, False)  # -29 %


def test_invariant_checks_count_runs_and_name_the_broken_one():
    keys = (
        'fuel_non_negative',
        'no_fuel_outs',
        'refuel_ends_at_base',
        'refuel_restores_fuel',
        'no_obstacle_entered',
        'no_shared_cell',
        'range_held',
    )
    tot = {'all': {'runs': 3, 'runs_held': {**dict.fromkeys(keys, 3), 'no_shared_cell': 2}}}
    checks = ch5.acceptance(ch5.REFUEL, {}, tot)
    assert [c['check'] for c in checks if not c['met']] == [
        'invariant: no two agents share a cell'
    ]
    assert next(c for c in checks if not c['met'])['value'] == '2 of 3 runs'


# ---- the cases figure ------------------------------------------------------------------------


def test_the_cases_figure_is_drawn_and_its_panels_say_what_the_captions_claim(tmp_path, capsys):
    out = tmp_path / 'cases.png'
    assert cli.main(['figure', 'ch5-cases', '--out', str(out)]) == 0
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    printed = capsys.readouterr().out
    assert 'cells per agent' in printed and str(out) in printed
    from coopsearch_tools.hex_figures import CASES_GRID, ch5_cases

    p = {c.key: c for c in ch5_cases()}
    n = CASES_GRID.n_cells
    assert sum(p['a0'].counts) == sum(p['a180'].counts) == n  # no obstacle: all assigned
    assert not np.array_equal(p['a0'].owner, p['a180'].owner)  # Fig 5-2: headings matter
    assert sum(p['b'].counts) < n  # Fig 5-3: cells left unassigned
    keep = p['b'].owner >= 0
    assert np.array_equal(p['b'].owner[keep], p['a0'].owner[keep])  # a subset, same owners
    assert sum(p['c'].counts) == n - int(p['c'].blocked.sum())  # Fig 5-4: obstacles excluded
    assert np.all(p['c'].owner[p['c'].blocked] == -1)
    # Fig 5-6 b: weighting moves uncertainty to agent 1 (in certain territory)
    assert p['d'].uncertainty[0] > p['e'].uncertainty[0]
    assert 'True' in p['e'].note  # w_e = 0 is the partition without zeta


def test_the_grid_option_is_checked_before_anything_runs(capsys):
    from coopsearch_tools.verbs.experiment import grid_size

    assert grid_size('20x20') == (20, 20) and grid_size('30X12') == (30, 12)
    with pytest.raises(SystemExit) as exc:
        cli.main(['experiment', 'ch5-comm', '--grid', '0x3'])
    assert exc.value.code == 2 and 'must be WxH' in capsys.readouterr().err
    with pytest.raises(SystemExit, match='--grid: only for'):
        cli.main(['experiment', 'ch3-geometric', '--grid', '20x20'])
