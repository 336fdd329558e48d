"""The one timing rule of every benchmark: the median of repeated calls.

A single :func:`time.perf_counter` interval is noisy on a shared 2-core machine (another
process, the garbage collector, a cold cache), so each figure is the median of many calls:
calls are repeated until both ``min_repeats`` calls and ``min_time_s`` seconds of measuring
have passed, and never more than ``max_repeats`` calls.  Only the call itself is inside the
timed interval; the loop's bookkeeping is not.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence

import numpy as np


@dataclasses.dataclass(frozen=True)
class Timing:
    """The median duration of one call [s] and how many calls it is the median of."""

    median_s: float
    repeats: int

    @property
    def median_ms(self) -> float:
        return 1e3 * self.median_s

    @property
    def median_us(self) -> float:
        return 1e6 * self.median_s


def median_time(
    fn: Callable,
    cases: Sequence[tuple],
    *,
    min_time_s: float,
    min_repeats: int,
    max_repeats: int,
) -> Timing:
    """Time ``fn(*case)`` repeatedly, cycling through ``cases``; return the median.

    Parameters
    ----------
    fn : callable
        What to time.  It may change state (a map update): the cases then follow one another.
    cases : sequence of tuple
        Positional arguments of successive calls, used in order and cycled.
    min_time_s : float
        Keep measuring at least this long [s] (>= 0).
    min_repeats, max_repeats : int
        At least ``min_repeats`` (>= 1) and at most ``max_repeats`` (>= ``min_repeats``) calls.

    Returns
    -------
    Timing
    """
    if len(cases) == 0:
        raise ValueError('cases: must hold at least one case, got none')
    if not min_time_s >= 0:
        raise ValueError(f'min_time_s: must be >= 0, got {min_time_s}')
    if min_repeats < 1:
        raise ValueError(f'min_repeats: must be >= 1, got {min_repeats}')
    if max_repeats < min_repeats:
        raise ValueError(f'max_repeats: must be >= min_repeats = {min_repeats}, got {max_repeats}')
    times = []
    n_cases = len(cases)
    start = time.perf_counter()
    while len(times) < max_repeats and (
        len(times) < min_repeats or time.perf_counter() - start < min_time_s
    ):
        case = cases[len(times) % n_cases]
        t0 = time.perf_counter()
        fn(*case)
        times.append(time.perf_counter() - t0)
    return Timing(float(np.median(times)), len(times))


def write_results(path, results: dict, indent: int = 1) -> None:
    """A bench's results as JSON at ``path`` (its folder made), when ``--json`` asked for them."""
    if path is None:
        return
    import json
    import pathlib

    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=indent) + '\n')
