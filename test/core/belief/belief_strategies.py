"""Hypothesis strategies shared by the belief tests: sensors, priors and readings on small grids
(the brute-force oracle enumerates every joint hypothesis, so grids stay at a few cells)."""

import numpy as np
from hypothesis import strategies as st

from coopsearch_agent.core import sensors as S

SHAPES = [(2, 3), (3, 2), (3, 3), (1, 4)]
SMALL_SHAPES = [(2, 2), (2, 3), (1, 4)]  # for (m+1)^cells enumerations


def rate(lo, hi):
    return st.floats(lo, hi, allow_nan=False)


def probs(draw, size, lo=0.01, hi=0.99):
    return np.array([draw(rate(lo, hi)) for _ in range(size)])


@st.composite
def bernoulli_sensors(draw):
    if draw(st.booleans()):
        return S.BernoulliSensor(draw(rate(0.5, 0.99)), draw(rate(0.01, 0.5)))
    return S.RangeBernoulliSensor(
        draw(rate(0.5, 0.99)), draw(rate(0.01, 0.5)), draw(rate(0.8, 3.0))
    )


@st.composite
def categorical_sensors(draw, m):
    k = m + 1
    rows = []
    for j in range(k):
        diag = draw(rate(0.5, 0.95))
        rest = np.array([draw(rate(0.05, 1.0)) for _ in range(k - 1)])
        rest = rest / rest.sum() * (1 - diag)
        rows.append(np.insert(rest, j, diag))
    conf = np.array(rows)
    if draw(st.booleans()):
        return S.CategoricalSensor(conf)
    return S.RangeCategoricalSensor(conf, draw(rate(0.8, 3.0)))


# -- degenerate rates -------------------------------------------------------------------------

#: The degenerate corners of the rate ranges: no false alarms, no missed detections, a sensor
#: that carries no information, and the perfect sensor (which the mission schema refuses, but
#: the models accept).
DEGENERATE_KINDS = ('epsilon=0', 'gamma=1', 'gamma=epsilon=0.5', 'perfect')


@st.composite
def degenerate_rates(draw, kinds=DEGENERATE_KINDS):
    """``(gamma, epsilon)`` at a degenerate corner; the free rate is drawn, ends included."""
    kind = draw(st.sampled_from(kinds))
    if kind == 'epsilon=0':
        return draw(st.one_of(st.just(0.5), rate(0.5, 0.99))), 0.0
    if kind == 'gamma=1':
        return 1.0, draw(st.one_of(st.just(0.5), rate(0.01, 0.5)))
    if kind == 'gamma=epsilon=0.5':
        return 0.5, 0.5
    return 1.0, 0.0


@st.composite
def degenerate_bernoulli_sensors(draw):
    gamma, epsilon = draw(degenerate_rates())
    if draw(st.booleans()):
        return S.BernoulliSensor(gamma, epsilon)
    # the rates reach gamma0, epsilon0 only at the sensor: readings may sit on a cell centre
    return S.RangeBernoulliSensor(gamma, epsilon, draw(rate(0.8, 3.0)))


@st.composite
def degenerate_categorical_sensors(draw, m):
    """(2-13) with degenerate detection rates and a classification that may be exact.

    ``eta_j^0 = 1 - gamma`` for a target, ``1 - epsilon`` for none; a detection of type j is
    classified as j with probability ``c_j`` (1, or as low as the diagonal bound allows), a
    false alarm as type i with a random probability that may be 0.
    """
    gamma, epsilon = draw(degenerate_rates())
    alarm = np.array([draw(st.one_of(st.just(0.0), rate(0.1, 1.0))) for _ in range(m)])
    if alarm.sum() == 0.0:
        alarm[draw(st.integers(0, m - 1))] = 1.0
    mu = [alarm / alarm.sum()]
    for j in range(m):
        low = min(0.5 / gamma * (1 + 1e-12), 1.0)  # gamma * c >= 0.5 after rounding
        c = 1.0 if m == 1 else draw(st.one_of(st.just(1.0), rate(low, 1.0)))
        row = np.zeros(m)
        row[j] = c
        if c < 1.0:  # the rest to one other type
            row[(j + 1 + draw(st.integers(0, m - 2))) % m] += 1.0 - c
        mu.append(row)
    sensor = S.CategoricalSensor.from_detection(gamma, epsilon, np.array(mu))
    if draw(st.booleans()):
        return sensor
    return S.RangeCategoricalSensor(sensor.confusion, draw(rate(0.8, 3.0)))


# -- priors ----------------------------------------------------------------------------------


def unknown_priors(draw, n, m=1, degenerate=False):
    """``(m, n)`` type probabilities per cell; ``degenerate``: exact 0 and 1 allowed."""
    out = np.zeros((m, n))
    for c in range(n):
        if degenerate:
            w = np.array([draw(st.one_of(st.just(0.0), rate(0.05, 1.0))) for _ in range(m + 1)])
            if w.sum() == 0.0:
                w[draw(st.integers(0, m))] = 1.0
        else:
            w = probs(draw, m + 1, 0.01, 1.0)
        out[:, c] = (w / w.sum())[1:]
    return out


def known_priors(draw, shape, n_maps, typed=False):
    """Disjoint supports: each cell belongs to at most one map's region."""
    n = shape[0] * shape[1]
    owner = np.array([draw(st.integers(-1, n_maps - 1)) for _ in range(n)])
    seats = draw(st.permutations(range(n)))[:n_maps]
    owner[seats] = np.arange(n_maps)  # every map owns at least one cell
    maps = np.zeros((n_maps, n))
    for k in range(n_maps):
        wgt = probs(draw, n, 0.05, 1.0) * (owner == k)
        mass = 1.0 if draw(st.booleans()) else draw(rate(0.2, 1.0))
        maps[k] = wgt / wgt.sum() * mass
    return maps.reshape((n_maps,) + tuple(shape))


def with_virtual_map(draw, maps):
    """``maps`` plus the virtual target: uniform over the whole grid, mass in (0, 1]."""
    n = maps[0].size
    mass = 1.0 if draw(st.booleans()) else draw(rate(0.2, 1.0))
    virtual = np.full((1,) + maps.shape[1:], mass / n)
    return np.concatenate([maps, virtual])


# -- readings --------------------------------------------------------------------------------


@st.composite
def readings(draw, shape, single_cell=False, single_sensor=False, n_classes=2, max_readings=4):
    """Up to ``max_readings`` readings; a sensor position on a cell centre half of the time
    (where a range-dependent sensor has its peak rates)."""
    h, w = shape
    n = h * w
    out = []
    for _ in range(draw(st.integers(1, max_readings))):
        size = 1 if single_cell else draw(st.integers(1, min(4, n)))
        cells = np.array(draw(st.permutations(range(n)))[:size], dtype=np.int64)
        if single_sensor:
            outcomes = draw(st.integers(0, 1))
        else:
            outcomes = np.array(
                [draw(st.integers(0, n_classes - 1)) for _ in range(size)], dtype=np.int64
            )
        if draw(st.booleans()):
            i, j = divmod(int(draw(st.sampled_from(cells.tolist()))), w)
            xy = np.array([j + 0.5, i + 0.5])
        else:
            xy = np.array([draw(rate(0.0, w)), draw(rate(0.0, h))])
        out.append((cells, outcomes, xy))
    return out
