"""Cores import numpy and scipy only: checked statically and by importing them without ROS."""

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
CORE_FILES = sorted(ROOT.glob('src/*/*/core/*.py'))
ALLOWED = {
    'numpy',
    'scipy',
    'coopsearch_agent',
    'coopsearch_sim',
    'coopsearch_tools',
    # the standard library
    *sys.stdlib_module_names,
}


def test_there_are_cores():
    assert {p.parts[-4] for p in CORE_FILES} >= {'coopsearch_agent', 'coopsearch_sim'}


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
            assert top in ALLOWED, f'{path.name} imports {name}'
            if top.startswith('coopsearch_'):
                assert '.core' in name, f'{path.name} imports {name}, which is not a core module'


def test_cores_import_without_ros_on_the_path():
    src = [
        str(ROOT / 'src' / p) for p in ('coopsearch_agent', 'coopsearch_sim', 'coopsearch_tools')
    ]
    mods = sorted(
        {
            '.'.join(p.relative_to(ROOT / 'src' / p.parts[-4]).with_suffix('').parts)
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
