"""The foundation's known-number maps (scenario 7, relative form) against exact enumeration."""
import itertools

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from coopsearch_agent.core.belief import KnownTargetMaps, found_targets, uniform_region_prior


def oracle(prior, gamma, epsilon, readings):
    """Posterior of 'the target is in cell c' (and 'absent') by Bayes over every hypothesis."""
    n = prior.size
    hyp = np.append(prior.ravel(), max(0.0, 1.0 - prior.sum()))   # last: absent
    post = hyp.copy()
    for cells, outcomes in readings:
        for k in range(n + 1):
            like = 1.0
            for c, o in zip(cells, outcomes):
                rate = gamma if c == k else epsilon
                like *= rate if o else 1.0 - rate
            post[k] *= like
    return post[:n] / post.sum(), post[n] / post.sum()


@st.composite
def problems(draw):
    h, w = draw(st.integers(1, 3)), draw(st.integers(1, 3))
    raw = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=h * w, max_size=h * w)))
    mass = draw(st.floats(0.05, 1.0))
    prior = (raw / raw.sum() * mass if raw.sum() > 0 else np.full(h * w, mass / (h * w))).reshape(h, w)
    gamma = draw(st.floats(0.5, 0.99))
    epsilon = draw(st.floats(0.01, 0.5))
    readings = []
    for _ in range(draw(st.integers(1, 4))):
        cells = draw(st.lists(st.integers(0, h * w - 1), min_size=1, max_size=h * w, unique=True))
        outcomes = draw(st.lists(st.integers(0, 1), min_size=len(cells), max_size=len(cells)))
        readings.append((cells, outcomes))
    return prior, gamma, epsilon, readings


@settings(max_examples=150, deadline=None)
@given(problems())
def test_relative_update_matches_enumeration(problem):
    prior, gamma, epsilon, readings = problem
    maps = KnownTargetMaps(prior[None], gamma, epsilon)
    for cells, outcomes in readings:
        maps.update(np.array(cells), np.array(outcomes))
    want, want_absent = oracle(prior, gamma, epsilon, readings)
    np.testing.assert_allclose(maps.probabilities()[0].ravel(), want, rtol=0, atol=1e-9)
    np.testing.assert_allclose(maps.absent_probability()[0], want_absent, rtol=0, atol=1e-9)
    total = maps.probabilities()[0].sum() + maps.absent_probability()[0]
    assert total == pytest.approx(1.0, abs=1e-12)


@settings(max_examples=50, deadline=None)
@given(problems(), st.randoms(use_true_random=False))
def test_fusion_is_order_independent(problem, rnd):
    prior, gamma, epsilon, readings = problem
    a = KnownTargetMaps(prior[None], gamma, epsilon)
    b = a.copy()
    for cells, outcomes in readings:
        a.update(np.array(cells), np.array(outcomes))
    shuffled = list(readings)
    rnd.shuffle(shuffled)
    for cells, outcomes in shuffled:
        b.update(np.array(cells), np.array(outcomes))
    np.testing.assert_allclose(a.probabilities(), b.probabilities(), rtol=1e-12, atol=1e-15)


def test_hit_raises_and_miss_lowers_the_cell():
    prior = uniform_region_prior((4, 4), (0, 0, 4, 4))
    maps = KnownTargetMaps(prior[None], 0.9, 0.1)
    maps.update(np.array([5]), np.array([1]))
    p = maps.probabilities()[0].ravel()
    assert p[5] > 1 / 16 and np.all(p[np.arange(16) != 5] < 1 / 16)
    maps.update(np.array([6]), np.array([0]))
    assert maps.probabilities()[0].ravel()[6] < p[6]


def test_long_mission_does_not_underflow():
    rng = np.random.default_rng(1)
    prior = uniform_region_prior((20, 20), (0, 0, 20, 20), mass=0.8)
    maps = KnownTargetMaps(prior[None], 0.9, 0.05)
    cells = np.arange(4)
    for _ in range(100_000):
        maps.update(cells, (rng.random(4) < 0.02).astype(np.int64))
    p = maps.probabilities()[0]
    assert np.all(np.isfinite(p)) and p.sum() + maps.absent_probability()[0] == pytest.approx(1.0, abs=1e-9)
    assert p.ravel()[:4].max() < 1e-6        # looked at 100000 times and mostly empty


def test_found_targets_threshold_and_mask():
    prior = np.stack([uniform_region_prior((3, 3), (0, 0, 3, 3)), uniform_region_prior((3, 3), (0, 0, 3, 3))])
    maps = KnownTargetMaps(prior, 0.95, 0.05)
    for _ in range(3):
        maps.update(np.array([4]), np.array([1]))
    assert found_targets(maps, 0.9, np.array([True, False])) == [(0, 4, pytest.approx(maps.argmax(0)[1]))]
    assert found_targets(maps, 0.9999999, np.array([True, True])) == []


@pytest.mark.parametrize('kwargs,match', [
    (dict(priors=np.full((1, 2, 2), 0.5)), 'sums to'),
    (dict(priors=np.full((1, 2, 2), -0.1)), 'probabilities'),
    (dict(priors=np.full((2, 2), 0.1)), 'shape'),
    (dict(gamma=0.4), 'gamma'),
    (dict(epsilon=0.6), 'epsilon'),
    (dict(gamma=1.0, epsilon=0.0), 'perfect'),
])
def test_bad_construction_is_named(kwargs, match):
    args = dict(priors=np.full((1, 2, 2), 0.25), gamma=0.9, epsilon=0.1)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        KnownTargetMaps(**args)


@pytest.mark.parametrize('cells,outcomes,match', [
    ([4], [1], 'cells'), ([-1], [1], 'cells'), ([0, 0], [1, 1], 'repeat'), ([0], [2], 'outcomes'),
    ([0, 1], [1], 'equal length'), ([0.5], [1], 'cells'),
])
def test_bad_reading_is_rejected_and_map_unchanged(cells, outcomes, match):
    maps = KnownTargetMaps(np.full((1, 2, 2), 0.25), 0.9, 0.1)
    before = maps.probabilities().copy()
    with pytest.raises(ValueError, match=match):
        maps.update(np.array(cells), np.array(outcomes))
    np.testing.assert_array_equal(maps.probabilities(), before)
    assert maps.version == 0
