"""Dempster's rule for the uncertainty-reduction objective (3-7, 3-8)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from coopsearch_agent.core.search import uncertainty as U


def test_dempster_halves_per_look():
    z = np.ones((2, 2))
    visits = np.array([[0, 1], [2, 4]])
    assert_allclose(U.dempster_update(z, visits, 0.5), [[1.0, 0.5], [0.25, 0.0625]])


def test_dempster_looks_compose_3_8():
    """m looks in one step equal m steps of one look each."""
    z = np.array([0.3, 0.9, 0.05])
    once = z
    for _ in range(3):
        once = U.dempster_update(once, 1, 0.7)
    assert_allclose(U.dempster_update(z, 3, 0.7), once, rtol=1e-15)


def test_dempster_mu_one_learns_nothing():
    z = np.array([[0.2, 0.4]])
    assert_array_equal = np.testing.assert_array_equal
    assert_array_equal(U.dempster_update(z, np.array([[5, 1]]), 1.0), z)


@pytest.mark.parametrize(
    'call, match',
    [
        pytest.param(lambda: U.dempster_update(np.ones((2, 2)), 1, 0.0), 'mu', id='mu-0'),
        pytest.param(lambda: U.dempster_update(np.ones((2, 2)), 1, 1.5), 'mu', id='mu-above-1'),
        pytest.param(
            lambda: U.dempster_update(np.ones((2, 2)), np.ones((2, 2)), 0.5),
            'visits',
            id='visits-float',
        ),
        pytest.param(
            lambda: U.dempster_update(np.ones((2, 2)), -1, 0.5), 'visits', id='visits-neg'
        ),
        pytest.param(
            lambda: U.dempster_update(np.ones((2, 2)), np.ones((3,), int), 0.5),
            'visits',
            id='visits-shape',
        ),
        pytest.param(lambda: U.dempster_update(-np.ones((2, 2)), 1, 0.5), 'zeta', id='zeta-neg'),
        pytest.param(lambda: U.dempster_update([np.nan], 1, 0.5), 'zeta', id='zeta-nan'),
    ],
)
def test_uncertainty_rejects(call, match):
    with pytest.raises(ValueError, match=match):
        call()
