"""Shared fixtures.

Every test that touches DDS gets its own ROS_DOMAIN_ID (``ros_domain``), with
discovery limited to this host, so tests never see each other or a concurrent
run.  Tests wait on conditions with a monotonic deadline, never a bare sleep.
Hypothesis has a ``ci`` profile (``HYPOTHESIS_PROFILE=ci``, set by CI=true) that draws the
same examples on every run (derandomized: a CI run does not fail on a case no earlier run
drew) and prints the reproduction blob of a failure; the ``dev`` profile, the default,
explores new examples on every run, and a case it finds is kept as an ``@example``.
"""

import os
import pathlib

import pytest
from hypothesis import settings
from testing_utils import next_domain

ROOT = pathlib.Path(__file__).resolve().parents[1]

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ['ROS_PYTHON_CHECK_FIELDS'] = '1'

settings.register_profile('ci', print_blob=True, derandomize=True, deadline=None)
settings.register_profile('dev', print_blob=True, deadline=None)
settings.load_profile(
    os.environ.get('HYPOTHESIS_PROFILE', 'ci' if os.environ.get('CI') else 'dev')
)


@pytest.fixture
def ros_domain(monkeypatch) -> int:
    domain = next_domain()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return domain


@pytest.fixture
def root() -> pathlib.Path:
    return ROOT
