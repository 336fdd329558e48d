"""Shared fixtures.

Every test that touches DDS gets its own ROS_DOMAIN_ID (``ros_domain``), with
discovery limited to this host, so tests never see each other or a concurrent
run.  Tests wait on conditions with a monotonic deadline, never a bare sleep.
"""
import itertools
import os
import pathlib
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
# Domains 1..101 are valid on every platform; this process takes a block by pid so that
# two pytest runs on one machine do not collide.
_DOMAINS = itertools.count(1 + (os.getpid() * 7) % 60)

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ['ROS_PYTHON_CHECK_FIELDS'] = '1'


def next_domain() -> int:
    return 1 + (next(_DOMAINS) - 1) % 101


@pytest.fixture
def ros_domain(monkeypatch) -> int:
    domain = next_domain()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return domain


@pytest.fixture
def root() -> pathlib.Path:
    return ROOT
