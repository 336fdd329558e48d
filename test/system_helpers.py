"""System tests: real processes, started the way `coopsearch launch` starts them."""

import os
import pathlib
import shutil
import subprocess

import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]


def coopsearch_cmd():
    exe = shutil.which('coopsearch')
    if exe is None:
        pytest.skip('the coopsearch command is not on PATH (run through `make test`)')
    return exe


def run_cli(args, domain, timeout=240, **kw):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.run(
        [coopsearch_cmd(), *args], env=env, capture_output=True, text=True, timeout=timeout, **kw
    )


def write_mission(path: pathlib.Path, **overrides) -> pathlib.Path:
    raw = {
        'name': 'system-test',
        'seed': 21,
        'steps': 25,
        'grid': {'width': 24, 'height': 24},
        'targets': {'count': 2, 'region_size': 8},
        'agents': {'count': 3, 'speed': 2.0},
        'sensor': {'gamma': 0.9, 'epsilon': 0.05, 'footprint': 2},
        'record': {'belief_every': 5},
    }
    for key, value in overrides.items():
        raw[key] = {**raw.get(key, {}), **value} if isinstance(value, dict) else value
    path.write_text(yaml.safe_dump(raw))
    return path


def our_processes(marker: str) -> list:
    """PIDs of processes whose command line mentions ``marker`` (e.g. a run's folder)."""
    out = subprocess.run(['pgrep', '-f', marker], capture_output=True, text=True).stdout.split()
    return [int(p) for p in out if int(p) != os.getpid()]
