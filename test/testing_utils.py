"""Helpers shared by the tests (importable because test/ is on sys.path)."""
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
