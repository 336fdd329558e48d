"""Communication-delay compensation (thesis section 3.5) and a delay estimator.

With a known delay ``d`` the planning agent knows each teammate's state ``d`` steps late;
the compensated discounts (3-24 to 3-27) are :mod:`.cooperation`'s, with ``delays=``.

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

#: Default number of recent messages the running median looks at.
DEFAULT_WINDOW = 9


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
        raise ValueError(
            f'received_step must be >= sent_step, got {received_step!r} < {sent_step!r}'
        )
    lags = (estimate.lags + (lag,))[-estimate.window :]
    return DelayEstimate(lags, estimate.window)
