"""The experiments' confidence intervals against known answers."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from coopsearch_tools.experiments import statistics as S

# Student (1908) / Cushny & Peebles (1905): extra hours of sleep of 10 patients under two
# drugs, the textbook paired sample (R's `sleep` data set).  R's
# t.test(extra ~ group, data = sleep, paired = TRUE) reports a mean difference of -1.58 and a
# 95 % interval of [-2.4598858, -0.7001142] for group 1 - group 2.
SLEEP_DRUG_1 = [0.7, -1.6, -0.2, -1.2, -0.1, 3.4, 3.7, 0.8, 0.0, 2.0]
SLEEP_DRUG_2 = [1.9, 0.8, 1.1, 0.1, -0.1, 4.4, 5.5, 1.6, 4.6, 3.4]
SLEEP_CI = (0.7001142, 2.4598858)  # drug 2 - drug 1

#: Student's t quantiles t_{0.975, df} from a printed table (df = 1, 4, 9).
T_TABLE = {1: 12.706, 4: 2.776, 9: 2.262}


def test_paired_t_interval_of_the_sleep_data():
    iv = S.paired_difference(SLEEP_DRUG_2, SLEEP_DRUG_1, method='t')
    assert iv.method == 't' and iv.n == 10 and iv.confidence == 0.95
    assert_allclose(iv.mean, 1.58, rtol=0, atol=1e-12)
    assert_allclose((iv.low, iv.high), SLEEP_CI, rtol=0, atol=5e-7)


def test_paired_difference_is_signed_a_minus_b():
    iv = S.paired_difference(SLEEP_DRUG_1, SLEEP_DRUG_2, method='t')
    assert_allclose((iv.low, iv.high), (-SLEEP_CI[1], -SLEEP_CI[0]), rtol=0, atol=5e-7)


def test_two_runs_use_the_t_quantile_not_1_96():
    # d = (1, 3): mean 2, s = sqrt(2), n = 2, so the half-width is t_{0.975, 1} * s / sqrt(2)
    iv = S.t_interval([1.0, 3.0])
    assert_allclose((iv.low, iv.high), (2 - T_TABLE[1], 2 + T_TABLE[1]), rtol=0, atol=1e-3)
    # the normal interval it replaces is too narrow by the factor of the issue: 6.5x at n = 2,
    # 1.4x at n = 5
    for n in (2, 5):
        half = S.t_half_width(1.0, n)
        assert_allclose(half / (1.96 / math.sqrt(n)), T_TABLE[n - 1] / 1.96, rtol=1e-3)


def test_band_is_the_t_interval_at_every_step():
    curves = np.array([[0.0, 10.0, 4.0], [2.0, 10.0, 5.0], [1.0, 10.0, 9.0], [3.0, 10.0, 6.0],
                       [4.0, 10.0, 1.0]])  # fmt: skip
    mean, low, high = S.band(curves)
    assert_allclose(mean, [2.0, 10.0, 5.0])
    # column 0: s = sqrt(2.5), n = 5; column 1: no spread, zero width; column 2: s = sqrt(8.5)
    half = T_TABLE[4] * np.sqrt([2.5, 0.0, 8.5]) / math.sqrt(5)
    assert_allclose(low, mean - half, rtol=0, atol=2e-3)
    assert_allclose(high, mean + half, rtol=0, atol=2e-3)
    assert low[1] == high[1] == 10.0


def test_a_single_run_has_no_interval():
    iv = S.paired_difference([3.0], [1.0])
    assert iv.method == 'none' and iv.mean == 2.0 and iv.n == 1
    assert math.isnan(iv.low) and math.isnan(iv.high)
    mean, low, high = S.band([[1.0, 2.0]])
    assert_allclose(mean, [1.0, 2.0])
    assert np.all(np.isnan(low)) and np.all(np.isnan(high))


def test_identical_differences_give_a_zero_width_interval():
    for method in ('t', 'bootstrap', 'auto'):
        iv = S.paired_difference([2.0] * 30, [1.0] * 30, method=method)
        assert (iv.low, iv.mean, iv.high) == (1.0, 1.0, 1.0), method


def test_bootstrap_covers_the_known_mean_of_a_skewed_sample():
    sample = np.random.default_rng(7).exponential(2.0, 200)  # mean 2, skewness 2
    iv = S.bootstrap_interval(sample, rng=np.random.default_rng(11))
    assert iv.method == 'bootstrap-bca' and iv.low < 2.0 < iv.high
    # right skew: the interval reaches further above the sample mean than below it
    assert iv.high - iv.mean > iv.mean - iv.low
    # seeded: the same generator seed gives the same interval, another seed another one
    again = S.bootstrap_interval(sample, rng=np.random.default_rng(11))
    other = S.bootstrap_interval(sample, rng=np.random.default_rng(12))
    assert (again.low, again.high) == (iv.low, iv.high)
    assert (other.low, other.high) != (iv.low, iv.high)
    # and without a generator, the module's fixed seed: reproducible from run to run
    assert S.bootstrap_interval(sample) == S.bootstrap_interval(sample)


def test_bootstrap_intervals_cover_at_about_their_level():
    """Over 200 seeded exponential samples of 40, the 95 % BCa interval covers the true mean
    about 95 % of the time (BCa under-covers a little at this size and skewness)."""
    rng = np.random.default_rng(2024)
    hits = 0
    for _ in range(200):
        iv = S.bootstrap_interval(rng.exponential(1.0, 40), rng=rng)
        hits += iv.low < 1.0 < iv.high
    assert 0.88 <= hits / 200 <= 0.99


def test_auto_takes_the_bootstrap_only_for_enough_skewed_differences():
    rng = np.random.default_rng(3)
    zeros = np.zeros(50)
    assert S.paired_difference(rng.normal(0.0, 1.0, 50), zeros).method == 't'
    skewed = rng.exponential(1.0, 50)
    assert S.is_skewed(skewed)
    assert S.paired_difference(skewed, zeros).method == 'bootstrap-bca'
    few = np.array([0.0] * (S.BOOTSTRAP_MIN_RUNS - 3) + [4.0, 10.0])  # one run short
    assert S.is_skewed(few) and S.paired_difference(few, zeros[: few.size]).method == 't'
    assert S.paired_difference(np.append(few, 0.0), zeros[: few.size + 1]).method == (
        'bootstrap-bca'
    )


@pytest.mark.parametrize(
    'call,match',
    [
        pytest.param(lambda: S.t_interval([]), 'samples: must hold at least one', id='empty'),
        pytest.param(lambda: S.t_interval([[1.0, 2.0]]), 'samples: must be one-dim', id='2d'),
        pytest.param(lambda: S.t_interval([1.0, math.nan]), 'samples: must be finite', id='nan'),
        pytest.param(
            lambda: S.t_interval([1.0, 2.0], 1.0),
            r'confidence: must be in \(0, 1\)',
            id='confidence',
        ),  # fmt: skip
        pytest.param(
            lambda: S.paired_difference([1.0, 2.0], [1.0]), 'b: must have the shape', id='unpaired'
        ),  # fmt: skip
        pytest.param(
            lambda: S.paired_difference([1.0], [1.0], method='normal'),
            'method: must be one of',
            id='method',
        ),  # fmt: skip
        pytest.param(lambda: S.bootstrap_interval([1.0]), 'at least 2 values', id='boot-n'),
        pytest.param(lambda: S.band(np.zeros((0, 3))), 'curves: must be', id='no-runs'),
        pytest.param(lambda: S.t_half_width(1.0, 1), 'n: must be >= 2', id='half-n'),
    ],
)
def test_bad_input_is_refused_naming_the_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()
