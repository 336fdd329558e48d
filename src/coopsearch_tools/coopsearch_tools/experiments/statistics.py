"""Confidence intervals of the experiments: means over runs and paired differences.

Every interval here is a two-sided ``confidence`` interval (95 % by default) of a *mean*:

* the mean of a curve over runs, step by step (:func:`band`): Student's t interval,
  ``mean +- t_{(1+c)/2, n-1} s / sqrt(n)``;
* the mean of paired differences between two variants over the same seeds
  (:func:`paired_difference`): the paired t interval (the t interval of the differences), or,
  when the differences are clearly skewed and there are enough runs to resample, the BCa
  bootstrap interval (:func:`scipy.stats.bootstrap`, with a seeded generator so the same runs
  give the same interval).

The t quantile, not the normal 1.96, is what makes these right at the small run counts the
tests and quick looks use: ``t_{0.975, n-1}`` is 12.7 at n = 2, 4.30 at n = 3 and 2.78 at
n = 5.  With fewer than two runs there is no interval: its bounds are NaN and its method
``'none'``.  Runs that all agree give the zero-width interval at their common value.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
from scipy import stats

#: Default two-sided confidence level.
CONFIDENCE = 0.95
#: Below this many runs the bootstrap's resampled means take too few distinct values for its
#: quantiles to mean much (it under-covers), so the t interval is used whatever the shape.
BOOTSTRAP_MIN_RUNS = 20
#: Sample skewness |G1| above which the differences count as skewed.  Around 1 the t
#: interval's two tails start to miss unequally (the usual rule of thumb for t procedures).
SKEW_LIMIT = 1.0
#: Resamples of the bootstrap, and the seed of its generator when none is passed.
BOOTSTRAP_RESAMPLES = 9999
BOOTSTRAP_SEED = 0
#: The methods :func:`paired_difference` takes.
METHODS = ('auto', 't', 'bootstrap')


@dataclasses.dataclass(frozen=True)
class Interval:
    """A mean with its confidence interval.

    Attributes
    ----------
    mean : float
        The sample mean.
    low, high : float
        The interval's bounds (NaN when ``method`` is ``'none'``).
    n : int
        Number of samples (runs, or seeds for a paired difference).
    confidence : float
        Two-sided level, e.g. 0.95.
    method : str
        ``'t'``, ``'bootstrap-bca'`` or ``'none'`` (fewer than two samples).
    """

    mean: float
    low: float
    high: float
    n: int
    confidence: float
    method: str


def _check_confidence(confidence) -> float:
    confidence = float(confidence)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f'confidence: must be in (0, 1), got {confidence}')
    return confidence


def _check_samples(samples, name: str) -> np.ndarray:
    a = np.asarray(samples, dtype=float)
    if a.ndim != 1:
        raise ValueError(f'{name}: must be one-dimensional, got shape {a.shape}')
    if a.size == 0:
        raise ValueError(f'{name}: must hold at least one value, got none')
    if not np.all(np.isfinite(a)):
        raise ValueError(f'{name}: must be finite, got {a[~np.isfinite(a)][0]}')
    return a


def t_half_width(std, n, confidence: float = CONFIDENCE):
    """Half-width of the t interval of a mean: ``t_{(1+c)/2, n-1} * std / sqrt(n)``.

    ``std`` is the sample standard deviation (ddof = 1), scalar or array; ``n >= 2``.
    """
    confidence = _check_confidence(confidence)
    if n < 2:
        raise ValueError(f'n: must be >= 2 for a t interval, got {n}')
    q = stats.t.ppf(0.5 + confidence / 2.0, df=n - 1)
    return q * np.asarray(std, dtype=float) / math.sqrt(n)


def t_interval(samples, confidence: float = CONFIDENCE) -> Interval:
    """Student's t interval of the mean of ``samples`` ((n,) array-like, finite)."""
    a = _check_samples(samples, 'samples')
    confidence = _check_confidence(confidence)
    mean = float(a.mean())
    if a.size < 2:
        return Interval(mean, math.nan, math.nan, int(a.size), confidence, 'none')
    half = float(t_half_width(a.std(ddof=1), a.size, confidence))
    return Interval(mean, mean - half, mean + half, int(a.size), confidence, 't')


def bootstrap_interval(
    samples, confidence: float = CONFIDENCE, rng: np.random.Generator | int | None = None
) -> Interval:
    """BCa bootstrap interval of the mean of ``samples`` ((n,), finite, n >= 2).

    ``rng`` is the resampling generator or its seed (default :data:`BOOTSTRAP_SEED`): the same
    samples and seed give the same interval.  Where BCa is undefined (every resampled mean
    equal) the t interval is returned instead.
    """
    a = _check_samples(samples, 'samples')
    confidence = _check_confidence(confidence)
    if a.size < 2:
        raise ValueError(f'samples: the bootstrap needs at least 2 values, got {a.size}')
    if np.all(a == a[0]):
        return t_interval(a, confidence)  # zero width at the common value
    rng = np.random.default_rng(BOOTSTRAP_SEED if rng is None else rng)
    with warnings.catch_warnings():
        # a degenerate BCa (jackknife values all equal) warns and gives NaN: handled below
        warnings.simplefilter('ignore', stats.DegenerateDataWarning)
        res = stats.bootstrap(
            (a,),
            np.mean,
            confidence_level=confidence,
            n_resamples=BOOTSTRAP_RESAMPLES,
            method='BCa',
            rng=rng,
        )
    low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    if not (math.isfinite(low) and math.isfinite(high)):
        return t_interval(a, confidence)
    return Interval(float(a.mean()), low, high, int(a.size), confidence, 'bootstrap-bca')


def is_skewed(samples) -> bool:
    """Whether ``samples`` are skewed enough for the bootstrap: |G1| > :data:`SKEW_LIMIT`
    (adjusted Fisher-Pearson sample skewness; False for fewer than 3 or all-equal values)."""
    a = _check_samples(samples, 'samples')
    if a.size < 3 or np.all(a == a[0]):
        return False
    return bool(abs(stats.skew(a, bias=False)) > SKEW_LIMIT)


def paired_difference(
    a,
    b,
    *,
    confidence: float = CONFIDENCE,
    method: str = 'auto',
    rng: np.random.Generator | int | None = None,
) -> Interval:
    """Interval of the mean of ``a - b`` (paired: ``a[k]`` and ``b[k]`` share seed k).

    Parameters
    ----------
    a, b : (n,) array-like
        Paired samples, finite, the same length.
    confidence : float
        Two-sided level in (0, 1).
    method : str
        ``'t'`` (paired t), ``'bootstrap'`` (BCa), or ``'auto'``: the bootstrap when there are
        at least :data:`BOOTSTRAP_MIN_RUNS` pairs and the differences are skewed
        (:func:`is_skewed`), the paired t interval otherwise.
    rng : numpy.random.Generator or int, optional
        The bootstrap's generator or seed (default :data:`BOOTSTRAP_SEED`).
    """
    if method not in METHODS:
        raise ValueError(f'method: must be one of {METHODS}, got {method!r}')
    a = _check_samples(a, 'a')
    b = _check_samples(b, 'b')
    if a.shape != b.shape:
        raise ValueError(f'b: must have the shape of a {a.shape}, got {b.shape}')
    d = a - b
    if method == 'auto':
        method = 'bootstrap' if d.size >= BOOTSTRAP_MIN_RUNS and is_skewed(d) else 't'
    if method == 'bootstrap' and d.size >= 2:
        return bootstrap_interval(d, confidence, rng)
    return t_interval(d, confidence)


def band(curves, confidence: float = CONFIDENCE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean curve over runs with its t interval, step by step.

    Parameters
    ----------
    curves : (R, S) array-like
        R runs of S steps each (finite).

    Returns
    -------
    mean, low, high : (S,) ndarray
        NaN bounds when R < 2.
    """
    c = np.asarray(curves, dtype=float)
    if c.ndim != 2 or c.shape[0] == 0:
        raise ValueError(f'curves: must be (runs, steps) with at least one run, got {c.shape}')
    if not np.all(np.isfinite(c)):
        raise ValueError('curves: must be finite')
    mean = c.mean(axis=0)
    if c.shape[0] < 2:
        nan = np.full_like(mean, np.nan)
        return mean, nan, nan.copy()
    half = t_half_width(c.std(axis=0, ddof=1), c.shape[0], confidence)
    return mean, mean - half, mean + half
