"""The coopsearch command's verbs, called in-process through cli.main."""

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
    'argv',
    [
        ['experiment', 'ch3-geometric', '--runs', '0'],
        ['replay', 'x', '--rate', '-1'],
        ['launch', 'no-such-file.yaml'],
        ['kernel', 'no-such.yaml', '--out', 'k.npz'],
    ],
)
def test_bad_arguments_are_rejected_before_anything_runs(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2


def test_figure_2_2_writes_a_png(tmp_path):
    pytest.importorskip('matplotlib')
    from coopsearch_tools.figures import figure_2_2

    out = figure_2_2(tmp_path / 'fig.png')
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and out.stat().st_size > 10_000
