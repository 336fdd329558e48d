"""Probability-map ("belief") models of thesis chapter 2: the ten scenarios.

=========  ===========  ======  =========================  ==================  ===========
scenario   targets      types   footprint                  rule                class
=========  ===========  ======  =========================  ==================  ===========
1          unknown      1       single cell                (2-1)               UnknownNumberModel
2          unknown      1       multi-cell, per cell       (2-2)               UnknownNumberModel
3          unknown      1       multi-cell, one outcome    (2-11), ERRATA 1
UnknownSingleSensorModel
4          unknown      m       single cell                (2-12)              UnknownNumberModel
5          unknown      m       multi-cell, per cell       (2-16)              UnknownNumberModel
6          known        1       single cell                (2-20)/(2-22)       KnownBernoulliModel
7          known        1       multi-cell, per cell       (2-24)/(2-25)       KnownBernoulliModel
8          known        1       multi-cell, one outcome    (2-27)/(2-28)       KnownBernoulliModel
9          known        m       single cell                (2-37)/(2-39)
KnownCategoricalModel
10         known        m       multi-cell, per cell       (2-41)/(2-42)
KnownCategoricalModel
=========  ===========  ======  =========================  ==================  ===========

Grid conventions: a grid of ``H`` rows by ``W`` columns, maps of shape ``(H, W)``, cell
``(i, j)`` with flat index ``q = i * W + j`` and centre ``(x, y) = (j + 0.5, i + 0.5)``.

A reading is ``(cells, outcomes, sensor_xy)``: ``cells`` the ``(N,)`` distinct flat indices
of the footprint, ``outcomes`` an ``(N,)`` int array (multi-sensor models) or one int
(single-sensor models), ``sensor_xy`` the sensor position for range-dependent rates.
Every model validates a reading completely and computes the posterior before touching its
state: on ``ValueError`` the state is unchanged.  An observation that has probability 0
under the current belief (e.g. a detection by a sensor with ``epsilon = 0`` where every
prior is 0) raises ``ValueError`` too.

Unknown number of targets (scenarios 1-5): cells are independent and hold at most one
target.  The state is the log-probability of each class per cell (class 0 = no target),
so that arbitrarily long missions neither underflow nor drift; every update is O(footprint).

Known number (scenarios 6-10): at most one target per map.  A map's hypotheses are "the
target is in cell q" for every q plus "the target is absent" (ERRATA 2), whose weight is
the prior mass missing from 1 and which behaves like a cell outside every footprint.
Several targets with disjoint uncertainty regions get one map each; the "virtual target"
of the whole terrain is one more map (:func:`virtual_target_prior`).  Two forms:

* ``form='full'``: probabilities of every cell are updated (O(grid) per reading);
* ``form='relative'``: relative weights ``r`` and their sum ``delta`` are stored, an update
  touches only the footprint cells (O(footprint)) and ``p_q = r_q / (delta + r_absent)``.
  The weights are kept as logs with a per-map scale offset, so none ever underflows; the
  incremental ``delta`` is re-summed exactly (O(grid), rare) when a reading removes most
  of a map's mass (cancellation guard, :data:`RESYNC_DROP`).

Both forms give the same numbers.  Exactness against brute-force enumeration, the
approximations (scenario 3 after overlapping detections, several maps in scenario 8, the
virtual target, scenarios 9 and 10) and their measured size are in docs/models.md.
"""

from __future__ import annotations

from coopsearch_agent.core.belief.base import FORMS, BeliefModel
from coopsearch_agent.core.belief.known import KnownBernoulliModel, KnownCategoricalModel
from coopsearch_agent.core.belief.unknown import UnknownNumberModel, UnknownSingleSensorModel


def make_model(scenario: int, shape, priors, sensor, form: str = 'relative') -> BeliefModel:
    """Build the model of a thesis scenario.

    Parameters
    ----------
    scenario : int
        1..10 (see the module table).
    shape : (H, W)
    priors : array_like
        ``(H, W)`` for scenarios 1-3, ``(m, H, W)`` for 4, 5, 9, 10, ``(H, W)`` or
        ``(n_maps, H, W)`` for 6-8.
    sensor : sensor model
        Bernoulli for 1-3 and 6-8, categorical for 4, 5, 9, 10.
    form : {'relative', 'full'}
        Storage of the known-number models (6-10); the unknown-number models (1-5) have a
        single O(footprint) form and accept either value.

    Returns
    -------
    BeliefModel
    """
    try:
        s = int(scenario)
    except (TypeError, ValueError):
        raise ValueError(f'scenario must be an integer in [1, 10], got {scenario!r}') from None
    if not 1 <= s <= 10 or s != scenario:
        raise ValueError(f'scenario must be an integer in [1, 10], got {scenario!r}')
    if form not in FORMS:
        raise ValueError(f'form must be one of {FORMS}, got {form!r}')
    if s in (1, 2, 4, 5):
        return UnknownNumberModel(s, shape, priors, sensor)
    if s == 3:
        return UnknownSingleSensorModel(shape, priors, sensor)
    if s in (6, 7, 8):
        return KnownBernoulliModel(s, shape, priors, sensor, form)
    return KnownCategoricalModel(s, shape, priors, sensor, form)
