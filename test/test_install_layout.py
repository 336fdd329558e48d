"""The install space has the layout `ros2 run` and `ros2 launch` need on a real Jazzy install."""

import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
INSTALL = ROOT / 'install'
EXECUTABLES = [
    ('coopsearch_agent', 'agent_node'),
    ('coopsearch_sim', 'sim_node'),
    ('coopsearch_tools', 'coopsearch'),
    ('coopsearch_tools', 'recorder_node'),
    ('coopsearch_tools', 'replay'),
]
PACKAGES = ['coopsearch_msgs', 'coopsearch_agent', 'coopsearch_sim', 'coopsearch_tools']

pytestmark = pytest.mark.skipif(not INSTALL.is_dir(), reason='workspace not built (make setup)')


@pytest.mark.parametrize('pkg,exe', EXECUTABLES, ids=lambda v: str(v))
def test_executables_are_where_ros2_run_looks(pkg, exe):
    path = INSTALL / pkg / 'lib' / pkg / exe
    assert path.is_file() and os.access(path, os.X_OK)


@pytest.mark.parametrize('pkg', PACKAGES)
def test_ament_index_marker_and_package_xml(pkg):
    assert (INSTALL / pkg / 'share' / 'ament_index' / 'resource_index' / 'packages' / pkg).exists()
    assert (INSTALL / pkg / 'share' / pkg / 'package.xml').exists()


@pytest.mark.parametrize(
    'rel',
    [
        'coopsearch_tools/share/coopsearch_tools/launch/mission.launch.py',
        'coopsearch_agent/share/coopsearch_agent/launch/agent.launch.py',
        'coopsearch_agent/share/coopsearch_agent/config/team_params.yaml',
        'coopsearch_tools/share/coopsearch_tools/config/record.yaml',
    ],
)
def test_launch_and_config_files_are_installed(rel):
    path = INSTALL / rel
    assert path.exists()
    if rel.endswith('.py'):
        compile(path.read_text(), str(path), 'exec')  # at least valid Python on this machine


def test_message_package_is_a_rosidl_interface_package():
    share = INSTALL / 'coopsearch_msgs' / 'share'
    assert (
        share / 'ament_index' / 'resource_index' / 'rosidl_interfaces' / 'coopsearch_msgs'
    ).exists()
    msgs = sorted(p.name for p in (share / 'coopsearch_msgs' / 'msg').glob('*.msg'))
    assert {
        'AgentState.msg',
        'SensorReading.msg',
        'TeamShare.msg',
        'BeliefMap.msg',
        'AgentAction.msg',
        'MissionStatus.msg',
    } <= set(msgs)


def test_every_numeric_message_field_is_documented():
    """Each field line of our .msg files carries a comment (unit, frame or meaning)."""
    for path in (ROOT / 'src' / 'coopsearch_msgs' / 'msg').glob('*.msg'):
        for line in path.read_text().splitlines():
            code = line.split('#')[0].strip()
            if code and '=' not in code and not code.startswith('std_msgs/Header'):
                assert '#' in line, f'{path.name}: undocumented field {code!r}'
