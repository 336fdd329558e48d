"""``coopsearch run`` of chapter 5 missions (coopsearch_tools.hex_runner): safety, fuel and the
REFUEL cycle, the range constraint, determinism, and the records' round trip through the
messages the simulator node publishes (hex_outputs reads them back from a bag).

Every invariant is checked from the run's own outputs (trails, records) against rules written
here: cell centres from the odd-r geometry, the REFUEL cycle from spec 2.3 (go home, refuel for
``hex.refuel_steps`` steps, fuel restored), the range from the Euclidean distance."""

import json
import math

import numpy as np
import pytest
import yaml

from coopsearch_agent.core.hex.agent import HexAgentCore, hex_params
from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_sim.core.hex_world import HexWorld
from coopsearch_tools import cli
from coopsearch_tools.hex_outputs import (
    agent_records_from_status,
    agents_csv_text,
    records_from_metrics,
    steps_csv_text,
)
from coopsearch_tools.hex_runner import agent_record, run_hex

NORMAL, REFUEL, REFUELLING = 0, 1, 2


def raw_mission(seed, width, height, agents, steps, structure, fuel, comm_range, constraint):
    return {
        'name': f'hex-{width}x{height}-{structure}-{constraint}',
        'seed': seed,
        'steps': steps,
        'grid': {'width': width, 'height': height},
        'targets': {'count': 3, 'region_size': 1},
        'agents': {'count': agents},
        'sensor': {'model': 'bernoulli', 'gamma': 0.9, 'epsilon': 0.1, 'footprint': 1},
        'belief': {'scenario': 1},
        'planner': {'kind': 'dp', 'T': 4},
        'hex': {
            'enabled': True,
            'structure': structure,
            'fuel': fuel,
            'comm_range': comm_range,
            'comm_constraint': constraint,
        },
    }


#: 21 seeded runs: two grids, the three structures, unlimited radio and a binding range without
#: the range rule ('none') and with it ('all', 'any'); small fuel, so every agent goes home
#: several times.  (grid, agents, steps, fuel, [(range, constraint), ...])
GRIDS = (
    ((12, 10), 3, 60, 20.0, [(0.0, 'none'), (4.0, 'none'), (4.0, 'all'), (3.0, 'any')]),
    ((20, 20), 4, 80, 25.0, [(0.0, 'none'), (5.0, 'all'), (4.0, 'any')]),
)
CASES = []
for (w, h), n, steps, fuel, radios in GRIDS:
    for structure in ('open', 'scattered', 'rooms'):
        for comm_range, constraint in radios:
            CASES.append(
                pytest.param(
                    raw_mission(len(CASES) + 1, w, h, n, steps, structure, fuel, comm_range,
                                constraint),
                    id=f'{w}x{h}-{structure}-{constraint}-R{comm_range:g}',
                )
            )  # fmt: skip
_RUNS = {}


def run(raw):
    key = json.dumps(raw, sort_keys=True)
    if key not in _RUNS:
        _RUNS[key] = run_hex(parse_mission(raw))
    return _RUNS[key]


def centres(width, height):
    """Odd-r cell centres: odd rows shifted half a cell east, rows sqrt(3)/2 apart."""
    cells = np.arange(width * height)
    row, col = cells // width, cells % width
    return np.column_stack([col + 0.5 * (row % 2), row * math.sqrt(3.0) / 2.0])


def per_agent(result):
    """``{agent: [AgentRecord by step]}``."""
    out = {}
    for r in sorted(result.agent_records, key=lambda r: (r.agent, r.step)):
        out.setdefault(r.agent, []).append(r)
    return out


# ----------------------------------------------------------------------------- safety


@pytest.mark.parametrize('raw', CASES)
def test_every_step_is_safe_and_the_fuel_never_runs_out(raw):
    res = run(raw)
    m = res.mission
    n, steps = m.agents.count, m.steps
    n_cells = m.grid.width * m.grid.height
    walls = set(res.obstacles)
    assert [r.metrics.step for r in res.records] == list(range(steps + 1))
    assert len(res.agent_records) == n * steps
    for i, trail in enumerate(res.trails):
        assert len(trail) == steps + 1 and trail[0] == res.bases[i]
        assert [r.metrics.cells[i] for r in res.records] == trail
    for k in range(steps + 1):
        cells = [t[k] for t in res.trails]
        assert len(set(cells)) == n, (k, cells)  # no two agents in one cell
        assert all(0 <= c < n_cells and c not in walls for c in cells), (k, cells)
        assert all(f >= 0 for f in res.records[k].metrics.fuel), k
        assert res.records[k].metrics.min_fuel == min(res.records[k].metrics.fuel)
    last = res.records[-1].metrics
    assert (last.off_grid, last.obstacle, last.fuel_outs) == (0, 0, 0)
    if m.hex.comm_range == 0:  # everyone knows every pose: no move is ever refused (L1843)
        assert (last.collision, last.refused) == (0, 0)


@pytest.mark.parametrize('raw', CASES)
def test_every_refuel_episode_ends_at_the_base_and_the_fuel_is_restored(raw):
    res = run(raw)
    m = res.mission
    full, wait = m.hex.fuel, m.hex.refuel_steps
    for i, recs in per_agent(res).items():
        modes = [r.mode for r in recs]
        k = 0
        while k < len(recs):
            if modes[k] != REFUEL:
                k += 1
                continue
            while k < len(recs) and modes[k] == REFUEL:
                k += 1
            if k == len(recs):
                break  # the mission ends on the way home
            # the first step after REFUEL: at the base, refuelling with the fuel it came with
            assert modes[k] == REFUELLING and res.trails[i][k] == res.bases[i], (i, k)
            came_with = recs[k].fuel
            for j in range(k, min(k + wait, len(recs))):
                assert (modes[j], res.trails[i][j], recs[j].fuel) == (
                    REFUELLING,
                    res.bases[i],
                    came_with,
                ), (i, j)
            if k + wait < len(recs):
                assert modes[k + wait] != REFUELLING and recs[k + wait].fuel == full, (i, k)
            k += wait
        # REFUELLING only ever follows REFUEL
        for j in range(1, len(recs)):
            if modes[j] == REFUELLING:
                assert modes[j - 1] in (REFUEL, REFUELLING), (i, j)
        assert modes[0] != REFUELLING


def test_the_runs_exercise_refuelling_and_the_range():
    """The invariants above are not vacuous: agents went home and refuelled many times, and
    the binding ranges did separate agents."""
    refuels = entries = apart = 0
    for p in CASES:
        last = run(p.values[0]).records[-1].metrics
        refuels += last.refuels
        entries += last.refuel_entries
        apart += sum(r.metrics.range_violations > 0 for r in run(p.values[0]).records)
    assert refuels >= 5 * len(CASES) and entries >= refuels
    assert apart > 0


def _pairs_beyond(xy, cells, r):
    d = np.hypot(*(xy[cells][:, None, :] - xy[cells][None, :, :]).transpose(2, 0, 1))
    return int(np.count_nonzero(np.triu(d > r, 1)))


@pytest.mark.parametrize('raw', [p for p in CASES if p.values[0]['hex']['comm_range'] > 0])
def test_range_metrics_match_the_trails(raw):
    res = run(raw)
    m = res.mission
    xy = centres(m.grid.width, m.grid.height)
    for k, rec in enumerate(res.records):
        cells = np.array([t[k] for t in res.trails])
        assert rec.metrics.range_violations == _pairs_beyond(xy, cells, m.hex.comm_range), k


ALL_CASES = [p for p in CASES if p.values[0]['hex']['comm_constraint'] == 'all']


def within(xy, a, b, r):
    """Cells ``a`` and ``b`` within ``r``, exactly: twice the centres' x offset is an integer
    and the rows are sqrt(3)/2 apart, so ``4 d^2 = (2 dx)^2 + 3 drow^2`` is an integer."""
    two_dx = round(2 * (xy[a][0] - xy[b][0]))
    drow = round((xy[a][1] - xy[b][1]) / (math.sqrt(3.0) / 2.0))
    return two_dx * two_dx + 3 * drow * drow <= 4 * r * r


@pytest.mark.parametrize('raw', ALL_CASES)
def test_the_all_rule_keeps_each_move_within_range_of_every_teammate(raw):
    """The rule itself, from the trails ('all', spec 2.3 and the planner's "Range margins"): a
    NORMAL agent whose team is within R moves only to cells within R of every teammate's cell
    at that step, and within R - 1 (one move) of every teammate ranked before it (lower index:
    ``hex.ties`` lowest_id)."""
    res = run(raw)
    m = res.mission
    xy, r = centres(m.grid.width, m.grid.height), m.hex.comm_range
    recs = per_agent(res)
    checked = inside = 0
    for k in range(m.steps):
        if res.records[k].metrics.range_violations:
            continue
        for i in range(m.agents.count):
            c = res.trails[i][k + 1]
            if recs[i][k].mode != NORMAL or c == res.trails[i][k]:
                continue
            for j in range(m.agents.count):
                if j != i:
                    q = res.trails[j][k]
                    assert within(xy, c, q, r - 1.0 if j < i else r), (k, i, j)
                    checked += 1
                    inside += j > i and not within(xy, c, q, r - 1.0)
    assert checked > 50 and inside > 0  # the first-ranked agent did use its full R


_DECISIONS = {}


def decisions(raw):
    """The runner's loop (as in test_agent_records_round_trip_through_the_status_message),
    keeping what the records do not: every agent's decision reason at every step.  Returns
    ``(mission, cells, reasons)`` with ``cells[k][i]`` the cell at the start of step ``k``
    (and at the end) and ``reasons[k][i]``."""
    key = json.dumps(raw, sort_keys=True)
    if key not in _DECISIONS:
        m = resolve(parse_mission(raw))
        world, params = HexWorld(m), hex_params(m)
        agents = [HexAgentCore(params, i) for i in range(m.agents.count)]
        cells, reasons = [[int(c) for c in world.cell]], []
        while not world.done:
            shares = [a.sense(s, r) for a, (s, r) in zip(agents, world.observe())]
            steps = [a.decide(inbox) for a, inbox in zip(agents, world.route(shares))]
            reasons.append([d.reason for d in steps])
            world.apply([d.action for d in steps])
            cells.append([int(c) for c in world.cell])
        _DECISIONS[key] = (m, cells, reasons)
    return _DECISIONS[key]


#: The decisions that keep the range rule: the DP and the way home on their first rungs.
KEEPS_RANGE = {'dp', 'refuel'}

MODEL_B = raw_mission(30, 20, 20, 4, 80, 'open', 25.0, 5.0, 'all')
MODEL_B['hex'].update(action_model='B', fuel_estimate='exact')


PAIR_CASES = [*ALL_CASES, pytest.param(MODEL_B, id='20x20-open-all-R5-model-B')]


def _pair_steps(raw):
    """Check the pair guarantee of 'all' over one run (see the test below); returns the
    counts ``(pairs checked, of which both moved, of which near the edge, rule dropped)``."""
    m, cells, reasons = decisions(raw)
    xy, r, n = centres(m.grid.width, m.grid.height), m.hex.comm_range, m.agents.count
    pairs = both_moved = near_edge = dropped = 0
    for k, why in enumerate(reasons):
        now, nxt = cells[k], cells[k + 1]
        keeps = [why[i] in KEEPS_RANGE or nxt[i] == now[i] for i in range(n)]
        dropped += keeps.count(False)
        for i in range(n):
            for j in range(i + 1, n):
                if not (keeps[i] and keeps[j] and within(xy, now[i], now[j], r)):
                    continue
                assert within(xy, nxt[i], nxt[j], r), (k, i, j, now, nxt, why)
                pairs += 1
                moved = nxt[i] != now[i] and nxt[j] != now[j]
                both_moved += moved
                # where (5-6) as printed could fail: both moved, one to beyond R - 1 of the
                # other's cell
                near_edge += moved and not (
                    within(xy, nxt[i], now[j], r - 1.0) and within(xy, nxt[j], now[i], r - 1.0)
                )
    return pairs, both_moved, near_edge, dropped


@pytest.mark.parametrize('raw', PAIR_CASES)
def test_two_agents_within_range_that_both_keep_the_all_rule_are_within_range_next_step(raw):
    """What 'all' guarantees (docs/models.md; comms.delay 0, no loss): two agents within R at
    step k, each of which either keeps its cell (a turn, STAY, a refused move) or decides on
    a rung that keeps the range (NORMAL 'dp', REFUEL 'refuel'), are within R at step k + 1.
    Agents that drop the rule ((5-10)/(5-11) on the way home, giving way, model B with no turn
    on the spot) are not covered."""
    pairs, both_moved, _, _ = _pair_steps(raw)
    assert pairs > 100 and both_moved > 0


def test_the_pair_runs_move_both_agents_near_the_edge_and_drop_the_rule():
    """The test above is not vacuous: both agents of a pair moved where one of them went
    beyond R - 1 of the other's cell (where (5-6) as printed lets pairs separate), and some
    agents dropped the rule (so the exemption is real, and the runs still pass)."""
    counts = np.array([_pair_steps(p.values[0]) for p in PAIR_CASES])
    assert counts[:, 2].sum() >= 5 and counts[:, 3].sum() > 0


def _no_refuel(seed, structure, constraint):
    raw = raw_mission(seed, 20, 20, 4, 80, structure, 1000.0, 5.0, constraint)
    raw['hex']['refuelling'] = False
    return raw


@pytest.mark.parametrize('structure', ['open', 'scattered', 'rooms'])
def test_without_refuelling_the_all_rule_keeps_every_pair_within_range_at_every_step(structure):
    """Spec 2.7, "range held at every step where the constraint is on": with no REFUEL mode
    nobody drops the rule (model A can always turn on the spot), so from the bases (within R)
    every pair is within R at every step; the world's count agrees.  The same missions with
    (5-6) as printed ('all_printed') let pairs step apart."""
    m, cells, reasons = decisions(_no_refuel(40, structure, 'all'))
    xy, r, n = centres(m.grid.width, m.grid.height), m.hex.comm_range, m.agents.count
    assert {w for why in reasons for w in why} == {'dp'}
    for k, now in enumerate(cells):
        assert all(within(xy, now[i], now[j], r) for i in range(n) for j in range(i)), k
    assert all(
        rec.metrics.range_violations == 0 for rec in run(_no_refuel(40, structure, 'all')).records
    )
    printed = run(_no_refuel(40, structure, 'all_printed')).records
    assert sum(rec.metrics.range_violations for rec in printed) > 0


def test_a_refuel_agent_whose_way_home_leaves_the_range_still_gets_home():
    """(5-10)/(5-11): when the way home breaks the range rule the agent drops the rule and
    goes home; turning on the spot also keeps the rule, and agents used to do that until the
    fuel ran out (here three agents, REFUEL at once, bases in a row, R = 3)."""
    res = run(raw_mission(1, 12, 10, 3, 80, 'scattered', 20.0, 3.0, 'all'))
    last = res.records[-1].metrics
    assert last.fuel_outs == 0 and last.refuels >= 6
    assert min(r.metrics.min_fuel for r in res.records) > 0


def test_two_refuel_agents_whose_ways_home_cross_both_get_home():
    res = run(raw_mission(14, 20, 20, 4, 80, 'scattered', 20.0, 4.0, 'none'))
    assert res.records[-1].metrics.fuel_outs == 0


# ----------------------------------------------------------------------------- determinism


@pytest.mark.parametrize('raw', [CASES[5], CASES[-2]])
def test_a_run_is_a_function_of_the_mission(raw):
    a, b = run_hex(parse_mission(raw)), run_hex(parse_mission(raw))
    assert a.records == b.records and a.agent_records == b.agent_records
    assert a.trails == b.trails and a.targets == b.targets
    other = run_hex(parse_mission({**raw, 'seed': raw['seed'] + 100}))
    assert other.targets != a.targets  # the seed draws the targets (and so the readings)


def test_coopsearch_run_writes_the_same_files_twice(tmp_path):
    mission = tmp_path / 'mission.yaml'
    mission.write_text(yaml.safe_dump(CASES[4].values[0]))
    for out in ('a', 'b'):
        assert cli.main(['run', str(mission), '--out', str(tmp_path / out)]) == 0
    for name in ('steps.csv', 'agents.csv', 'config.yaml'):
        assert (tmp_path / 'a' / name).read_bytes() == (tmp_path / 'b' / name).read_bytes()
    ma, mb = (json.loads((tmp_path / d / 'metrics.json').read_text()) for d in 'ab')
    assert {k for k in ma if ma[k] != mb[k]} <= {'wall_time_s'}
    res = run(CASES[4].values[0])
    rows = (tmp_path / 'a' / 'steps.csv').read_text().splitlines()
    assert len(rows) == 1 + res.mission.steps + 1
    assert (tmp_path / 'a' / 'steps.csv').read_text() == steps_csv_text(res.records, 3)
    assert (tmp_path / 'a' / 'agents.csv').read_text() == agents_csv_text(res.agent_records)


# ----------------------------------------------------------------------------- round trip


def _msgs():
    pytest.importorskip('coopsearch_msgs.msg', reason='needs the sourced workspace')
    from coopsearch_agent import hex_conversions as hconv
    from coopsearch_sim import hex_conversions as sconv

    return hconv, sconv


@pytest.mark.parametrize('raw', [CASES[2], CASES[-1]])
def test_step_records_round_trip_through_the_metrics_message(raw):
    _, sconv = _msgs()
    res = run(raw)
    back = records_from_metrics([sconv.metrics_msg(r, 0.25) for r in res.records])
    assert back == res.records
    n = res.mission.agents.count
    assert steps_csv_text(back, n) == steps_csv_text(res.records, n)


def test_the_metrics_reader_refuses_ragged_agent_arrays():
    _, sconv = _msgs()
    msg = sconv.metrics_msg(run(CASES[0].values[0]).records[3], 1.0)
    msg.fuel = msg.fuel[:-1]
    with pytest.raises(ValueError, match=r'/metrics/hex at step 3: fuel has 2 entries for 3'):
        records_from_metrics([msg])


def test_agent_records_round_trip_through_the_status_message():
    """The runner's loop, run here to keep every HexStep: each step's HexStatus reads back as
    the AgentRecord the runner writes, and the runner wrote exactly these."""
    hconv, _ = _msgs()
    raw = CASES[7].values[0]
    m = resolve(parse_mission(raw))
    world, params = HexWorld(m), hex_params(m)
    agents = [HexAgentCore(params, i) for i in range(m.agents.count)]
    want, msgs = [], []
    while not world.done:
        k = world.step
        shares = [a.sense(s, r) for a, (s, r) in zip(agents, world.observe())]
        steps = [a.decide(inbox) for a, inbox in zip(agents, world.route(shares))]
        for i, d in enumerate(steps):
            fuel = agents[i].state.fuel
            want.append(agent_record(k, i, fuel, d))
            msgs.append(hconv.status_msg(i, k, fuel, d, 1.0))
        world.apply([d.action for d in steps])
    assert agent_records_from_status(msgs) == want
    assert sorted(want, key=lambda r: (r.step, r.agent)) == run(raw).agent_records
    assert {r.mode for r in want} == {NORMAL, REFUEL, REFUELLING}
