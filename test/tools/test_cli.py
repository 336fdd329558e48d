"""The coopsearch command's verbs, called in-process through cli.main."""

import importlib
import json
import re
import shlex

import numpy as np
import pytest
import yaml

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.search.agent import AgentCore
from coopsearch_tools import cli


def test_validate_prints_the_resolved_mission(root, capsys):
    assert cli.main(['validate', str(root / 'missions' / 'demo.yaml')]) == 0
    resolved = yaml.safe_load(capsys.readouterr().out)
    assert resolved['seed'] == 3 and len(resolved['targets']['regions']) == 3
    assert parse_mission(resolved) == resolve(parse_mission(resolved))


def test_invalid_mission_exits_2_naming_the_key(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('sensor: {epsilon: 0.9}\n')
    assert cli.main(['validate', str(bad)]) == 2
    assert 'sensor.epsilon: must be in [0, 0.5], got 0.9' in capsys.readouterr().err


def test_not_yaml_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('grid: [unclosed\n')
    assert cli.main(['validate', str(bad)]) == 2
    assert 'not valid YAML' in capsys.readouterr().err


def test_kernel_learned_offline_is_used_by_the_agents(root, tmp_path):
    path = tmp_path / 'kernel.npz'
    mission_file = root / 'missions' / 'ch3_probabilistic.yaml'
    assert cli.main(['kernel', str(mission_file), '--out', str(path), '--samples', '300']) == 0
    raw = yaml.safe_load(mission_file.read_text())
    raw['planner']['kernel_file'] = str(path)
    agent = AgentCore(resolve(parse_mission(raw)), 1)
    assert agent.kernel.n_samples == 300
    np.testing.assert_allclose(agent.kernel.eta.sum(axis=(1, 2, 3)), 1.0)


def test_a_kernel_for_other_kinematics_is_refused(root, tmp_path):
    path = tmp_path / 'kernel.npz'
    assert (
        cli.main(
            ['kernel', str(root / 'missions' / 'demo.yaml'), '--out', str(path), '--samples', '50']
        )
        == 0
    )
    raw = yaml.safe_load((root / 'missions' / 'ch3_probabilistic.yaml').read_text())
    raw['planner']['kernel_file'] = str(path)
    with pytest.raises(ValueError, match='kernel'):
        AgentCore(resolve(parse_mission(raw)), 1)


def test_figure_2_2_is_drawn(tmp_path):
    out = tmp_path / 'f.png'
    assert cli.main(['figure', '2-2', '--out', str(out)]) == 0
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


@pytest.mark.parametrize(
    'argv,message',
    [
        (['experiment', 'ch3-geometric', '--runs', '0'], 'must be a positive integer, got 0'),
        (['experiment', 'ch3-geometric', '--seed', '-1'], 'must be an integer in [0, '),
        (['experiment', 'ch9'], "invalid choice: 'ch9'"),
        (['replay', 'x', '--rate', '-1'], 'must be > 0, got -1'),
        (['launch', 'no-such-file.yaml'], 'no-such-file.yaml: no such file'),
        (['launch', 'missions/demo.yaml', '--domain-id', '102'], 'in [0, 101], got 102'),
        (['kernel', 'no-such.yaml', '--out', 'k.npz'], 'no-such.yaml: no such file'),
        (['figure', '2-3'], "invalid choice: '2-3'"),
        (['bench', 'planner', '--max-horizon', '11'], 'horizon must be <= 10, got 11'),
        (['bench', 'belief', '--scenarios', '0'], 'must be an integer in [1, 10], got 0'),
        (['bench', 'mission', '--agents', '0'], 'must be a positive integer, got 0'),
        (['bench'], 'required: bench'),
        ([], 'required: verb'),
    ],
)
def test_bad_arguments_are_rejected_before_anything_runs(argv, message, root, capsys, monkeypatch):
    monkeypatch.chdir(root)
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_every_verb_is_a_module_with_help_arguments_and_main():
    assert list(cli.VERBS) == [
        'launch', 'run', 'replay', 'render', 'viewer', 'mission', 'validate', 'experiment',
        'kernel', 'figure', 'bench', 'deviations',
    ]  # fmt: skip
    for verb, module_name in cli.VERBS.items():
        module = importlib.import_module(module_name)
        assert module_name == f'coopsearch_tools.verbs.{verb}'
        assert module.HELP and callable(module.add_arguments) and callable(module.main), verb


def _readme_commands(root):
    """The command lines of the README's usage block (comments dropped)."""
    text = (root / 'README.md').read_text()
    lines = re.findall(r'^coopsearch (.+?)(?:\s+#.*)?$', text, flags=re.MULTILINE)
    assert len(lines) >= 10
    return [shlex.split(line) for line in lines]


def test_the_readme_command_lines_parse_to_their_verbs(root, monkeypatch):
    monkeypatch.chdir(root)
    parser = cli.build_parser()
    for argv in _readme_commands(root):
        args = parser.parse_args(argv)
        module = importlib.import_module(cli.VERBS[argv[0]])
        assert args.verb == argv[0] and args.func is module.main, argv
    parsed = {tuple(a): parser.parse_args(a) for a in _readme_commands(root)}
    experiment = parsed[('experiment', 'ch3-table31', '--jobs', '2')]
    assert (experiment.name, experiment.jobs, experiment.runs, experiment.seed) == (
        'ch3-table31',
        2,
        None,
        0,
    )
    replay = parsed[('replay', 'runs/demo/bag', '--rate', '4')]
    assert replay.rate == 4.0
    mission = parsed[('bench', 'mission', '--agents', '2', '4', '8')]
    assert mission.agents == [2, 4, 8] and mission.bench_main.__module__.endswith('mission')


def test_figure_2_2_writes_a_png_without_pyplot_state(tmp_path):
    pytest.importorskip('matplotlib')
    import sys

    from coopsearch_tools.figures import figure_2_2

    had_pyplot = 'matplotlib.pyplot' in sys.modules
    out = figure_2_2(tmp_path / 'fig.png')
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and out.stat().st_size > 10_000
    if not had_pyplot:  # the object API only: drawing never imports pyplot
        assert 'matplotlib.pyplot' not in sys.modules


def test_deviations_verb_runs_the_model_deviations_measurement(tmp_path, capsys):
    out = tmp_path / 'dev.json'
    argv = ['deviations', '--cases', 's3', '--trials', '2', '--readings', '1', '--json', str(out)]
    assert cli.main(argv) == 0
    saved = json.loads(out.read_text())
    assert list(saved['cases']) == ['s3'] and saved['config']['trials'] == 2
