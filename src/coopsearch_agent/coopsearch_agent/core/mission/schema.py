"""The mission file's schema: a plain dict validated into frozen pydantic models.

Keys use the thesis's names where it has them (``gamma``, ``epsilon``, ``T``,
``K``, ``alpha``, ``beta``, ``mu``, ``phi_deg``).  Every error is one
:class:`MissionError` that names the key path and the allowed range,
``sensor.gamma: must be in [0.5, 1], got 0.2``; pydantic's own messages never
reach the user.  This module is ROS-free and YAML-free: the tools load YAML and
hand the dict over.

One model per section of the file, each frozen and refusing unknown keys.  A
section's ranges are ``Field`` bounds (``gt``/``ge``/``lt``/``le``) and its
choices ``Literal`` types, so the error text is derived from the model itself.
A new section (say ``coverage`` for chapter 4) is one :class:`Section`
subclass with its fields and one field on :class:`Mission`; checks that span
sections go into :func:`_check_consistency`.

The scalar types below keep the file strict the way YAML users expect: an
integer key takes ``3`` or ``3.0`` but not ``3.5``, ``true`` or ``'3'``; a
number key takes any finite int or float but not a bool; grid cells
(``targets.regions``, ``targets.positions``) are integers, never floats.

Copy a mission with changes through :func:`replace`, which validates the result
like :func:`parse_mission` (``model_copy(update=...)`` would skip validation).
"""

from __future__ import annotations

import math
import typing
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    model_validator,
)

from coopsearch_agent.core.belief.base import CATEGORICAL, KNOWN_NUMBER, SINGLE_CELL
from coopsearch_agent.core.region import Region


class MissionError(ValueError):
    """A mission file is invalid; the message names the key and the allowed values."""


#: Tolerance on a confusion-matrix row summing to 1 (rows typed as decimals in YAML).
ROW_SUM_ATOL = 1e-9


class _Invalid(ValueError):
    """What this module's validators raise inside pydantic: the text after the key path, and
    ``at``, a suffix of the path (``[2]`` for a row of a matrix checked as a whole)."""

    def __init__(self, message: str, at: str = ''):
        super().__init__(message)
        self.at = at


def _fail(message: str, got: str, at: str = '') -> _Invalid:
    return _Invalid(f'{message}, got {got}', at)


# ---- scalars: the type check of each key, before pydantic's range and choice checks ----


def _integer(value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, float) and value.is_integer():
            return int(value)
        raise _fail('expected an integer', repr(value))
    return int(value)


def _number(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
        raise _fail('expected a number', repr(value))
    value = float(value)
    if not math.isfinite(value):
        raise _fail('expected a finite number', repr(value))
    return value


def _boolean(value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise _fail('expected true or false', repr(value))
    return bool(value)


def _string(value) -> str:
    if not isinstance(value, str):
        raise _fail('expected a string', repr(value))
    return value


Int = Annotated[int, BeforeValidator(_integer)]
Float = Annotated[float, BeforeValidator(_number)]
Bool = Annotated[bool, BeforeValidator(_boolean)]
Str = Annotated[str, BeforeValidator(_string)]


def _choice(*options) -> object:
    """A ``Literal`` of ``options`` behind the scalar type check of their type."""
    check = _integer if isinstance(options[0], int) else _string
    return Annotated[Literal[options], BeforeValidator(check)]


# ---- lists: cells, poses, target types, the confusion matrix ----


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_finite(v) -> bool:
    return (
        isinstance(v, (int, float, np.number))
        and not isinstance(v, (bool, np.bool_))
        and math.isfinite(v)
    )


def _rows(names: tuple[str, ...]):
    """The check of a whole list of rows: a list (or tuple), possibly empty."""
    layout = f'[{", ".join(names)}]'

    def check(value):
        if not isinstance(value, (list, tuple)):
            raise _fail(f'expected a list of {layout} entries', repr(value))
        return tuple(value)

    return check


def _cell_row(names: tuple[str, ...]):
    """The check of one row of integer cells, e.g. a region ``[col0, row0, n_cols, n_rows]``."""
    layout = f'[{", ".join(names)}]'

    def check(row):
        if not isinstance(row, (list, tuple)) or len(row) != len(names):
            raise _fail(f'expected a list of {len(names)} integers {layout}', repr(row))
        if not all(_is_int(v) for v in row):
            # a float would be truncated to some other cell than the one the file meant
            raise _fail(f'cells must be integers {layout}', repr(row))
        return tuple(int(v) for v in row)

    return check


_POSE = ('x', 'y', 'heading_index')


def _pose(row) -> tuple[float, float, int]:
    """``[x, y, heading_index]`` [cells]: finite position, integer heading (``2.0`` is 2)."""
    if not isinstance(row, (list, tuple)) or len(row) != 3:
        raise _fail('expected a list of 3 numbers [x, y, heading_index]', repr(row))
    if not all(_is_finite(v) for v in row):
        raise _fail('expected finite numbers [x, y, heading_index]', repr(row))
    x, y, h = row
    if h != int(h):
        raise _fail('heading index must be an integer', repr(h))
    return float(x), float(y), int(h)


def _outage(row) -> tuple[int, int, tuple[int, ...]]:
    """``[first_step, last_step, [agent ids]]``: integers, ``0 <= first <= last``, a non-empty
    group of distinct ids (their range is checked against ``agents.count`` with the mission)."""
    if not isinstance(row, (list, tuple)) or len(row) != 3:
        raise _fail('expected [first_step, last_step, [agent ids]]', repr(row))
    first, last, group = row
    if not (_is_int(first) and _is_int(last) and 0 <= first <= last):
        raise _fail('expected integer steps 0 <= first_step <= last_step', repr(row))
    if (
        not isinstance(group, (list, tuple))
        or not group
        or not all(_is_int(j) for j in group)
        or len(set(group)) != len(group)
    ):
        raise _fail('expected a non-empty list of distinct agent ids', repr(group))
    return int(first), int(last), tuple(int(j) for j in group)


def _outages(value) -> tuple:
    if not isinstance(value, (list, tuple)):
        raise _fail('expected a list of [first_step, last_step, [agent ids]]', repr(value))
    out = []
    for i, row in enumerate(value):
        try:
            out.append(_outage(row))
        except _Invalid as exc:
            raise _Invalid(str(exc), f'[{i}]') from None
    return tuple(out)


def _int_list(value) -> tuple[int, ...]:
    if not isinstance(value, (list, tuple)) or not all(_is_int(v) for v in value):
        raise _fail('expected a list of integers', repr(value))
    return tuple(int(v) for v in value)


def _matrix(value) -> tuple[tuple[float, ...], ...]:
    if isinstance(value, (list, tuple)) and not value:
        return ()  # not given: the sensor is not categorical
    if not isinstance(value, (list, tuple)):
        raise _fail('expected a square list of lists of probabilities', repr(value))
    rows = []
    for i, row in enumerate(value):
        if (
            not isinstance(row, (list, tuple))
            or len(row) != len(value)
            or not all(_is_finite(v) and 0 <= v <= 1 for v in row)
        ):
            raise _fail(f'expected {len(value)} probabilities in [0, 1]', repr(row), f'[{i}]')
        if abs(sum(row) - 1.0) > ROW_SUM_ATOL:
            raise _fail('a row of the confusion matrix must sum to 1', f'{sum(row):.6g}', f'[{i}]')
        rows.append(tuple(float(v) for v in row))
    return tuple(rows)


_REGION = ('col0', 'row0', 'n_cols', 'n_rows')
_CELL = ('col', 'row')
Regions = Annotated[
    tuple[Annotated[Region, BeforeValidator(_cell_row(_REGION))], ...],
    BeforeValidator(_rows(_REGION)),
]
Cells = Annotated[
    tuple[Annotated[tuple[int, int], BeforeValidator(_cell_row(_CELL))], ...],
    BeforeValidator(_rows(_CELL)),
]
Poses = Annotated[
    tuple[Annotated[tuple[float, float, int], BeforeValidator(_pose)], ...],
    BeforeValidator(_rows(_POSE)),
]
IntList = Annotated[tuple[int, ...], BeforeValidator(_int_list)]
Outages = Annotated[tuple, BeforeValidator(_outages)]
Matrix = Annotated[tuple[tuple[float, ...], ...], BeforeValidator(_matrix)]


# ---- the sections ----

_FROZEN = ConfigDict(frozen=True, extra='forbid')


class Section(BaseModel):
    """One section of the mission file: frozen, unknown keys refused, ``null`` = all defaults."""

    model_config = _FROZEN

    @model_validator(mode='before')
    @classmethod
    def _mapping(cls, data):
        if data is None:
            return {}
        if not isinstance(data, (dict, BaseModel)):
            raise _fail('expected a mapping', type(data).__name__)
        return data


class GridConfig(Section):
    width: Int = Field(40, ge=1, le=100000)  # [cells]
    height: Int = Field(40, ge=1, le=100000)  # [cells]
    resolution_m: Float = Field(1.0, gt=0)  # [m/cell] for poses published in the `map` frame


class TargetsConfig(Section):
    count: Int = Field(3, ge=0, le=64)  # number of real targets
    region_size: Int = Field(10, ge=1, le=100000)  # side of each random square region [cells]
    # explicit regions ([col0, row0, n_cols, n_rows], ...); drawn from the seed if empty
    regions: Regions = ()
    # explicit true cells ([col, row], ...); drawn uniformly in the regions if empty
    positions: Cells = ()
    # target type (1..m) of each target, for categorical sensors; default 1, 2, ...
    types: IntList = ()
    prior_mass: Float = Field(1.0, gt=0, le=1)  # prior probability that each target exists
    virtual: Bool = True  # add the thesis's virtual target over the whole terrain
    virtual_mass: Float = Field(1.0, gt=0, le=1)  # its prior mass


class AgentsConfig(Section):
    count: Int = Field(3, ge=1, le=64)
    # ([x, y, heading_index], ...) [cells]; spread along the south edge if empty
    start: Poses = ()
    speed: Float = Field(3.0, gt=0)  # [cells/step]
    phi_deg: Float = Field(45.0, gt=0, lt=180)  # turn per action [deg]; k * 360 / n_headings
    n_headings: Int = Field(8, ge=3, le=360)
    # the step each agent joins the mission at (late joiners; beyond the thesis): before it the
    # agent neither moves nor senses nor talks; [] = every agent from step 0
    join_steps: IntList = ()


class SensorConfig(Section):
    # 'bernoulli', 'range' (2-3, 2-4) or 'categorical' (2-12, 2-13)
    model: _choice('bernoulli', 'range', 'categorical') = 'bernoulli'
    gamma: Float = Field(0.9, ge=0.5, le=1)  # true-positive rate (peak value for 'range')
    epsilon: Float = Field(0.05, ge=0, le=0.5)  # false-positive rate (bottom value for 'range')
    range_m: Float = Field(0.0, ge=0)  # sensing range [m] of 'range', 'categorical' (0: constant)
    # 'categorical': (m+1)x(m+1) P(reported class | true class), class 0 = none
    confusion: Matrix = ()
    footprint: Int = Field(2, ge=1, le=64)  # side of the square footprint [cells]


class BeliefConfig(Section):
    scenario: _choice(*range(1, 11)) = 7  # thesis chapter 2 scenario number
    form: _choice('relative', 'full') = 'relative'  # 'relative' (2-25/2-26) or 'full' (2-24)
    threshold: Float = Field(0.9, gt=0.5, lt=1)  # a target is found when its map passes this
    # 'targets' (locate them, 3.3.2) or 'uncertainty' (reduce it, 3.3.1)
    objective: _choice('targets', 'uncertainty') = 'targets'
    mu: Float = Field(0.1, gt=0, lt=1)  # uncertainty reduction rate per look (3-7)
    zeta_region: Float = Field(0.1, ge=0, le=1)  # initial uncertainty inside the regions
    zeta_outside: Float = Field(0.01, ge=0, le=1)  # initial uncertainty elsewhere


class PlannerConfig(Section):
    # 'greedy' (one step) or 'dp' (rolling-horizon dynamic programming)
    kind: _choice('greedy', 'dp') = 'dp'
    T: Int = Field(1, ge=1, le=10)  # horizon [steps]
    cooperation: _choice('none', 'geometric', 'probabilistic', 'full', 'intent', 'joint') = 'none'
    # time discount; the file says `lambda` (the thesis's name, a Python keyword)
    lam: Float = Field(1.0, alias='lambda', gt=0, le=1)
    K: Float = Field(0.25, ge=0)  # geometric discount gain
    alpha: Float = Field(0.0, ge=0)  # arc-angle growth (3-13)
    beta: Float = Field(0.5, gt=0)  # beta_tau (3-15)
    K_intent: Float = Field(1.0, ge=0)  # discount per planned look of a teammate (intent)
    # Monte Carlo samples per heading for the probabilistic kernel
    kernel_samples: Int = Field(2000, ge=1, le=10**7)
    kernel_file: Str = ''  # a kernel learned offline (coopsearch kernel); '' = learn it
    delay_compensation: _choice('none', 'known', 'estimated') = 'none'
    # 'simultaneous': every agent decides on what it heard by the step's start; 'sequential'
    # (ours, thesis 3.4 read as a loop over agents): in id order, each seeing the decisions its
    # predecessors took this step (their pose, turn and plan, through the channel)
    decision_order: _choice('simultaneous', 'sequential') = 'simultaneous'


class CommsConfig(Section):
    # d [steps]: a message sent at step k is delivered at step k + 1 + d
    delay: Int = Field(0, ge=0, le=1000)
    drop: Float = Field(0.0, ge=0, lt=1)  # probability that a message to one teammate is lost
    range_m: Float = Field(0.0, ge=0)  # communication range [m]; 0 = unlimited
    # anti-entropy (beyond the thesis): each share carries a digest of the readings its sender
    # has fused, and teammates resend, in their next shares, the readings it lacks (lost,
    # out of range, or before a restart): at most `resync_batch` per share
    resync: Bool = True
    resync_batch: Int = Field(64, ge=1, le=100000)
    # steps of readings each agent keeps for resending (0 = the whole mission)
    resync_window: Int = Field(0, ge=0, le=10**9)
    # scripted radio partitions (fault injection): [[first_step, last_step, [agent ids]], ...]:
    # a share sent at a step of [first, last] between the group and the rest is lost
    outages: Outages = ()


class RecordConfig(Section):
    # publish a BeliefMap snapshot every this many steps (0 = never)
    belief_every: Int = Field(5, ge=0, le=100000)
    # the snapshots' values: 'single' (float32) or 'double' (float64, for exact comparisons)
    belief_precision: _choice('single', 'double') = 'single'


class TimingConfig(Section):
    mode: _choice('lockstep', 'realtime') = 'lockstep'  # 'lockstep' is deterministic
    rate_hz: Float = Field(5.0, gt=0, le=1000)  # step rate in realtime mode
    dt_s: Float = Field(1.0, gt=0)  # simulated seconds per step (/clock)
    # lockstep: when the simulator declares an agent failed. 'liveliness': when no process has
    # been alive behind its action topic (DDS liveliness, asserted by the middleware's own
    # threads whatever the planner does) for liveliness_lease_s: a slow agent never fails, so
    # the results do not depend on the machine's speed. 'silence': when it has not answered a
    # step for agent_timeout_s (a slow decision fails it)
    failure: _choice('liveliness', 'silence') = 'liveliness'
    liveliness_lease_s: Float = Field(2.0, gt=0, le=3600)
    agent_timeout_s: Float = Field(30.0, gt=0)  # 'silence': an agent silent this long fails
    start_timeout_s: Float = Field(120.0, gt=0)  # give up if the team has not come up by then


def _kinds(value) -> tuple[str, ...]:
    if not isinstance(value, (list, tuple)) or not all(
        v in ('double_integrator', 'unicycle') for v in value
    ):
        raise _fail("expected a list of 'double_integrator' or 'unicycle'", repr(value))
    return tuple(value)


def _points(value) -> tuple[tuple[float, float], ...]:
    if not isinstance(value, (list, tuple)):
        raise _fail('expected a list of [x_m, y_m] points', repr(value))
    out = []
    for i, row in enumerate(value):
        if not isinstance(row, (list, tuple)) or len(row) != 2 or not all(map(_is_finite, row)):
            raise _fail('expected finite [x_m, y_m]', repr(row), f'[{i}]')
        out.append((float(row[0]), float(row[1])))
    return tuple(out)


Kinds = Annotated[tuple[str, ...], BeforeValidator(_kinds)]
Points = Annotated[tuple[tuple[float, float], ...], BeforeValidator(_points)]


class WmrConfig(Section):
    """The wheeled robots' DFL compensator (4-16)* (O4-10: QBot limits are not in the thesis)."""

    xi0: Float = Field(0.05, gt=0)  # initial xi (= v) [m/s]; non-zero: (4-16) divides by it
    xi_min: Float = Field(0.02, gt=0)  # floor on |xi| in the divisor [m/s], sign kept
    v_max: Float = Field(0.5, gt=0)  # [m/s]
    w_max: Float = Field(3.0, gt=0)  # [rad/s]
    cmd_timeout_s: Float = Field(0.3, gt=0)  # no command this long: stop and reset xi
    substeps: Int = Field(10, ge=1, le=1000)  # xi integration steps per control period


class CoverageConfig(Section):
    """Chapter 4: a service team covering what the search team finds (service_count 0: none)."""

    service_count: Int = Field(0, ge=0, le=256)  # service agents; ids follow the search agents'
    kinds: Kinds = ()  # per service agent: 'double_integrator' (default) or 'unicycle'
    bases: Points = ()  # start positions [m]; default evenly spaced on the border (O4-1)
    k1: Float = Field(1.0, gt=0)  # position gain: k1' = k1 M when normalised (ERRATA 12)
    k2: Float = Field(5.0, gt=0)  # damping gain [1/s]
    normalised: Bool = True  # u = k1'(C - p) - k2 p' (thesis); false: u = k1 M (C - p) - k2 p'
    sigma_m: Float = Field(70.0, gt=0)  # kernel width of (4-15b) [m]
    range_m: Float = Field(0.0, ge=0)  # service-to-service range [m]; 0 = no limit
    range_min_m: Float = Field(0.0, ge=0)  # heterogeneous ranges: R_i ~ U[min, max] per run
    range_max_m: Float = Field(0.0, ge=0)  # (0 = off; O4-6)
    search_start_s: Float = Field(100.0, ge=0)  # the search team's first decision (O4-3)
    decision_period_s: Float = Field(5.0, gt=0)  # between search decisions (L1618)
    dt_s: Float = Field(0.1, gt=0)  # control period (L1606)
    duration_s: Float = Field(240.0, gt=0)  # mission end
    metrics_period_s: Float = Field(1.0, gt=0)  # true H and found targets logged this often
    wmr: WmrConfig = Field(default_factory=WmrConfig)


class HexConfig(Section):
    """Chapter 5: one team searching and covering a hex grid (limited turn-rate Voronoi).

    The grid is ``grid.width`` x ``grid.height`` hex cells (odd-r offset, centre spacing 1 cell
    = ``grid.resolution_m``); ``agents.count`` agents start at their bases; ``targets.count``
    targets, uniform over the free non-base cells unless ``targets.positions`` are given;
    ``sensor.gamma`` / ``sensor.epsilon`` rate the one-cell sensor; ``planner.T`` and
    ``planner.lambda`` are the DP's horizon and discount; ``belief.threshold`` the (strict,
    E47) found threshold.  Every open choice O5-n of the spec is a key here.
    """

    enabled: Bool = False  # true: this is a chapter 5 mission
    action_model: _choice('A', 'B') = 'A'  # A: F, L, R (1, 0.5, 0.5); B: F, LF, RF (O5-5)
    # obstacle truth: 'open' (none inside), 'scattered', 'rooms' or 'cells' (only `obstacles`)
    structure: _choice('open', 'scattered', 'rooms', 'cells') = 'open'
    obstacles: Cells = ()  # extra obstacle cells [[col, row], ...]
    obstacle_fraction: Float = Field(0.1, ge=0, lt=0.5)  # of the cells, for 'scattered'
    structure_seed: Int = Field(0, ge=0, le=2**32 - 1)  # fixed across runs (O5-2)
    bases: Cells = ()  # one per agent [[col, row], ...]; default adjacent cells in a corner
    zeta0: Float = Field(1.0, gt=0)  # initial uncertainty (L1948)
    mu: Float = Field(0.5, gt=0, lt=1)  # uncertainty kept per visited step (5-1)
    eta: Float = Field(1.01, ge=1, le=2)  # uncertainty growth per unvisited step (5-1)
    sigma: Float = Field(4.0, gt=0)  # coverage kernel width (5-2) [cells]
    w_e: Float = Field(0.9, ge=0)  # DP weight of exploration (L1962)
    w_c: Float = Field(0.1, ge=0)  # DP weight of coverage (L1962)
    # 'printed': g_c of (5-4) as printed; 'normalised': g_c / M_V (E31, O5-8)
    coverage_term: _choice('printed', 'normalised') = 'normalised'
    vor_w_e: Float = Field(0.0, ge=0)  # uncertainty weight of the partition's edges (5-12)
    vor_w_f: Float = Field(1.0, ge=0)  # fuel weight of the partition's edges (5-12), O5-6
    ties: _choice('lowest_id', 'highest_id') = 'lowest_id'  # partition ties (O5-7)
    # limited-range partition: cells reachable in <= this many actions (E33, O5-4); 0 = none
    region_actions: Int = Field(4, ge=0, le=1000)
    fuel: Float = Field(150.0, gt=0)  # initial (and refuelled) fuel (L1956)
    refuelling: Bool = True  # false: no REFUEL mode (the thesis's fuel 1000 runs)
    mu_f: Float = Field(1.2, ge=1)  # safety factor on the way home (L1956)
    refuel_steps: Int = Field(5, ge=1, le=1000)  # steps at the base to refuel (L1956)
    # d~ of the fuel rule: 'exact' reverse Dijkstra on the known map, the thesis's 'approximate'
    # geodesic (O5-10), or 'visited': over the cells the team has stood in (beyond the thesis)
    fuel_estimate: _choice('exact', 'approximate', 'visited') = 'visited'
    comm_range: Float = Field(0.0, ge=0)  # radio range [cells, Euclidean]; 0 = unlimited
    # the range in the DP (5-6): 'none'; 'all': every teammate in range after the simultaneous
    # move (beyond the thesis: of each pair the agent later in hex.ties order moves only to
    # cells one move inside R); 'all_printed': every teammate within R of each planned cell,
    # as printed (pairs can step apart); 'any': one teammate in range (a relay)
    comm_constraint: _choice('none', 'all', 'all_printed', 'any') = 'none'
    refuel_cost: Float = Field(1.0e6, gt=0)  # a refuelling agent's off-path edge cost (L1902)


#: The braking governor's largest braking rate as a share of u_max: 1/2 (one pair can always
#: brake when a <= u_max / 2) less 1/8 for the teammates' differenced velocities (error up to
#: u_max dt / 2 on the closing speed; coopsearch_agent.core.vorsearch.collision.braking_limits).
BRAKE_SHARE = 0.375


class VorSearchConfig(Section):
    """Chapter 6: Voronoi-based continuous search with limited-range sensors (spec 3).

    The domain ``Q = [0, width_m] x [0, height_m]`` is a grid of ``cell_m`` squares (the cell
    integrals of L2309); ``agents.count`` agents start per ``starts`` (O6-5) at rest (O6-10),
    each a double integrator or, per ``kinds``, a wheeled robot (unicycle) driven through the
    DFL compensator (4-16)* of chapter 4 with the limits ``wmr`` (a ``wmr_node`` per robot in a
    launch).  The open choices O6-1, O6-3 .. O6-6 and O6-8 of the spec are keys here; O6-2 (E
    as a cell sum), O6-7 (clamp at the walls), O6-9 (the collision clip) and O6-10 (sense
    before control) are fixed as the spec recommends.
    """

    enabled: Bool = False  # true: this is a chapter 6 mission
    width_m: Float = Field(10.0, gt=0)  # domain side along x [m] (L2311)
    height_m: Float = Field(10.0, gt=0)  # domain side along y [m] (L2311)
    cell_m: Float = Field(0.1, gt=0)  # cell side [m]: 100 x 100 cells (L2311)
    r_o_m: Float = Field(0.5, gt=0)  # safety radius r_o [m] (L2311)
    r_gamma_m: Float = Field(1.0, gt=0)  # sensing radius r_gamma [m] (L2311)
    # r_gamma' of U_ij in (6-35), in (r_o, r_gamma] (L2266); 0 = r_gamma
    r_gamma_prime_m: Float = Field(0.0, ge=0)
    gamma0: Float = Field(0.9, gt=0.5, le=1)  # sensor rate at the agent (6-1), mu0 = 0.8 /m^2
    phi_star: Float = Field(0.1, ge=0)  # accepted uncertainty per cell (6-23) (L2313)
    k_c: Float = Field(0.5, gt=0)  # (6-34) gain on M' (p - C') [1/(s^2 phi m^2)] (L2313)
    k_p: Float = Field(2.5, gt=0)  # (6-34) damping [1/s]
    k_u: Float = Field(0.5, ge=0)  # (6-34) gain on the potential [m^2/s^2]; 0: point masses
    k_c_prime: Float = Field(0.5, gt=0)  # (6-35) gain on (p - q*) [1/s^2] (E42)
    k_p_prime: Float = Field(2.5, gt=0)  # (6-35) damping [1/s]
    k_u_prime: Float = Field(0.5, ge=0)  # (6-35) gain on the potential [m^2/s^2]
    u_max: Float = Field(0.5, gt=0)  # |u| bound [m/s^2], the vector is scaled (L2361)
    mass_scale: Float = Field(10.0, gt=0)  # M' = mass_scale sum phi A_c (O6-1, E44)
    u_tol: Float = Field(0.01, gt=0)  # |u| below this counts as u = 0 [m/s^2] (O6-4)
    v_tol: Float = Field(0.01, gt=0)  # |v| below this counts as stopped [m/s] (O6-4)
    e_tol: Float = Field(0.0, ge=0)  # e below this counts as 0 [phi m^2] (O6-4)
    latch: Bool = True  # the latched switch of spec 3.3; false: as printed (E41)
    conflict: _choice('random', 'priority') = 'random'  # conflict resolution (O6-6)
    # beyond the thesis: 'brake' keeps every agent's closing speed within what it can stop in
    # half the gap (the braking governor, docs/models.md); 'none': the thesis's law alone
    safety: _choice('none', 'brake') = 'none'
    brake_mps2: Float = Field(0.0, ge=0)  # the governor's braking a [m/s^2]; 0 = 3 u_max / 8
    brake_margin_m: Float = Field(0.05, ge=0)  # gap it keeps beyond 2 r_o [m]
    # prior: 'uniform' (scenario 1) or 'gaussians' (scenario 2, O6-3)
    scenario: _choice('uniform', 'gaussians') = 'uniform'
    sigma_m: Float = Field(1.5, gt=0)  # width of the scenario 2 Gaussians [m] (L2357)
    n_centres: Int = Field(3, ge=1, le=1000)  # scenario 2 centres, uniform in Q (O6-3)
    total: Float = Field(10000.0, gt=0)  # sum of phi over the cells, both scenarios (L2315)
    # 'random' (pairs > 2 r_o), 'corner' (1.1 m grid) or 'corner_spaced' (>= 2 r_gamma), O6-5
    starts: _choice('random', 'corner', 'corner_spaced') = 'random'
    corner_m: Float = Field(0.5, ge=0)  # first corner start at (corner_m, corner_m) [m]
    corner_spacing_m: Float = Field(1.1, gt=0)  # 'corner': grid spacing [m], > 2 r_o
    spaced_spacing_m: Float = Field(2.2, gt=0)  # 'corner_spaced': along the walls, >= 2 r_gamma
    cap_s: Float = Field(400.0, gt=0)  # mission cap [s]; the run stops earlier at E = 0 (O6-8)
    dt_s: Float = Field(0.1, gt=0)  # control and scan period [s] (L2309, L2313)
    kinds: Kinds = ()  # per agent: 'double_integrator' (default) or 'unicycle' (issue 10)
    wmr: WmrConfig = Field(default_factory=WmrConfig)  # the unicycles' DFL compensator


class Mission(BaseModel):
    """A whole, consistent mission; build it with :func:`parse_mission` or :func:`replace`."""

    model_config = _FROZEN

    name: Str = 'mission'
    seed: Int = Field(0, ge=0, le=2**32 - 1)
    steps: Int = Field(100, ge=1, le=100000)  # step limit
    grid: GridConfig = Field(default_factory=GridConfig)
    targets: TargetsConfig = Field(default_factory=TargetsConfig)
    agents: AgentsConfig = Field(default_factory=AgentsConfig)
    sensor: SensorConfig = Field(default_factory=SensorConfig)
    belief: BeliefConfig = Field(default_factory=BeliefConfig)
    planner: PlannerConfig = Field(default_factory=PlannerConfig)
    comms: CommsConfig = Field(default_factory=CommsConfig)
    record: RecordConfig = Field(default_factory=RecordConfig)
    timing: TimingConfig = Field(default_factory=TimingConfig)
    coverage: CoverageConfig = Field(default_factory=CoverageConfig)
    hex: HexConfig = Field(default_factory=HexConfig)
    vorsearch: VorSearchConfig = Field(default_factory=VorSearchConfig)

    @model_validator(mode='after')
    def _consistent(self) -> Mission:
        _check_consistency(self)
        return self

    @property
    def turn_steps(self) -> int:
        """Heading steps per turn action (``phi_deg`` in units of ``360 / n_headings``)."""
        return int(round(self.agents.phi_deg * self.agents.n_headings / 360.0))

    @property
    def n_maps(self) -> int:
        return self.targets.count + (1 if self.targets.virtual else 0)


# ---- entry points ----


def parse_mission(raw: dict) -> Mission:
    """Validate a mission dict (as loaded from YAML) and return a :class:`Mission`.

    Raises
    ------
    MissionError
        Naming the offending key and its allowed range; nothing is started.
    """
    if not isinstance(raw, dict):
        raise MissionError(
            f'mission: expected a mapping at the top level, got {type(raw).__name__}'
        )
    return _validate(raw, by_name=False)


def replace(m: Mission, /, **changes) -> Mission:
    """A copy of ``m`` with ``changes``, validated like :func:`parse_mission`.

    A top-level key takes its new value (``seed=4``); a section takes a section model or a dict
    of the fields to change, by Python name (``planner={'T': 3, 'lam': 0.9}``).

    Raises
    ------
    MissionError
        When the copy would be invalid, naming the key as :func:`parse_mission` does.
    """
    data = dict(m)
    for key, change in changes.items():
        if key not in Mission.model_fields:
            raise MissionError(f'{key}: unknown key; allowed keys are {_keys(Mission)}')
        current = data[key]
        if isinstance(current, Section) and isinstance(change, dict):
            # the file's name for a key (`lambda`) is accepted too, as its Python name
            names = {f.alias: n for n, f in type(current).model_fields.items() if f.alias}
            change = {**dict(current), **{names.get(k, k): v for k, v in change.items()}}
        data[key] = change
    return _validate(data, by_name=True)


def to_dict(m: Mission) -> dict:
    """The mission as plain YAML-ready data (the inverse of :func:`parse_mission`).  Sections of
    a chapter the mission is not (no service team, no hex grid, no chapter 6) are left out."""
    exclude = set()
    if m.coverage.service_count == 0:
        exclude.add('coverage')
    if not m.hex.enabled:
        exclude.add('hex')
    if not m.vorsearch.enabled:
        exclude.add('vorsearch')
    return m.model_dump(mode='json', by_alias=True, exclude=exclude or None)


def _validate(data: dict, by_name: bool) -> Mission:
    try:
        return Mission.model_validate(data, by_alias=True, by_name=by_name)
    except ValidationError as exc:
        # pydantic lists every error in its own words; the user gets the first one in ours
        raise _mission_error(exc.errors(include_url=False)[0]) from None


# ---- pydantic's errors in the house format ----


def _keys(model: type[BaseModel]) -> list[str]:
    """The keys the file may use in ``model``: aliases where they are set."""
    return sorted(f.alias or name for name, f in model.model_fields.items())


def _field(loc: tuple) -> tuple[type[BaseModel], object]:
    """The model that holds the key at ``loc`` and that key's ``FieldInfo`` (None if unknown)."""
    model, info = Mission, None
    for part in loc:
        if not isinstance(part, str):
            break  # an index into a list: the field is the list's
        fields = model.model_fields
        info = next((f for n, f in fields.items() if part in (n, f.alias)), None)
        if info is None:
            break
        if isinstance(info.annotation, type) and issubclass(info.annotation, BaseModel):
            model = info.annotation
    return model, info


def _path(loc: tuple) -> str:
    return ''.join(f'[{p}]' if isinstance(p, int) else f'.{p}' for p in loc).lstrip('.')


def _interval(info) -> str:
    """``[lo, hi)`` from a field's ``Field(ge=, gt=, le=, lt=)`` bounds (``annotated_types``
    objects in its metadata, each with one attribute named for its bound)."""
    lo, hi = '(-inf', 'inf)'
    for c in info.metadata:
        if hasattr(c, 'ge'):
            lo = f'[{c.ge}'
        if hasattr(c, 'gt'):
            lo = f'({c.gt}'
        if hasattr(c, 'le'):
            hi = f'{c.le}]'
        if hasattr(c, 'lt'):
            hi = f'{c.lt})'
    return f'{lo}, {hi}'


_BOUND_ERRORS = ('greater_than', 'greater_than_equal', 'less_than', 'less_than_equal')


def _mission_error(err: dict) -> MissionError:
    kind, loc, ctx, got = err['type'], err['loc'], err.get('ctx') or {}, err['input']
    cause = ctx.get('error') if kind == 'value_error' else None
    if isinstance(cause, MissionError):
        return cause  # a consistency check: its message already names the keys
    path = _path(loc)
    if isinstance(cause, _Invalid):
        return MissionError(f'{path}{cause.at}: {cause}')
    if kind in ('extra_forbidden', 'invalid_key'):  # a key not in the model, or not a string
        model, _ = _field(loc[:-1])
        key = '.'.join(p for p in (_path(loc[:-1]), str(loc[-1])) if p)
        return MissionError(f'{key}: unknown key; allowed keys are {_keys(model)}')
    _, info = _field(loc)
    if kind in _BOUND_ERRORS and info is not None:
        return MissionError(f'{path}: must be in {_interval(info)}, got {got!r}')
    if kind == 'literal_error' and info is not None:
        choices = list(typing.get_args(info.annotation))
        return MissionError(f'{path}: must be one of {choices}, got {got!r}')
    # a check this module does not phrase itself; still name the key, not pydantic's words
    return MissionError(f'{path or "mission"}: invalid value, got {got!r}')


# ---- checks across keys and sections ----


def _check_consistency(m: Mission) -> None:
    g, t, a = m.grid, m.targets, m.agents
    steps_exact = a.phi_deg * a.n_headings / 360.0
    if abs(steps_exact - round(steps_exact)) > 1e-9 or round(steps_exact) < 1:
        raise MissionError(
            f'agents.phi_deg: must be a positive multiple of 360 / agents.n_headings = '
            f'{360.0 / a.n_headings:g}, got {a.phi_deg!r}'
        )
    if t.regions and len(t.regions) != t.count:
        raise MissionError(
            f'targets.regions: {len(t.regions)} regions given for targets.count = {t.count}'
        )
    if t.positions and len(t.positions) != t.count:
        raise MissionError(
            f'targets.positions: {len(t.positions)} positions given for targets.count = {t.count}'
        )
    if not t.regions and t.region_size > min(g.width, g.height):
        raise MissionError(
            f'targets.region_size: must be in [1, {min(g.width, g.height)}] '
            f'(the grid side), got {t.region_size}'
        )
    for i, region in enumerate(t.regions):
        if not region.fits(g.width, g.height):
            raise MissionError(
                f'targets.regions[{i}]: region {list(region)} must lie inside the '
                f'{g.width}x{g.height} grid (col in [0, {g.width}), row in [0, {g.height}))'
            )
    for i, (c, r) in enumerate(t.positions):
        if t.regions and not t.regions[i].contains(c, r):
            raise MissionError(
                f'targets.positions[{i}]: {[c, r]} lies outside its region {list(t.regions[i])}'
            )
    if a.start and len(a.start) != a.count:
        raise MissionError(
            f'agents.start: {len(a.start)} start poses given for agents.count = {a.count}'
        )
    for i, (x, y, h) in enumerate(a.start):
        if not (0 <= x < g.width and 0 <= y < g.height):
            raise MissionError(
                f'agents.start[{i}]: position [{x:g}, {y:g}] must lie in x in [0, {g.width}), '
                f'y in [0, {g.height})'
            )
        if not 0 <= h < a.n_headings:
            raise MissionError(
                f'agents.start[{i}]: heading index must be an integer in [0, {a.n_headings - 1}], '
                f'got {h!r}'
            )
    if m.sensor.footprint > min(g.width, g.height):
        raise MissionError(
            f'sensor.footprint: must be in [1, {min(g.width, g.height)}], got {m.sensor.footprint}'
        )
    if a.join_steps:
        if len(a.join_steps) != a.count:
            raise MissionError(
                f'agents.join_steps: {len(a.join_steps)} given for agents.count = {a.count}'
            )
        for i, k in enumerate(a.join_steps):
            if not 0 <= k < m.steps:
                raise MissionError(
                    f'agents.join_steps[{i}]: must be a step in [0, {m.steps - 1}], got {k}'
                )
        if min(a.join_steps) != 0:
            raise MissionError(
                f'agents.join_steps: at least one agent must start at step 0, got '
                f'{list(a.join_steps)}'
            )
    for i, (_, _, group) in enumerate(m.comms.outages):
        if not all(1 <= j <= a.count for j in group):
            raise MissionError(
                f'comms.outages[{i}]: agent ids must be in [1, {a.count}], got {list(group)}'
            )
    if m.planner.cooperation in ('full', 'joint'):
        if m.comms.delay or m.comms.drop or m.comms.range_m or m.comms.outages:
            raise MissionError(
                f'planner.cooperation: {m.planner.cooperation} cooperation plans from every '
                "teammate's current state; "
                'it needs comms.delay = 0, comms.drop = 0, comms.range_m = 0 and no '
                'comms.outages'
            )
        if m.planner.decision_order == 'sequential':
            raise MissionError(
                f'planner.decision_order: {m.planner.cooperation} cooperation plans the whole '
                "team from one step's states; it needs decision_order = 'simultaneous', got "
                "'sequential'"
            )
        horizon = 1 if m.planner.kind == 'greedy' else m.planner.T
        if m.planner.cooperation == 'joint' and m.agents.count * horizon > 14:
            raise MissionError(
                f'planner.T: joint cooperation expands 3^(agents.count * T) joint paths; '
                f'agents.count * T must be <= 14, got {m.agents.count} * {horizon}'
            )
    _check_scenario(m)
    _check_coverage(m)
    _check_hex(m)
    _check_vorsearch(m)
    s = m.sensor
    if s.model != 'categorical' and not s.gamma > s.epsilon:
        raise MissionError(
            f'sensor.epsilon: a detection must be likelier at a target than elsewhere; must be '
            f'in [0, sensor.gamma = {s.gamma:g}), got {s.epsilon!r}'
        )
    if s.model == 'categorical' and s.confusion:
        c = np.asarray(s.confusion, dtype=float)
        hit, false_alarm = float(np.mean(np.diag(c)[1:])), float(1.0 - c[0, 0])
        if not hit > false_alarm:
            raise MissionError(
                f'sensor.confusion: the mean correct-type rate {hit:g} must exceed the false '
                f'alarm rate 1 - confusion[0][0] = {false_alarm:g} (an uninformative sensor)'
            )
    if m.belief.scenario in KNOWN_NUMBER:
        for i, a in enumerate(m.targets.regions):
            for j in range(i):
                if a.overlaps(m.targets.regions[j]):
                    raise MissionError(
                        f'targets.regions[{i}]: overlaps targets.regions[{j}]; with a known '
                        'number of targets the regions must be disjoint (Remark 2 of 2.2.1.2)'
                    )
    if m.sensor.gamma == 1.0 and m.sensor.epsilon == 0.0:
        raise MissionError(
            'sensor.gamma/sensor.epsilon: a perfect sensor (1, 0) is not supported; use gamma < 1 '
            'or epsilon > 0'
        )


def _check_scenario(m: Mission) -> None:
    sc, s, t = m.belief.scenario, m.sensor, m.targets
    if sc in SINGLE_CELL and s.footprint != 1:
        raise MissionError(
            f'sensor.footprint: scenario {sc} has a single-cell footprint; must be 1, got '
            f'{s.footprint}'
        )
    if sc in CATEGORICAL:
        if s.model != 'categorical':
            raise MissionError(
                f"sensor.model: scenario {sc} has several target types and needs 'categorical', "
                f'got {s.model!r}'
            )
        types = t.types or tuple(range(1, t.count + 1))
        if len(types) != t.count:
            raise MissionError(
                f'targets.types: {len(types)} types given for targets.count = {t.count}'
            )
        n_types = len(s.confusion) - 1
        if n_types < 1 or any(not 1 <= k <= n_types for k in types):
            raise MissionError(
                f'targets.types: each must be in [1, {max(n_types, 1)}] (the confusion matrix has '
                f'{n_types + 1} classes), got {list(types)}'
            )
        if sc in KNOWN_NUMBER and len(set(types)) != len(types):
            raise MissionError(
                f'targets.types: scenario {sc} knows at most one target of each type; '
                f'types must be distinct, got {list(types)}'
            )
        if sc in KNOWN_NUMBER and t.virtual:
            raise MissionError(
                f'targets.virtual: scenario {sc} keeps one map per target type and has no virtual '
                f'target; set it to false'
            )
        for i in range(len(s.confusion)):
            if s.confusion[i][i] < 0.5:
                raise MissionError(
                    f'sensor.confusion[{i}][{i}]: the correct class must be reported with '
                    f'probability in [0.5, 1], got {s.confusion[i][i]}'
                )
    elif s.model == 'categorical':
        raise MissionError(
            f"sensor.model: 'categorical' is for scenarios 4, 5, 9 and 10, not {sc}"
        )
    if s.model == 'range' and s.range_m <= 0:
        raise MissionError("sensor.range_m: a 'range' sensor needs a range in (0, inf) [m]")


def _ticks(value_s: float, dt_s: float) -> bool:
    """True when ``value_s`` is a whole number of control periods (to 1e-9 of one)."""
    k = value_s / dt_s
    return abs(k - round(k)) <= 1e-9


def _check_coverage(m: Mission) -> None:
    c = m.coverage
    if c.service_count == 0:
        return
    if m.belief.scenario not in KNOWN_NUMBER:
        raise MissionError(
            f'belief.scenario: a coverage mission knows its number of targets (L1532); must be '
            f'one of {sorted(KNOWN_NUMBER)}, got {m.belief.scenario}'
        )
    if m.record.belief_every != 1:
        raise MissionError(
            'record.belief_every: the service team gets the search team\'s maps at every '
            f'decision (L1719); must be 1 in a coverage mission, got {m.record.belief_every}'
        )
    for key, n in (('kinds', len(c.kinds)), ('bases', len(c.bases))):
        if n and n != c.service_count:
            raise MissionError(
                f'coverage.{key}: {n} given for coverage.service_count = {c.service_count}'
            )
    w, h = m.grid.width * m.grid.resolution_m, m.grid.height * m.grid.resolution_m
    for i, (x, y) in enumerate(c.bases):
        if not (0 <= x <= w and 0 <= y <= h):
            raise MissionError(
                f'coverage.bases[{i}]: {[x, y]} must lie in the terrain, x in [0, {w:g}], '
                f'y in [0, {h:g}] [m]'
            )
    if c.range_max_m > 0 and not 0 < c.range_min_m <= c.range_max_m:
        raise MissionError(
            f'coverage.range_min_m: heterogeneous ranges need 0 < range_min_m <= range_max_m = '
            f'{c.range_max_m:g}, got {c.range_min_m!r}'
        )
    if c.range_max_m > 0 and c.range_m > 0:
        raise MissionError(
            'coverage.range_m: give one common range or heterogeneous ranges '
            '(range_min_m, range_max_m), not both'
        )
    for key in ('search_start_s', 'decision_period_s', 'duration_s', 'metrics_period_s'):
        value = getattr(c, key)
        if not _ticks(value, c.dt_s):
            raise MissionError(
                f'coverage.{key}: must be a whole number of coverage.dt_s = {c.dt_s:g} s, '
                f'got {value!r}'
            )
    if c.search_start_s > c.duration_s:
        raise MissionError(
            f'coverage.search_start_s: must be in [0, coverage.duration_s = {c.duration_s:g}], '
            f'got {c.search_start_s!r}'
        )
    if c.wmr.xi0 > c.wmr.v_max:
        raise MissionError(
            f'coverage.wmr.xi0: must be in (0, coverage.wmr.v_max = {c.wmr.v_max:g}], '
            f'got {c.wmr.xi0!r}'
        )
    decisions = coverage_decisions(m)
    if m.steps < decisions:
        raise MissionError(
            f'steps: the search team decides {decisions} times between coverage.search_start_s '
            f'and coverage.duration_s; steps must be >= {decisions}, got {m.steps}'
        )


#: A chapter 5 decision enumerates 3^T action sequences.
HEX_MAX_HORIZON = 8


def _check_hex(m: Mission) -> None:
    x = m.hex
    if not x.enabled:
        return
    if m.coverage.service_count:
        raise MissionError(
            'hex.enabled: a chapter 5 mission has no service team; coverage.service_count must '
            f'be 0, got {m.coverage.service_count}'
        )
    fixed = (
        ('sensor.model', m.sensor.model, 'bernoulli'),
        ('sensor.footprint', m.sensor.footprint, 1),
        ('belief.scenario', m.belief.scenario, 1),
        ('planner.kind', m.planner.kind, 'dp'),
    )
    for key, got, want in fixed:
        if got != want:
            raise MissionError(
                f'{key}: a chapter 5 mission senses one cell for targets of unknown number '
                f'(L1948) with the DP (5-7); must be {want!r}, got {got!r}'
            )
    if m.planner.T > HEX_MAX_HORIZON:
        raise MissionError(
            f'planner.T: a chapter 5 decision enumerates 3^T sequences; must be in '
            f'[1, {HEX_MAX_HORIZON}], got {m.planner.T}'
        )
    if m.agents.start:
        raise MissionError(
            'agents.start: chapter 5 agents start at their bases; give hex.bases instead'
        )
    w, h = m.grid.width, m.grid.height
    for key, cells in (
        ('hex.bases', x.bases),
        ('hex.obstacles', x.obstacles),
        ('targets.positions', m.targets.positions),
    ):
        for i, (col, row) in enumerate(cells):
            if not (0 <= col < w and 0 <= row < h):
                raise MissionError(
                    f'{key}[{i}]: cell {[col, row]} must lie in the grid, col in [0, {w - 1}], '
                    f'row in [0, {h - 1}]'
                )
    if x.bases:
        if len(x.bases) != m.agents.count:
            raise MissionError(
                f'hex.bases: {len(x.bases)} given for agents.count = {m.agents.count}'
            )
        if len(set(x.bases)) != len(x.bases):
            raise MissionError(f'hex.bases: one cell per agent, got {list(x.bases)}')
        if set(x.bases) & set(x.obstacles):
            raise MissionError('hex.obstacles: a base cell cannot be an obstacle')
    elif m.agents.count > w:
        raise MissionError(
            f'agents.count: the default bases are adjacent cells of the first row; must be in '
            f'[1, grid.width = {w}], got {m.agents.count}'
        )
    if len(set(m.targets.positions)) != len(m.targets.positions):
        raise MissionError('targets.positions: the targets must be in distinct cells')
    if x.comm_constraint != 'none' and x.comm_range == 0:
        raise MissionError(
            f'hex.comm_constraint: {x.comm_constraint!r} needs a radio range; hex.comm_range '
            'must be > 0'
        )
    if x.w_e == 0 and x.w_c == 0:
        raise MissionError('hex.w_e: the DP needs a weight; hex.w_e and hex.w_c are both 0')
    if x.vor_w_e == 0 and x.vor_w_f == 0:
        raise MissionError(
            'hex.vor_w_f: the partition needs a cost; hex.vor_w_e and hex.vor_w_f are both 0'
        )
    if x.fuel_estimate == 'visited' and x.action_model != 'A':
        raise MissionError(
            "hex.fuel_estimate: 'visited' (the default) walks the plan back with turns on the "
            f"spot (action model A); with hex.action_model {x.action_model!r} set it to 'exact' "
            "or 'approximate'"
        )
    if x.region_actions and x.region_actions < m.planner.T:
        raise MissionError(
            f'hex.region_actions: a {m.planner.T}-step plan must fit in the limited range (E33); '
            f'must be 0 or >= planner.T = {m.planner.T}, got {x.region_actions}'
        )


#: Chapter 6 grids above this many cells are refused (a 1 cm grid of 10 m is 1e6 cells).
VORSEARCH_MAX_CELLS = 10**8
#: Most DFL substeps of a chapter 6 wheeled robot: the ``wmr_node`` publishes a lockstep
#: command period's substeps at once into a queue of ``qos.COMMAND_DEPTH`` (= its
#: ``MAX_SUBSTEPS``, 100; a test checks the two agree).
WMR_LOCKSTEP_MAX_SUBSTEPS = 100


def _whole(value: float, unit: float) -> bool:
    """True when ``value`` is a whole number of ``unit`` (to 1e-9 of one)."""
    k = value / unit
    return abs(k - round(k)) <= 1e-9 and round(k) >= 1


def corner_layout(kind: str, n: int, corner_m: float, spacing_m: float) -> list:
    """The corner starts of O6-5, ``[(x, y), ...]`` [m] for ``n`` agents.

    ``'corner'``: a grid of ``ceil(sqrt(n))`` columns from ``(corner_m, corner_m)`` at
    ``spacing_m``, filled row by row.  ``'corner_spaced'``: the corner, then alternately along
    the x wall and the y wall at ``spacing_m`` (agents 1, 3, ... on ``y = corner_m``, 2, 4, ...
    on ``x = corner_m``).
    """
    if kind == 'corner':
        cols = math.ceil(math.sqrt(n))
        return [
            (corner_m + spacing_m * (k % cols), corner_m + spacing_m * (k // cols))
            for k in range(n)
        ]
    out = [(corner_m, corner_m)]
    for k in range(1, n):
        step = spacing_m * ((k + 1) // 2)
        out.append((corner_m + step, corner_m) if k % 2 else (corner_m, corner_m + step))
    return out


def _check_vorsearch(m: Mission) -> None:
    x = m.vorsearch
    if not x.enabled:
        return
    if m.hex.enabled or m.coverage.service_count:
        raise MissionError(
            'vorsearch.enabled: a chapter 6 mission is one continuous team; hex.enabled must be '
            'false and coverage.service_count 0'
        )
    for key in ('width_m', 'height_m'):
        value = getattr(x, key)
        if not _whole(value, x.cell_m):
            raise MissionError(
                f'vorsearch.{key}: must be a whole number of vorsearch.cell_m = {x.cell_m:g} m, '
                f'got {value!r}'
            )
    cells = round(x.width_m / x.cell_m) * round(x.height_m / x.cell_m)
    if cells > VORSEARCH_MAX_CELLS:
        raise MissionError(
            f'vorsearch.cell_m: the grid must have at most {VORSEARCH_MAX_CELLS} cells, got '
            f'{cells}'
        )
    if not x.r_gamma_m > x.r_o_m:
        raise MissionError(
            f'vorsearch.r_gamma_m: the potential (6-32) needs r_gamma > r_o; must be in '
            f'(vorsearch.r_o_m = {x.r_o_m:g}, inf) [m], got {x.r_gamma_m!r}'
        )
    if x.r_gamma_m < x.cell_m:
        raise MissionError(
            f'vorsearch.r_gamma_m: a sensing disc must hold a cell centre; must be >= '
            f'vorsearch.cell_m = {x.cell_m:g} [m], got {x.r_gamma_m!r}'
        )
    if x.r_gamma_prime_m and not x.r_o_m < x.r_gamma_prime_m <= x.r_gamma_m:
        raise MissionError(
            f'vorsearch.r_gamma_prime_m: must be 0 (= r_gamma) or in (vorsearch.r_o_m = '
            f'{x.r_o_m:g}, vorsearch.r_gamma_m = {x.r_gamma_m:g}] [m] (L2266), got '
            f'{x.r_gamma_prime_m!r}'
        )
    if not x.u_tol < x.u_max:
        raise MissionError(
            f'vorsearch.u_tol: a saturated command must not count as u = 0; must be in '
            f'(0, vorsearch.u_max = {x.u_max:g}) [m/s^2], got {x.u_tol!r}'
        )
    if x.brake_mps2 > BRAKE_SHARE * x.u_max:
        raise MissionError(
            f'vorsearch.brake_mps2: the governor is always feasible only up to 3/8 of the bound; '
            f'must be 0 (= 3 u_max / 8) or in (0, 3 vorsearch.u_max / 8 = '
            f'{BRAKE_SHARE * x.u_max:g}] [m/s^2], got {x.brake_mps2!r}'
        )
    if not _ticks(x.cap_s, x.dt_s):
        raise MissionError(
            f'vorsearch.cap_s: must be a whole number of vorsearch.dt_s = {x.dt_s:g} s, got '
            f'{x.cap_s!r}'
        )
    if x.starts == 'corner' and not x.corner_spacing_m > 2.0 * x.r_o_m:
        raise MissionError(
            f"vorsearch.corner_spacing_m: 'corner' starts must be safe; must be in "
            f'(2 vorsearch.r_o_m = {2.0 * x.r_o_m:g}, inf) [m], got {x.corner_spacing_m!r}'
        )
    if x.starts == 'corner_spaced' and x.spaced_spacing_m < 2.0 * x.r_gamma_m:
        raise MissionError(
            f"vorsearch.spaced_spacing_m: 'corner_spaced' starts are outside the potential's "
            f'reach; must be in [2 vorsearch.r_gamma_m = {2.0 * x.r_gamma_m:g}, inf) [m], got '
            f'{x.spaced_spacing_m!r}'
        )
    if x.kinds and len(x.kinds) != m.agents.count:
        raise MissionError(
            f'vorsearch.kinds: {len(x.kinds)} given for agents.count = {m.agents.count}'
        )
    if x.wmr.xi0 > x.wmr.v_max:
        raise MissionError(
            f'vorsearch.wmr.xi0: must be in (0, vorsearch.wmr.v_max = {x.wmr.v_max:g}], '
            f'got {x.wmr.xi0!r}'
        )
    if x.wmr.cmd_timeout_s < x.dt_s:
        raise MissionError(
            f'vorsearch.wmr.cmd_timeout_s: every command would time out; must be in '
            f'[vorsearch.dt_s = {x.dt_s:g}, inf) [s], got {x.wmr.cmd_timeout_s!r}'
        )
    if x.wmr.substeps > WMR_LOCKSTEP_MAX_SUBSTEPS:
        raise MissionError(
            f"vorsearch.wmr.substeps: a lockstep batch must fit the wmr_node's command queue; "
            f'must be in [1, {WMR_LOCKSTEP_MAX_SUBSTEPS}], got {x.wmr.substeps}'
        )
    if x.starts != 'random':
        spacing = x.corner_spacing_m if x.starts == 'corner' else x.spaced_spacing_m
        far = max(max(p) for p in corner_layout(x.starts, m.agents.count, x.corner_m, spacing))
        if far > min(x.width_m, x.height_m):
            raise MissionError(
                f'agents.count: {m.agents.count} {x.starts!r} starts reach {far:g} m, outside '
                f'the {x.width_m:g} x {x.height_m:g} m domain'
            )


def coverage_decisions(m: Mission) -> int:
    """Search decisions of a coverage mission: at ``search_start_s + k decision_period_s``
    up to (and including) ``duration_s``."""
    c = m.coverage
    return int(math.floor((c.duration_s - c.search_start_s) / c.decision_period_s + 1e-9)) + 1
