"""Communication-delay compensation (thesis section 3.5) and a delay estimator.

With a known delay ``d`` the planning agent knows each teammate's state ``d`` steps late.
The teammate has meanwhile flown ``d`` steps whose looks are not in the shared maps yet, and
will fly ``T`` more during the planning horizon.  The compensated discounts count the
teammate's estimated presence over ``t <= d`` (past only, 3-24 geometric / 3-26
probabilistic) or ``t <= tau + d`` (past and future, 3-25 / 3-27), starting from the old
state; ``d = 0`` is the undelayed discount (3-16 / 3-22).  The maths lives in
:mod:`coopsearch_agent.core.cooperation` (``delays=``); the functions here name the thesis's
equations.

When ``d`` is not known (beyond the thesis): :func:`update_delay_estimate` keeps, per
teammate, the running median of ``received_step - sent_step`` over the last ``window``
messages, which ignores jitter and occasional late messages.  Note that when the sender's
step stamp is trusted, the age of the freshest message at decision step ``k`` is exactly
``k - sent_step``; the estimate is for when that is not usable (missing or out-of-order
messages, predicting the age of the next one).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import cooperation as _coop
from .motion import MotionModel

#: Default number of recent messages the running median looks at.
DEFAULT_WINDOW = 9


def geometric_delay_discount(model: MotionModel, teammates_old, horizon: int, delays, *,
                             future: bool = True, alpha: float = 0.0, beta=0.5,
                             gain_k: float = 0.25, phi=None) -> np.ndarray:
    """Geometric delay compensation: (3-24) when ``future`` is False, else (3-25).

    Parameters
    ----------
    teammates_old : (N, 3) array_like
        Teammates' ``(x, y, heading_index)`` at step ``k - d_j``.
    delays : int or (N,) array_like of int
        ``d_j`` >= 0 [steps].

    Returns
    -------
    (T, H, W) ndarray in [0, 1]
    """
    return _coop.geometric_discount(model, teammates_old, horizon, alpha=alpha, beta=beta,
                                    gain_k=gain_k, phi=phi, delays=delays, future=future)


def probabilistic_delay_discount(model: MotionModel, kernel, teammates_old, horizon: int,
                                 delays, *, future: bool = True,
                                 gain_k: float = 0.25) -> np.ndarray:
    """Probabilistic delay compensation: (3-26) when ``future`` is False, else (3-27).

    Returns
    -------
    (T, H, W) ndarray in [0, 1]
    """
    return _coop.probabilistic_discount(model, kernel, teammates_old, horizon, gain_k=gain_k,
                                        delays=delays, future=future)


@dataclass(frozen=True)
class DelayEstimate:
    """Running delay estimate for one teammate (immutable; update with
    :func:`update_delay_estimate`).

    Attributes
    ----------
    lags : tuple of int
        ``received_step - sent_step`` of the last ``window`` messages, oldest first.
    window : int
        Number of messages kept, >= 1.
    """

    lags: tuple = ()
    window: int = DEFAULT_WINDOW

    def __post_init__(self):
        if isinstance(self.window, bool) or int(self.window) != self.window or self.window < 1:
            raise ValueError(f'window must be an integer >= 1, got {self.window!r}')

    @property
    def delay(self):
        """Median lag [steps] rounded half up, or None before the first message."""
        if not self.lags:
            return None
        return int(np.floor(np.median(self.lags) + 0.5))


def update_delay_estimate(estimate: DelayEstimate, sent_step, received_step) -> DelayEstimate:
    """Add one message's lag to a teammate's estimate.

    Parameters
    ----------
    estimate : DelayEstimate
        The teammate's current estimate (``DelayEstimate()`` to start).
    sent_step, received_step : int
        Decision step the message was sent at (its stamp) and the step it arrived.

    Raises
    ------
    ValueError
        If a step is not an integer >= 0 or the message arrived before it was sent.
    """
    for name, v in (('sent_step', sent_step), ('received_step', received_step)):
        if isinstance(v, (bool, np.bool_)) or not np.isfinite(v) or int(v) != v or v < 0:
            raise ValueError(f'{name} must be an integer >= 0, got {v!r}')
    lag = int(received_step) - int(sent_step)
    if lag < 0:
        raise ValueError(f'received_step must be >= sent_step, got {received_step!r} < '
                         f'{sent_step!r}')
    lags = (estimate.lags + (lag,))[-estimate.window:]
    return DelayEstimate(lags, estimate.window)


def estimate_delays(sent_steps, received_steps, window: int = DEFAULT_WINDOW) -> np.ndarray:
    """Running-median delay after each of a sequence of messages from one teammate.

    Parameters
    ----------
    sent_steps, received_steps : (M,) array_like of int
        Stamps and arrival steps, in arrival order.

    Returns
    -------
    (M,) ndarray of int
        The estimate after each message.
    """
    s = np.asarray(sent_steps)
    r = np.asarray(received_steps)
    if s.shape != r.shape or s.ndim != 1:
        raise ValueError(f'sent_steps and received_steps must be 1-D of equal length, got '
                         f'{s.shape} and {r.shape}')
    est = DelayEstimate(window=window)
    out = np.empty(s.size, dtype=np.int64)
    for i in range(s.size):
        est = update_delay_estimate(est, s[i].item(), r[i].item())
        out[i] = est.delay
    return out
