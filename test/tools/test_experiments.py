"""Every thesis experiment runs end to end with a few runs (full runs: docs/results.md)."""

import json

import numpy as np
import pytest
import yaml

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_tools import experiments as E


@pytest.mark.parametrize('name', sorted(E.EXPERIMENTS))
def test_experiment_runs_and_writes_its_outputs(name, tmp_path, root):
    out = tmp_path / name
    result = E.run_experiment(
        name,
        runs=1 if name == 'ch3-table31' else 2,
        jobs=2 if name == 'ch3-delay' else 1,
        out=out,
        seed=3,
    )
    exp = E.EXPERIMENTS[name]
    saved = json.loads((out / 'results.json').read_text())
    assert saved['summary'].keys() == exp.variants.keys() == result['summary'].keys()
    assert (out / f'{E._slug(name)}.png').stat().st_size > 1000
    n_runs = 1 if name == 'ch3-table31' else 2
    assert len(list((out / 'runs').glob('*.csv'))) == n_runs * len(exp.variants)
    for s in saved['summary'].values():
        band = s['uncertainty' if exp.metric == 'uncertainty' else 'found_true']
        assert len(band['mean']) == exp.base['steps'] + 1
        assert np.all(np.asarray(band['ci95_low']) <= np.asarray(band['ci95_high']) + 1e-12)
        assert s['seeds'] == list(range(3, 3 + n_runs))
    assert saved['command'].startswith(f'coopsearch experiment {name}')


def test_uncertainty_objective_reduces_the_team_map():
    row = E._run_one(('ch3-geometric-uncertainty', 'cooperative (geometric)', 0))
    u = np.asarray(row['uncertainty'])
    assert np.all(np.diff(u) <= 0) and u[-1] < u[0]
    assert row['found_true'][-1] == 0  # this objective declares nothing


def test_variants_share_regions_and_truth_for_a_seed():
    from coopsearch_sim.core.world import MissionSim

    exp = E.EXPERIMENTS['ch3-probabilistic']
    sims = [MissionSim(E.mission_for(exp, label, 5)) for label in exp.variants]
    assert len(sims) >= 2
    for other in sims[1:]:
        assert other.mission.targets.regions == sims[0].mission.targets.regions
        assert np.array_equal(other.truth, sims[0].truth)


@pytest.mark.parametrize(
    'exp_name,path',
    [
        ('ch3-geometric', 'missions/ch3_geometric.yaml'),
        ('ch3-probabilistic', 'missions/ch3_probabilistic.yaml'),
    ],
)
def test_mission_files_are_the_experiments_settings(exp_name, path, root):
    from_file = parse_mission(yaml.safe_load((root / path).read_text()))
    assert from_file == parse_mission(E.EXPERIMENTS[exp_name].base)
