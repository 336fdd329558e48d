"""The probabilistic method's one-step transition kernel (thesis 3-18 to 3-21).

``eta(j, k, phi | phi_0)``: the probability that a teammate with heading ``phi_0`` is, one
step later, displaced by ``(j, k)`` cells with heading ``phi``, learned by Monte Carlo from
random plans (:func:`learn_transition_kernel`, a caller-supplied generator), saved and loaded
as ``.npz`` (``coopsearch kernel``, ``planner.kernel_file``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopsearch_agent.core.search.motion import TURNS, MotionModel
from coopsearch_agent.core.types import readonly

#: Tolerance on the normalisation of a loaded kernel (each ``phi_0`` slice sums to 1).
KERNEL_SUM_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class TransitionKernel:
    """One-step transition kernel ``eta(j, k, phi | phi_0)`` of (3-20).

    Attributes
    ----------
    eta : (n_headings, n_headings, 2R+1, 2R+1) ndarray
        ``eta[phi_0, phi, R + d_row, R + d_col]``: probability that an agent in some cell with
        heading ``phi_0`` is, one step later, ``(d_row, d_col)`` cells away with heading
        ``phi``.  Each ``eta[phi_0]`` sums to 1.  ``R = ceil(speed)``.
    speed, n_headings, turn_steps
        The :class:`MotionModel` parameters it was learned for.
    n_samples : int
        Monte Carlo samples per initial heading.
    """

    eta: np.ndarray
    speed: float
    n_headings: int
    turn_steps: int
    n_samples: int

    @property
    def radius(self) -> int:
        return (self.eta.shape[-1] - 1) // 2

    def check(self, model: MotionModel) -> None:
        """Raise ValueError unless the kernel was learned for this model's kinematics."""
        if (self.n_headings, self.turn_steps) != (
            model.n_headings,
            model.turn_steps,
        ) or not np.isclose(self.speed, model.speed, rtol=0, atol=1e-12):
            raise ValueError(
                f'kernel was learned for speed={self.speed}, n_headings={self.n_headings}, '
                f'turn_steps={self.turn_steps}; model has speed={model.speed}, '
                f'n_headings={model.n_headings}, turn_steps={model.turn_steps}'
            )


def learn_transition_kernel(
    model: MotionModel, rng: np.random.Generator, *, n_samples: int = 2000, turn_probs=None
) -> TransitionKernel:
    """Learn ``eta`` offline by Monte Carlo, as section 3.4.2.2 describes.

    For every initial heading ``phi_0``, ``n_samples`` agents start at a uniformly random
    point of one cell (the thesis starts them "at the origin"; with continuous positions the
    cell reached depends on where in its cell the agent is, so we average over it), take one
    random decision (uniform over :data:`TURNS` unless ``turn_probs`` says otherwise) with
    :meth:`MotionModel.step`, and the cell offset and new heading are counted; counts are
    divided by ``n_samples``.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of every random draw (reproducible for a fixed seed).
    n_samples : int
        Samples per initial heading, >= 1 (the thesis used 50).
    turn_probs : (3,) array_like, optional
        Probabilities of the turns ``-1, 0, +1``.
    """
    if not isinstance(model, MotionModel):
        raise ValueError(f'model must be a MotionModel, got {type(model).__name__}')
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f'rng must be a numpy.random.Generator, got {type(rng).__name__}')
    if isinstance(n_samples, (bool, np.bool_)) or int(n_samples) != n_samples or n_samples < 1:
        raise ValueError(f'n_samples must be an integer >= 1, got {n_samples!r}')
    n_samples = int(n_samples)
    p = np.full(3, 1.0 / 3.0) if turn_probs is None else np.asarray(turn_probs, dtype=float)
    if p.shape != (3,) or np.any(p < 0) or not np.isclose(p.sum(), 1.0):
        raise ValueError(f'turn_probs must be 3 probabilities summing to 1, got {turn_probs!r}')
    n_h = model.n_headings
    rad = int(np.ceil(model.speed))
    h0 = np.repeat(np.arange(n_h), n_samples)
    x0 = rng.random(h0.size)
    y0 = rng.random(h0.size)
    turns = np.asarray(TURNS)[rng.choice(3, size=h0.size, p=p)]
    x1, y1, h1 = model.step(x0, y0, h0, turns)
    dcol = np.floor(x1).astype(np.int64)
    drow = np.floor(y1).astype(np.int64)
    eta = np.zeros((n_h, n_h, 2 * rad + 1, 2 * rad + 1))
    np.add.at(eta, (h0, h1, drow + rad, dcol + rad), 1.0)
    eta /= n_samples
    return TransitionKernel(
        readonly(eta, float), float(model.speed), n_h, model.turn_steps, n_samples
    )


def save_kernel(path, kernel: TransitionKernel) -> None:
    """Write a kernel to an ``.npz`` file."""
    np.savez(
        path,
        eta=kernel.eta,
        speed=kernel.speed,
        n_headings=kernel.n_headings,
        turn_steps=kernel.turn_steps,
        n_samples=kernel.n_samples,
    )


def load_kernel(path) -> TransitionKernel:
    """Read a kernel written by :func:`save_kernel`; ValueError if it is malformed."""
    with np.load(path) as f:
        try:
            eta = np.asarray(f['eta'], dtype=float)
            meta = (
                float(f['speed']),
                int(f['n_headings']),
                int(f['turn_steps']),
                int(f['n_samples']),
            )
        except KeyError as exc:
            raise ValueError(f'{path}: not a transition kernel file (missing {exc})') from None
    n_h = meta[1]
    if (
        eta.ndim != 4
        or eta.shape[:2] != (n_h, n_h)
        or eta.shape[2] != eta.shape[3]
        or eta.shape[2] % 2 != 1
    ):
        raise ValueError(f'{path}: eta has shape {eta.shape}, expected (n, n, 2R+1, 2R+1)')
    if np.any(eta < 0) or np.any(np.abs(eta.sum(axis=(1, 2, 3)) - 1.0) > KERNEL_SUM_TOL):
        raise ValueError(f'{path}: eta is not a normalised probability kernel')
    return TransitionKernel(readonly(eta, float), *meta)
