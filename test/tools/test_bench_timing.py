"""The benchmarks' one timing rule: the median of repeated calls, bounded in count and time."""

import time

import pytest

from coopsearch_tools.bench.timing import Timing, median_time


def _busy(duration_s: float) -> None:
    """Spend at least ``duration_s`` of wall time (a timed workload, not a wait)."""
    end = time.perf_counter() + duration_s
    while time.perf_counter() < end:
        pass


def test_calls_cycle_through_the_cases_in_order():
    seen = []
    timing = median_time(
        lambda a, b: seen.append((a, b)),
        [(1, 'x'), (2, 'y')],
        min_time_s=0.0,
        min_repeats=5,
        max_repeats=5,
    )
    assert seen == [(1, 'x'), (2, 'y'), (1, 'x'), (2, 'y'), (1, 'x')]
    assert timing.repeats == 5


def test_min_repeats_without_min_time_is_exactly_min_repeats():
    calls = []
    timing = median_time(calls.append, [(0,)], min_time_s=0.0, min_repeats=7, max_repeats=1000)
    assert timing.repeats == len(calls) == 7


def test_min_time_keeps_measuring_and_max_repeats_caps():
    timing = median_time(_busy, [(0.002,)], min_time_s=0.03, min_repeats=1, max_repeats=1000)
    # at least 0.03 s of 2 ms calls (the measuring loop adds time, never removes it)
    assert 1 < timing.repeats <= 15
    assert 0.002 <= timing.median_s < 0.05
    assert timing.median_ms == pytest.approx(1e3 * timing.median_s)
    assert timing.median_us == pytest.approx(1e6 * timing.median_s)
    capped = median_time(_busy, [(0.002,)], min_time_s=10.0, min_repeats=1, max_repeats=3)
    assert capped.repeats == 3


def test_the_median_ignores_one_slow_call():
    durations = iter([0.001, 0.001, 0.05, 0.001, 0.001])
    timing = median_time(
        lambda: _busy(next(durations)), [()], min_time_s=0.0, min_repeats=5, max_repeats=5
    )
    assert timing.median_s < 0.02


@pytest.mark.parametrize(
    'kwargs,match',
    [
        pytest.param({'cases': []}, 'cases: must hold at least one', id='no-cases'),
        pytest.param({'min_time_s': -1.0}, 'min_time_s: must be >= 0', id='min-time'),
        pytest.param({'min_repeats': 0}, 'min_repeats: must be >= 1', id='min-repeats'),
        pytest.param({'max_repeats': 2}, 'max_repeats: must be >= min_repeats', id='max'),
    ],
)
def test_bad_settings_are_refused(kwargs, match):
    args = {'cases': [()], 'min_time_s': 0.0, 'min_repeats': 3, 'max_repeats': 10, **kwargs}
    with pytest.raises(ValueError, match=match):
        median_time(lambda: None, **args)


def test_timing_is_frozen():
    with pytest.raises(AttributeError):
        Timing(1.0, 1).repeats = 2
