"""Every thesis experiment runs end to end with a few runs (full runs: docs/results.md)."""

import csv
import json

import numpy as np
import pytest
import yaml

from coopsearch_agent.core.mission.schema import MissionError, parse_mission, to_dict
from coopsearch_tools.experiments import registry, spec
from coopsearch_tools.experiments import run as R


@pytest.mark.parametrize('name', sorted(registry.EXPERIMENTS))
def test_experiment_runs_and_writes_its_outputs(name, tmp_path):
    out = tmp_path / name
    n_runs = 1 if name == 'ch3-table31' else 2
    result = R.run_experiment(
        name, runs=n_runs, jobs=2 if name == 'ch3-delay' else 1, out=out, seed=3
    )
    exp = registry.EXPERIMENTS[name]
    saved = json.loads((out / 'results.json').read_text())
    assert saved == json.loads(json.dumps(result))
    assert saved['summary'].keys() == exp.variants.keys()
    assert saved['baselines'] == dict(exp.baselines)
    for label, s in saved['summary'].items():  # a group's baseline is not compared with itself
        assert ('paired_vs' in s) == (label != exp.baseline_of(label)), label
    assert (out / f'{R.slug(name)}.png').stat().st_size > 1000
    assert len(list((out / 'runs').glob('*.csv'))) == n_runs * len(exp.variants)
    steps = spec.base_mission(exp)['steps']
    for label, s in saved['summary'].items():
        band = s['uncertainty' if exp.metric == 'uncertainty' else 'found_true']
        assert len(band['mean']) == steps + 1
        assert s['seeds'] == list(range(3, 3 + n_runs))
        if n_runs == 1:  # one run: no interval, written as null
            assert set(band['ci95_low']) == set(band['ci95_high']) == {None}
        else:
            low, high = np.asarray(band['ci95_low']), np.asarray(band['ci95_high'])
            assert np.all(low <= band['mean']) and np.all(np.asarray(band['mean']) <= high)
        if label != exp.baseline_of(label):
            assert s['paired_vs']['baseline'] == exp.baseline_of(label)
            assert s['paired_vs']['interval'] == ('t' if n_runs > 1 else 'none')
    assert saved['command'] == (
        f'coopsearch experiment {name} --runs {n_runs} --jobs {saved["jobs"]} --seed 3 --out {out}'
    )


def test_run_csv_holds_every_step_of_the_run(tmp_path):
    row = {
        'found_true': [0, 1, 1],
        'found_false': [0, 0, 1],
        'coverage': [4, 9, 12],
        'targets_seen': [0, 1, 2],
        'uncertainty': [1.5, 0.25, 0.1 + 0.2],
    }
    path = tmp_path / 'run.csv'
    R.write_run_csv(path, row)
    assert path.read_text() == (
        'step,found_true,found_false,cells_covered,targets_seen,team_uncertainty\n'
        '0,0,0,4,0,1.5\n1,1,0,9,1,0.25\n2,1,1,12,2,0.30000000000000004\n'
    )
    with path.open(newline='') as f:
        back = list(csv.DictReader(f))
    assert [float(r['team_uncertainty']) for r in back] == row['uncertainty']
    R.write_run_csv(path, {**row, 'uncertainty': []})
    assert (
        path.read_text().splitlines()[0]
        == 'step,found_true,found_false,cells_covered,targets_seen'
    )


def test_uncertainty_objective_reduces_the_team_map_and_still_declares_targets():
    """Under the uncertainty objective the team's map falls at every step (every look
    multiplies the cells it reads by mu < 1), and the targets' maps are still updated and
    declared when they pass the threshold: seed 21 of the cooperative variant finds one target
    (seeds 21, 25, 44, 45, 49, 50 and 59 of 0-74 do, by the tree of commit 9488522), seed 0
    none."""
    exp = 'ch3-geometric-uncertainty'
    declared = R.run_one((exp, 'cooperative (geometric)', 21))
    u = np.asarray(declared['uncertainty'])
    assert len(u) == declared['steps'] + 1 and np.all(np.diff(u) < 0)
    assert (declared['found_true'][-1], declared['found_false'][-1]) == (1, 0)
    assert R.run_one((exp, 'cooperative (geometric)', 0))['found_true'][-1] == 0


def test_uncertainty_objective_reaches_the_planner():
    """The same seed and variant with the targets objective goes elsewhere: the uncertainty
    experiment is not the geometric one under another name."""
    by_uncertainty = R.run_one(('ch3-geometric-uncertainty', 'cooperative (geometric)', 0))
    by_targets = R.run_one(('ch3-geometric', 'cooperative (geometric)', 0))
    assert by_uncertainty['coverage'] != by_targets['coverage']


def test_variants_share_regions_and_truth_for_a_seed():
    from coopsearch_sim.core.world import MissionSim

    exp = registry.EXPERIMENTS['ch3-probabilistic']
    sims = [MissionSim(spec.mission_for(exp, label, 5)) for label in exp.variants]
    assert len(sims) >= 2
    for other in sims[1:]:
        assert other.mission.targets.regions == sims[0].mission.targets.regions
        assert np.array_equal(other.truth, sims[0].truth)


@pytest.mark.parametrize('name', sorted(registry.EXPERIMENTS))
def test_base_mission_is_its_file_and_variants_change_only_what_they_name(name, root):
    exp = registry.EXPERIMENTS[name]
    raw = yaml.safe_load((root / 'missions' / exp.mission_file).read_text())
    assert spec.base_mission(exp) == spec.merge(raw, exp.setting)
    base = to_dict(parse_mission(spec.base_mission(exp)))
    for label, over in exp.variants.items():
        got = to_dict(spec.mission_for(exp, label, 0))
        for section, keys in over.items():
            for key, value in keys.items():
                assert got[section][key] == value, (label, section, key)
        changed = {
            (s, k) for s, v in got.items() if isinstance(v, dict) for k in v if v[k] != base[s][k]
        }
        assert changed <= {(s, k) for s, keys in over.items() for k in keys}, label


def test_merge_is_one_level_deep_and_leaves_its_inputs_alone():
    base = {'steps': 30, 'planner': {'T': 5, 'K': 0.25}, 'agents': {'start': [[0.5, 0.5, 2]]}}
    over = {'steps': 300, 'planner': {'T': 3}}
    merged = spec.merge(base, over)
    assert merged == {
        'steps': 300,
        'planner': {'T': 3, 'K': 0.25},
        'agents': {'start': [[0.5, 0.5, 2]]},
    }
    merged['agents']['start'][0][0] = 9.0
    assert base['agents']['start'][0][0] == 0.5 and over == {'steps': 300, 'planner': {'T': 3}}


@pytest.mark.parametrize(
    'call,error,match',
    [
        pytest.param(lambda: registry.get('ch9'), ValueError, "name: must be one of", id='name'),
        pytest.param(
            lambda: spec.variant_mission(registry.get('ch3-geometric'), 'nope'),
            ValueError,
            'label: must be one of',
            id='label',
        ),
        pytest.param(
            lambda: spec.read_mission_file('no_such_mission.yaml'),
            MissionError,
            'cannot read mission file',
            id='file',
        ),
        pytest.param(
            lambda: R.run_experiment('ch3-geometric', 0, 1, '/nonexistent'),
            ValueError,
            'runs: must be >= 1',
            id='runs',
        ),
    ],
)
def test_bad_names_are_refused(call, error, match):
    with pytest.raises(error, match=match):
        call()


@pytest.mark.parametrize(
    'changes,match',
    [
        pytest.param({'metric': 'speed'}, 'metric: must be one of', id='metric'),
        pytest.param({'baseline': 'nope'}, 'baseline: must be one of the variants', id='base'),
        pytest.param({'runs': 0}, 'runs: must be >= 1', id='runs'),
        pytest.param(
            {'baselines': {'non-cooperative': 'nope'}},
            "baselines: 'non-cooperative' -> 'nope' must map a variant to a variant",
            id='group-base',
        ),
    ],
)
def test_an_inconsistent_experiment_is_refused(changes, match):
    import dataclasses

    with pytest.raises(ValueError, match=match):
        dataclasses.replace(registry.get('ch3-geometric'), **changes)


# seeds where a true target's cell is read negative before its first positive look
@pytest.mark.parametrize('label,seed', [('non-cooperative', 6), ('fully cooperative', 0)])
def test_first_detections_declarations_and_lags_from_the_readings(label, seed):
    """A Table 3-1 run's first detections, recomputed here from every reading the simulator
    made (a positive outcome at a true target's cell, the first step it happens), its true
    declarations from the simulator's scoreboard, and the lags between them."""
    from coopsearch_tools.runner import run_mission

    exp = registry.EXPERIMENTS['ch3-table31']
    row = R.run_one(('ch3-table31', label, seed))
    readings = []
    run_mission(
        spec.mission_for(exp, label, seed),
        observer=lambda sim, agents: readings.append(
            (sim.step, [sim.readings[i] for i in sim.live_ids()], list(sim.truth))
        ),
    )
    truth = readings[0][2]
    first = [None] * len(truth)
    for step, rs, _ in readings:
        for r in rs:
            for q, o in zip(r.cells.tolist(), np.asarray(r.outcomes).tolist()):
                if o > 0 and q in truth and first[truth.index(q)] is None:
                    first[truth.index(q)] = step
    assert row['first_seen_steps'] == first
    assert [row['targets_seen'][k] for k in range(len(row['targets_seen']))] == [
        sum(f is not None and f <= k for f in first) for k in range(len(row['targets_seen']))
    ]
    assert sum(d is not None for d in row['declared_steps']) == row['found_true'][-1]
    assert row['declaration_lags'] == [
        d - f for f, d in zip(first, row['declared_steps']) if f is not None and d is not None
    ]
    assert any(g > 0 for g in row['declaration_lags'])  # seen first, declared later


def test_the_step_cap_counts_runs_that_never_find_all():
    exp = registry.EXPERIMENTS['ch3-table31']
    cap = spec.base_mission(exp)['steps']
    rows = [
        {**R.run_one(('ch3-table31', 'non-cooperative', 4)), 'variant': 'non-cooperative'},
    ]
    never = {**rows[0], 'seed': 5, 'time_to_find_all': None}
    s = R.summarise(exp, rows + [never])['non-cooperative']
    assert s['time_to_find_all_capped_mean'] == (rows[0]['time_to_find_all'] + cap) / 2
    assert s['time_to_find_all_mean'] == rows[0]['time_to_find_all']
