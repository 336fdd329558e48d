"""The mission file's schema: validation of a plain dict into frozen dataclasses.

Keys use the thesis's names where it has them (``gamma``, ``epsilon``, ``T``,
``K``, ``alpha``, ``beta``, ``mu``, ``phi_deg``).  Every error names the key
path and the allowed range.  This module is ROS-free and YAML-free: the tools
load YAML and hand the dict over.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from coopsearch_agent.core.belief.base import CATEGORICAL, KNOWN_NUMBER, SINGLE_CELL


class MissionError(ValueError):
    """A mission file is invalid; the message names the key and the allowed values."""


@dataclass(frozen=True)
class GridConfig:
    width: int = 40  # [cells]
    height: int = 40  # [cells]
    resolution_m: float = 1.0  # [m/cell] for poses published in the `map` frame


@dataclass(frozen=True)
class TargetsConfig:
    count: int = 3  # number of real targets
    region_size: int = 10  # side of each random square uncertainty region [cells]
    # explicit regions ((col, row, n_cols, n_rows), ...); drawn from seed if empty
    regions: tuple = ()
    # explicit true cells ((col, row), ...); drawn uniformly in the regions if empty
    positions: tuple = ()
    # target type (1..m) of each target, for categorical sensors; default 1, 2, ...
    types: tuple = ()
    prior_mass: float = 1.0  # total prior probability that each target exists, (0, 1]
    virtual: bool = True  # add the thesis's virtual target over the whole terrain
    virtual_mass: float = 1.0  # its prior mass, (0, 1]


@dataclass(frozen=True)
class AgentsConfig:
    count: int = 3
    start: tuple = ()  # ((x, y, heading_index), ...) [cells]; spread along the south edge if empty
    speed: float = 3.0  # [cells/step]
    phi_deg: float = 45.0  # turn per action [deg]; a multiple of 360 / n_headings
    n_headings: int = 8


@dataclass(frozen=True)
class SensorConfig:
    model: str = 'bernoulli'  # 'bernoulli', 'range' (2-3, 2-4) or 'categorical' (2-12, 2-13)
    gamma: float = 0.9  # true-positive rate, [0.5, 1] (peak value for 'range')
    epsilon: float = 0.05  # false-positive rate, [0, 0.5] (bottom value for 'range')
    range_m: float = 0.0  # sensing range [m] of 'range' and 'categorical' (0: constant rates)
    # 'categorical': (m+1)x(m+1) P(reported class | true class), class 0 = none
    confusion: tuple = ()
    footprint: int = 2  # side of the square footprint [cells]


@dataclass(frozen=True)
class BeliefConfig:
    scenario: int = 7  # thesis chapter 2 scenario number
    form: str = 'relative'  # 'relative' (2-25/2-26) or 'full' (2-24)
    threshold: float = 0.9  # a target is found when its map passes this, (0.5, 1)
    objective: str = (
        'targets'  # 'targets' (locate them, 3.3.2) or 'uncertainty' (reduce it, 3.3.1)
    )
    mu: float = 0.1  # uncertainty reduction rate per look (3-7), (0, 1)
    zeta_region: float = 0.1  # initial uncertainty inside the targets' regions, [0, 1]
    zeta_outside: float = 0.01  # initial uncertainty elsewhere, [0, 1]


@dataclass(frozen=True)
class PlannerConfig:
    kind: str = 'dp'  # 'greedy' (one step) or 'dp' (rolling-horizon dynamic programming)
    T: int = 1  # horizon [steps], 1..10
    cooperation: str = 'none'  # 'none', 'geometric', 'probabilistic', 'full', 'intent'
    lam: float = 1.0  # time discount lambda, (0, 1]
    K: float = 0.25  # geometric discount gain, >= 0
    alpha: float = 0.0  # arc-angle growth (3-13), >= 0
    beta: float = 0.5  # beta_tau (3-15), > 0
    K_intent: float = 1.0  # discount per planned look of a teammate (intent sharing), >= 0
    kernel_samples: int = 2000  # Monte Carlo samples per heading for the probabilistic kernel
    kernel_file: str = (
        ''  # a kernel learned offline (coopsearch kernel); '' = learn it from the seed
    )
    delay_compensation: str = 'none'  # 'none', 'known', 'estimated'


@dataclass(frozen=True)
class CommsConfig:
    delay: int = 0  # d [steps]: a message sent at step k is delivered at step k + 1 + d
    drop: float = 0.0  # probability that a message to one teammate is lost, [0, 1)
    range_m: float = 0.0  # communication range [m]; 0 = unlimited


@dataclass(frozen=True)
class RecordConfig:
    belief_every: int = 5  # publish a BeliefMap snapshot every this many steps (0 = never)


@dataclass(frozen=True)
class TimingConfig:
    mode: str = 'lockstep'  # 'lockstep' (deterministic) or 'realtime'
    rate_hz: float = 5.0  # step rate in realtime mode
    dt_s: float = 1.0  # simulated seconds per step (/clock)
    agent_timeout_s: float = 30.0  # an agent silent this long in lockstep is declared failed
    start_timeout_s: float = 120.0  # give up if the team has not come up by then


@dataclass(frozen=True)
class Mission:
    name: str = 'mission'
    seed: int = 0
    steps: int = 100  # step limit
    grid: GridConfig = field(default_factory=GridConfig)
    targets: TargetsConfig = field(default_factory=TargetsConfig)
    agents: AgentsConfig = field(default_factory=AgentsConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    belief: BeliefConfig = field(default_factory=BeliefConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    comms: CommsConfig = field(default_factory=CommsConfig)
    record: RecordConfig = field(default_factory=RecordConfig)
    timing: TimingConfig = field(default_factory=TimingConfig)

    @property
    def turn_steps(self) -> int:
        return int(round(self.agents.phi_deg * self.agents.n_headings / 360.0))

    @property
    def n_maps(self) -> int:
        return self.targets.count + (1 if self.targets.virtual else 0)


_SECTIONS = {
    'grid': GridConfig,
    'targets': TargetsConfig,
    'agents': AgentsConfig,
    'sensor': SensorConfig,
    'belief': BeliefConfig,
    'planner': PlannerConfig,
    'comms': CommsConfig,
    'record': RecordConfig,
    'timing': TimingConfig,
}
# YAML key -> dataclass field where they differ (the thesis's lambda is a Python keyword)
_ALIASES = {('planner', 'lambda'): 'lam'}
_CHOICES = {
    ('sensor', 'model'): ('bernoulli', 'range', 'categorical'),
    ('belief', 'scenario'): tuple(range(1, 11)),
    ('belief', 'form'): ('relative', 'full'),
    ('belief', 'objective'): ('targets', 'uncertainty'),
    ('planner', 'kind'): ('greedy', 'dp'),
    ('planner', 'cooperation'): ('none', 'geometric', 'probabilistic', 'full', 'intent'),
    ('planner', 'delay_compensation'): ('none', 'known', 'estimated'),
    ('timing', 'mode'): ('lockstep', 'realtime'),
}
# (low, high, low_inclusive, high_inclusive) for numbers
_RANGES = {
    ('', 'seed'): (0, 2**32 - 1, True, True),
    ('', 'steps'): (1, 100000, True, True),
    ('grid', 'width'): (1, 100000, True, True),
    ('grid', 'height'): (1, 100000, True, True),
    ('grid', 'resolution_m'): (0, math.inf, False, False),
    ('targets', 'count'): (0, 64, True, True),
    ('targets', 'region_size'): (1, 100000, True, True),
    ('targets', 'prior_mass'): (0, 1, False, True),
    ('targets', 'virtual_mass'): (0, 1, False, True),
    ('agents', 'count'): (1, 64, True, True),
    ('agents', 'speed'): (0, math.inf, False, False),
    ('agents', 'phi_deg'): (0, 180, False, False),
    ('agents', 'n_headings'): (3, 360, True, True),
    ('sensor', 'gamma'): (0.5, 1, True, True),
    ('sensor', 'epsilon'): (0, 0.5, True, True),
    ('sensor', 'footprint'): (1, 64, True, True),
    ('sensor', 'range_m'): (0, math.inf, True, False),
    ('belief', 'threshold'): (0.5, 1, False, False),
    ('belief', 'mu'): (0, 1, False, False),
    ('belief', 'zeta_region'): (0, 1, True, True),
    ('belief', 'zeta_outside'): (0, 1, True, True),
    ('planner', 'T'): (1, 10, True, True),
    ('planner', 'lam'): (0, 1, False, True),
    ('planner', 'K'): (0, math.inf, True, False),
    ('planner', 'alpha'): (0, math.inf, True, False),
    ('planner', 'beta'): (0, math.inf, False, False),
    ('planner', 'K_intent'): (0, math.inf, True, False),
    ('planner', 'kernel_samples'): (1, 10**7, True, True),
    ('comms', 'delay'): (0, 1000, True, True),
    ('comms', 'drop'): (0, 1, True, False),
    ('comms', 'range_m'): (0, math.inf, True, False),
    ('record', 'belief_every'): (0, 100000, True, True),
    ('timing', 'rate_hz'): (0, 1000, False, True),
    ('timing', 'dt_s'): (0, math.inf, False, False),
    ('timing', 'agent_timeout_s'): (0, math.inf, False, False),
    ('timing', 'start_timeout_s'): (0, math.inf, False, False),
}


def _fmt_range(lo, hi, lo_in, hi_in):
    return f'{"[" if lo_in else "("}{lo}, {hi}{"]" if hi_in else ")"}'


def _coerce(path: str, key: tuple, default, value):
    """Coerce one scalar to the type of its default and check its range/choices."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise MissionError(f'{path}: expected true or false, got {value!r}')
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise MissionError(f'{path}: expected an integer, got {value!r}')
        value = int(value)
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
            raise MissionError(f'{path}: expected a number, got {value!r}')
        value = float(value)
        if not math.isfinite(value):
            raise MissionError(f'{path}: expected a finite number, got {value!r}')
    elif isinstance(default, str):
        if not isinstance(value, str):
            raise MissionError(f'{path}: expected a string, got {value!r}')
    if key in _CHOICES and value not in _CHOICES[key]:
        raise MissionError(f'{path}: must be one of {list(_CHOICES[key])}, got {value!r}')
    if key in _RANGES:
        lo, hi, lo_in, hi_in = _RANGES[key]
        ok = (value >= lo if lo_in else value > lo) and (value <= hi if hi_in else value < hi)
        if not ok:
            raise MissionError(
                f'{path}: must be in {_fmt_range(lo, hi, lo_in, hi_in)}, got {value!r}'
            )
    return value


def _int_rows(path: str, value, width: int) -> tuple:
    if not isinstance(value, (list, tuple)):
        raise MissionError(
            f'{path}: expected a list of [{", ".join(["n"] * width)}] entries, got {value!r}'
        )
    rows = []
    for i, row in enumerate(value):
        if not isinstance(row, (list, tuple)) or len(row) != width:
            raise MissionError(f'{path}[{i}]: expected a list of {width} numbers, got {row!r}')
        for v in row:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise MissionError(f'{path}[{i}]: expected finite numbers, got {row!r}')
        rows.append(tuple(row))
    return tuple(rows)


def _int_list(path: str, value) -> tuple:
    if not isinstance(value, (list, tuple)) or not all(
        isinstance(v, int) and not isinstance(v, bool) for v in value
    ):
        raise MissionError(f'{path}: expected a list of integers, got {value!r}')
    return tuple(value)


def _matrix(path: str, value) -> tuple:
    if isinstance(value, (list, tuple)) and not value:
        return ()  # not given: the sensor is not categorical
    if not isinstance(value, (list, tuple)):
        raise MissionError(
            f'{path}: expected a square list of lists of probabilities, got {value!r}'
        )
    rows = []
    for i, row in enumerate(value):
        if (
            not isinstance(row, (list, tuple))
            or len(row) != len(value)
            or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and 0 <= v <= 1
                for v in row
            )
        ):
            raise MissionError(
                f'{path}[{i}]: expected {len(value)} probabilities in [0, 1], got {row!r}'
            )
        if abs(sum(row) - 1.0) > 1e-9:
            raise MissionError(
                f'{path}[{i}]: a row of the confusion matrix must sum to 1, got {sum(row):.6g}'
            )
        rows.append(tuple(float(v) for v in row))
    return tuple(rows)


def _section(name: str, cls, raw) -> object:
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise MissionError(f'{name}: expected a mapping, got {type(raw).__name__}')
    fields = {f.name: f for f in dataclasses.fields(cls)}
    values = {}
    for key, value in raw.items():
        attr = _ALIASES.get((name, key), key)
        if (
            attr not in fields
            or (attr != key and key in fields)
            or attr in _ALIASES.values()
            and attr == key
        ):
            allowed = sorted(
                {k for (s, k) in _ALIASES if s == name} | (set(fields) - set(_ALIASES.values()))
            )
            raise MissionError(f'{name}.{key}: unknown key; allowed keys are {allowed}')
        default = fields[attr].default
        path = f'{name}.{key}'
        if isinstance(default, tuple):
            if attr == 'types':
                values[attr] = _int_list(path, value)
            elif attr == 'confusion':
                values[attr] = _matrix(path, value)
            else:
                width = {'regions': 4, 'positions': 2, 'start': 3}[attr]
                values[attr] = _int_rows(path, value, width)
        else:
            values[attr] = _coerce(path, (name, attr), default, value)
    return cls(**values)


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
    top = {f.name: f for f in dataclasses.fields(Mission)}
    values = {}
    for key, value in raw.items():
        if key not in top:
            raise MissionError(f'{key}: unknown key; allowed keys are {sorted(top)}')
        if key in _SECTIONS:
            values[key] = _section(key, _SECTIONS[key], value)
        else:
            values[key] = _coerce(key, ('', key), top[key].default, value)
    mission = Mission(**values)
    _check_consistency(mission)
    return mission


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
    for i, (c0, r0, nc, nr) in enumerate(t.regions):
        if not (
            0 <= c0
            and 0 <= r0
            and nc >= 1
            and nr >= 1
            and c0 + nc <= g.width
            and r0 + nr <= g.height
        ):
            raise MissionError(
                f'targets.regions[{i}]: region {[c0, r0, nc, nr]} must lie inside the '
                f'{g.width}x{g.height} grid (col in [0, {g.width}), row in [0, {g.height}))'
            )
    for i, (c, r) in enumerate(t.positions):
        if t.regions:
            c0, r0, nc, nr = t.regions[i]
            if not (c0 <= c < c0 + nc and r0 <= r < r0 + nr):
                raise MissionError(
                    f'targets.positions[{i}]: {[c, r]} lies outside its region '
                    f'{list(t.regions[i])}'
                )
    if a.start and len(a.start) != a.count:
        raise MissionError(
            f'agents.start: {len(a.start)} start poses given for agents.count = {a.count}'
        )
    for i, (x, y, h) in enumerate(a.start):
        if not (0 <= x < g.width and 0 <= y < g.height):
            raise MissionError(
                f'agents.start[{i}]: position {[x, y]} must lie in x in [0, {g.width}), '
                f'y in [0, {g.height})'
            )
        if h != int(h) or not 0 <= h < a.n_headings:
            raise MissionError(
                f'agents.start[{i}]: heading index must be an integer in [0, {a.n_headings - 1}], '
                f'got {h!r}'
            )
    if m.sensor.footprint > min(g.width, g.height):
        raise MissionError(
            f'sensor.footprint: must be in [1, {min(g.width, g.height)}], got {m.sensor.footprint}'
        )
    if m.planner.cooperation == 'full':
        if m.comms.delay or m.comms.drop or m.comms.range_m:
            raise MissionError(
                'planner.cooperation: full cooperation plans from every teammate\'s current '
                'state; '
                'it needs comms.delay = 0, comms.drop = 0 and comms.range_m = 0'
            )
        horizon = 1 if m.planner.kind == 'greedy' else m.planner.T
        if m.agents.count * horizon > 14:
            raise MissionError(
                f'planner.T: full cooperation expands 3^(agents.count * T) joint paths; '
                f'agents.count * T must be <= 14, got {m.agents.count} * {horizon}'
            )
    _check_scenario(m)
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


def to_dict(m: Mission) -> dict:
    """The mission as plain YAML-ready data (the inverse of :func:`parse_mission`)."""
    out = {}
    for f in dataclasses.fields(m):
        value = getattr(m, f.name)
        if dataclasses.is_dataclass(value):
            sec = {}
            for sf in dataclasses.fields(value):
                key = next(
                    (k for (s, k), attr in _ALIASES.items() if s == f.name and attr == sf.name),
                    sf.name,
                )
                v = getattr(value, sf.name)
                if isinstance(v, tuple):
                    v = [list(r) if isinstance(r, tuple) else r for r in v]
                sec[key] = v
            out[f.name] = sec
        else:
            out[f.name] = value
    return out
