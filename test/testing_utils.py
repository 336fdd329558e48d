"""Helpers shared by the tests (importable because test/ is on sys.path)."""

import itertools
import os
import time

import pytest


def wait_for(predicate, timeout_s: float, step=None, what: str = 'condition'):
    """Call ``step()`` until ``predicate()`` holds or the deadline passes (then fail)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f'timed out after {timeout_s} s waiting for {what}')
        if step is not None:
            step()
        else:
            time.sleep(0.02)


# Domains 1..101 are valid everywhere; a pytest process starts at an offset taken from its pid so
# that two runs on one machine are unlikely to collide, and every test takes the next one.
_DOMAINS = itertools.count((os.getpid() * 7) % 101)


def next_domain() -> int:
    return 1 + next(_DOMAINS) % 101
