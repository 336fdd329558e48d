"""Recall (``/mission/recall``): the chapter 3 team flies back to its start positions.

The agents fly at constant speed and turn by at most ``phi`` per step (thesis 3.4.1.2), so
"return to base" cannot be a straight line and a stop.  On a recall the simulator replaces
every agent's planner by a greedy steering rule built from the mission's own
:class:`~coopsearch_agent.core.search.motion.MotionModel` (the planner's kinematics):

* **Steering.**  At each step an agent takes the turn of
  :data:`~coopsearch_agent.core.search.motion.TURNS` whose end point, after the move and the
  simulator's clip into the grid, is closest (Euclidean, in cells) to its start position.
  Turns whose distances lie within :data:`HOME_TIE_CELLS` of the best are tied and go, in
  this order, to straight (0), counter-clockwise (+1), clockwise (-1): a start dead astern
  (two mirror-image turns, equal up to rounding) is then turned to the same side on every
  machine.
* **Arrival.**  An agent within one step of its start (``speed`` cells, plus
  :data:`ARRIVAL_TOL_CELLS` of rounding) has arrived: it lands where it is and neither moves
  nor senses for the rest of the recall.  Landing, not hovering: a constant-speed agent
  cannot stop in the air, and circling its base would only add flight for no purpose.
* **End.**  The recall ends when every live agent has landed, or after
  :func:`recall_step_limit` steps, whichever comes first.  The bound is needed: a start that
  lies inside an agent's turning circle (a large turning radius ``speed / (2 sin(phi / 2))``
  against a short step) can be circled for ever by the greedy rule.  The agents still away
  at the bound are named by the simulator (:meth:`MissionSim.away`); the positions are in
  ``steps.csv`` either way.  With the demo's kinematics (3 cells a step, 45 degree turns on a
  40 x 40 grid) 98 % of agents land from uniformly random positions, headings and starts, all
  of them within 18 steps (2000 cases; ``test_recall.py`` checks at least 97 % of 1000), and
  the bound is 35 steps.

Nothing here reads a clock or draws a random number: the flight home is a function of the
positions at the recall.
"""

from __future__ import annotations

import numpy as np

# recall_step_limit lives with the motion model, so that an agent can bound the steps of a
# mission without the simulator (re-exported here, where the recall is flown)
from coopsearch_agent.core.search.motion import MotionModel, recall_step_limit  # noqa: F401

#: Turns in the order ties are broken (see the module docstring).
HOME_TURN_ORDER = (0, 1, -1)
#: Distances to the start [cells] closer than this are tied: far above the ~1e-15 rounding of
#: mirror-image moves, far below any real difference on grids of at most millions of cells.
HOME_TIE_CELLS = 1e-9
#: Rounding allowance of the arrival test [cells] (an end point exactly one step away lands).
ARRIVAL_TOL_CELLS = 1e-9


def _check_poses(x, y, heading_index, home_x, home_y) -> tuple:
    """Coerce to (N,) arrays (floats, integer headings) and check shapes and finiteness."""
    named = {'x': x, 'y': y, 'home_x': home_x, 'home_y': home_y}
    out = {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in named.items()}
    h = np.atleast_1d(np.asarray(heading_index))
    if h.size == 0:
        h = h.astype(np.int64)  # an empty team: [] has no integer dtype
    n = out['x'].shape
    for name, a in (*out.items(), ('heading_index', h)):
        if a.ndim != 1 or a.shape != n:
            raise ValueError(f'{name} must be a (N,) array like x {n}, got shape {a.shape}')
    for name, a in out.items():
        if not np.all(np.isfinite(a)):
            raise ValueError(f'{name} must be finite [cells], got {a}')
    if not np.issubdtype(h.dtype, np.integer):
        raise ValueError(f'heading_index must be integers, got {h}')
    return out['x'], out['y'], h, out['home_x'], out['home_y']


def home_turns(motion: MotionModel, x, y, heading_index, home_x, home_y) -> np.ndarray:
    """Every agent's turn towards its start (the steering rule of the module docstring).

    Parameters
    ----------
    motion : MotionModel
        The mission's kinematics.
    x, y : (N,) array_like
        Positions [cells], frame ``map`` in grid units.
    heading_index : (N,) array_like of int
        Headings (index ``h``: angle ``h * 2 pi / n_headings`` from +x).
    home_x, home_y : (N,) array_like
        The start positions [cells].

    Returns
    -------
    (N,) int64 ndarray
        Turns in {-1, 0, +1}.
    """
    x, y, h, hx, hy = _check_poses(x, y, heading_index, home_x, home_y)
    return _home_turns(motion, x, y, h, hx, hy)


def _home_turns(motion, x, y, h, hx, hy) -> np.ndarray:
    turns = np.asarray(HOME_TURN_ORDER, dtype=np.int64)
    # (N, 3) end points of every turn, then the simulator's clip of each
    x1, y1, _ = motion.step(x[:, None], y[:, None], h[:, None], turns[None, :])
    ends = [[motion.clip(a, b) for a, b in zip(ra, rb)] for ra, rb in zip(x1, y1)]
    ends = np.asarray(ends, dtype=float).reshape(len(x), len(turns), 2)
    dist = np.hypot(ends[..., 0] - hx[:, None], ends[..., 1] - hy[:, None])
    # the first turn in HOME_TURN_ORDER within the tie band of the best
    best = dist.min(axis=1, keepdims=True)
    first = np.argmax(dist <= best + HOME_TIE_CELLS, axis=1)
    return turns[first]


def arrived(motion: MotionModel, x, y, home_x, home_y) -> np.ndarray:
    """``(N,) bool``: which agents are within one step (``speed`` cells, + the rounding
    allowance :data:`ARRIVAL_TOL_CELLS`) of their start."""
    headings = np.zeros(np.size(x), dtype=np.int64)
    x, y, _, hx, hy = _check_poses(x, y, headings, home_x, home_y)
    return _arrived(motion, x, y, hx, hy)


def _arrived(motion, x, y, hx, hy) -> np.ndarray:
    return np.hypot(x - hx, y - hy) <= motion.speed + ARRIVAL_TOL_CELLS


def fly_home(motion: MotionModel, x, y, heading_index, home_x, home_y, landed) -> tuple:
    """One step of the flight home: the agents not yet landed take their :func:`home_turns`
    turn and fly one step (clipped into the grid, as the simulator moves every agent); those
    then within one step of their start land; landed agents stay where they are.

    Parameters
    ----------
    motion, x, y, heading_index, home_x, home_y
        As :func:`home_turns` ((N,) arrays, [cells]).
    landed : (N,) array_like of bool
        The agents that have already landed.

    Returns
    -------
    (x, y, heading_index, landed) : tuple of (N,) ndarrays
        Float positions [cells], int64 headings and the bool landed flags after the step.
    """
    x, y, h, hx, hy = _check_poses(x, y, heading_index, home_x, home_y)
    landed = np.atleast_1d(np.asarray(landed))
    if landed.dtype != bool or landed.shape != x.shape:
        raise ValueError(f'landed must be a (N,) bool array like x {x.shape}, got {landed!r}')
    turns = _home_turns(motion, x, y, h, hx, hy)
    x1, y1, h1 = motion.step(x, y, h, turns)
    ends = np.asarray([motion.clip(a, b) for a, b in zip(x1, y1)], dtype=float).reshape(-1, 2)
    moving = ~landed
    x_out = np.where(moving, ends[:, 0], x)
    y_out = np.where(moving, ends[:, 1], y)
    h_out = np.where(moving, h1, h).astype(np.int64)
    return x_out, y_out, h_out, landed | _arrived(motion, x_out, y_out, hx, hy)
