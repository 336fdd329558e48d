"""Cores import numpy and scipy only (the mission schema also pydantic, the chapter 3
planner's compiled kernel numba): checked statically and by importing them without ROS."""

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
CORE_FILES = sorted(ROOT.glob('src/*/*/core/**/*.py'))
ALLOWED = {
    'numpy',
    'scipy',
    'pydantic',  # the mission schema's models (pure Python, no ROS)
    'coopsearch_agent',
    'coopsearch_sim',
    'coopsearch_tools',
    # the standard library
    *sys.stdlib_module_names,
}
#: Imports allowed in one core file only.
ALLOWED_IN = {'numba': {'tree_kernel.py'}}  # the chapter 3 planner's compiled kernel


def _package(path: pathlib.Path) -> str:
    return path.relative_to(ROOT / 'src').parts[0]


def test_there_are_cores():
    assert {_package(p) for p in CORE_FILES} >= {'coopsearch_agent', 'coopsearch_sim'}
    assert any(p.parent.name != 'core' for p in CORE_FILES)  # the concept sub-packages


@pytest.mark.parametrize('path', CORE_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_core_imports_only_numpy_scipy(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names = [node.module]
        for name in names:
            top = name.split('.')[0]
            assert top in ALLOWED or path.name in ALLOWED_IN.get(top, ()), (
                f'{path.name} imports {name}'
            )
            if top.startswith('coopsearch_'):
                assert '.core' in name, f'{path.name} imports {name}, which is not a core module'


def test_cores_import_without_ros_on_the_path():
    src = [
        str(ROOT / 'src' / p) for p in ('coopsearch_agent', 'coopsearch_sim', 'coopsearch_tools')
    ]
    mods = sorted(
        {
            '.'.join(p.relative_to(ROOT / 'src' / _package(p)).with_suffix('').parts)
            for p in CORE_FILES
        }
    )
    code = (
        'import sys, importlib\n'
        f'for m in {mods!r}: importlib.import_module(m)\n'
        "bad = [m for m in sys.modules if m.startswith(('rclpy', 'rosidl')) or "
        "m.endswith('_msgs')]\n"
        'assert not bad, bad\n'
    )
    # -I: ignore PYTHONPATH (where the ROS overlay lives) and user site
    subprocess.run(
        [sys.executable, '-I', '-c', f'import sys; sys.path[:0] = {src!r}\n' + code], check=True
    )


#: What the simulator may not know: how agents decide (it emulates the world, not the team).
DECISION_MODULES = ('planner', 'cooperation', 'kernel', 'delay', 'agent')


@pytest.mark.parametrize(
    'path',
    [p for p in CORE_FILES if _package(p) == 'coopsearch_sim'],
    ids=lambda p: str(p.relative_to(ROOT)),
)
def test_sim_core_does_not_import_the_agents_decisions(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f'{node.module}.{a.name}' for a in node.names]
            for name in names:
                parts = name.split('.')
                assert not (
                    parts[:3] == ['coopsearch_agent', 'core', 'search']
                    and len(parts) > 3
                    and parts[3] in DECISION_MODULES
                ), f'{path.name} imports {name}'
