"""``coopsearch bench hex`` on small grids: the benchmark's yardstick against the test oracle,
its JSON (partition rows, growth table, full decisions, goals), its own checks (which can fail)
and its argument types."""

import argparse
import json
import math

import numpy as np
import pytest
from core.hex import hex_oracle as O

from coopsearch_agent.core.hex import partition as P
from coopsearch_agent.core.hex.grid import HexGrid
from coopsearch_tools.bench import hex as B

SIZES, TEAMS, DECISIONS = ((12, 10), (20, 20)), (2, 4), ((12, 10, 2), (20, 20, 4))
SMALL = [
    '--sizes', '12x10', '20x20', '--teams', '2', '4', '--decisions', '12x10:2', '20x20:4',
    '--repeats', '5', '--ref-repeats', '2', '--seed', '3',
]  # fmt: skip


def _args(tmp_path, extra=()):
    parser = argparse.ArgumentParser()
    B.add_arguments(parser)
    return parser.parse_args([*SMALL, *extra, '--json', str(tmp_path / 'hex.json')])


@pytest.mark.parametrize('seed', range(4))
def test_the_reference_is_the_definition(seed):
    """The yardstick (one heap Dijkstra per agent over the successor table) against the test
    oracle (the neighbours from the centres' geometry), and production against both."""
    grid = HexGrid(6, 5)
    blocked, teams = B.layouts(grid, 3, 2, 0.2, np.random.default_rng(seed))
    hexmap = O.Hex(grid.width, grid.height, blocked)
    for states in teams:
        want, _, _, _ = O.partition(hexmap, 'A', [int(s) for s in states])
        got = B.reference_partition(grid, blocked, states)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(P.partition(grid, blocked, states).owner, want)


def test_bench_hex_json_holds_every_row_the_growth_and_the_decisions(tmp_path, capsys):
    args = _args(tmp_path)
    assert B.main(args) == 0
    res = json.loads(args.json.read_text())
    assert res['benchmark'] == 'hex'
    assert res['configuration']['sizes'] == [list(s) for s in SIZES]
    assert res['configuration']['decisions'] == [list(d) for d in DECISIONS]
    rows = res['rows']
    assert [(r['width'], r['height'], r['n_agents']) for r in rows] == [
        (w, h, n) for w, h in SIZES for n in TEAMS
    ]
    for r in rows:
        assert r['n_states'] == 6 * r['width'] * r['height']
        assert r['same_owners'] is True and r['reference_repeats'] == 2
        assert r['partition_repeats'] >= 5
        for key in ('partition_ms', 'one_shot_ms', 'prepare_ms', 'reference_ms'):
            assert math.isfinite(r[key]) and r[key] > 0, key
        assert r['speedup'] == pytest.approx(r['reference_ms'] / r['partition_ms'])
        # building the graph is part of the one-shot call, and costs more than a partition
        assert r['one_shot_ms'] > r['partition_ms']
    big = [r for r in rows if (r['width'], r['height']) == (20, 20)]
    assert all(r['speedup'] > 1 for r in big)  # csgraph beats plain Python at 2400 states
    # the growth table is the rows rearranged
    g = res['growth']
    assert g['sizes'] == [list(s) for s in SIZES] and g['teams'] == list(TEAMS)
    by = {(r['width'], r['height'], r['n_agents']): r['partition_ms'] for r in rows}
    assert g['partition_ms'] == [[by[(w, h, n)] for n in TEAMS] for w, h in SIZES]
    assert g['size_ratio'] == [pytest.approx(by[(20, 20, n)] / by[(12, 10, n)]) for n in TEAMS]
    assert g['team_ratio'] == [pytest.approx(by[(w, h, 4)] / by[(w, h, 2)]) for w, h in SIZES]
    # a full decision: its partition, its DP and more, so slower than a partition alone, and
    # slower still when a new obstacle makes it rebuild its graph and its way home
    decisions = res['decisions']
    assert [(d['width'], d['height'], d['n_agents']) for d in decisions] == list(DECISIONS)
    for d in decisions:
        assert math.isfinite(d['decide_ms']) and d['repeats'] == 5
        assert d['same_decisions'] is True
        assert (d['mode'], d['reason']) == ('NORMAL', 'dp') and d['region_size'] >= 1
        assert d['decide_ms'] > by[(d['width'], d['height'], d['n_agents'])]
        assert d['decide_new_obstacle_ms'] > d['decide_ms']
    assert res['goals'] == {
        '100x100_10_agents_ms<=20': None,
        'decision_100x100_10_agents_ms<=50': None,
    }  # 100 x 100 was not measured
    out = capsys.readouterr().out
    assert '| 20x20 | 4 | 2400 |' in out and '| 12x10 | ' in out
    assert 'Full decision of agent 1' in out and '| 2 agents | 4 agents |' in out


def test_the_goals_read_the_100x100_rows(monkeypatch):
    part = {'width': 100, 'height': 100, 'n_agents': 10, 'partition_ms': 21.0}
    dec = {'width': 100, 'height': 100, 'n_agents': 10, 'decide_ms': 49.0}
    monkeypatch.setattr(B, 'bench_partition', lambda *a: [part])
    monkeypatch.setattr(B, 'bench_decision', lambda *a: [dec])
    parser = argparse.ArgumentParser()
    B.add_arguments(parser)
    res = B.run(parser.parse_args([]))
    assert res['goals'] == {
        '100x100_10_agents_ms<=20': False,
        'decision_100x100_10_agents_ms<=50': True,
    }
    assert res['configuration']['sizes'] == [[30, 30], [50, 50], [100, 100]]
    assert res['configuration']['teams'] == [3, 5, 10]
    assert res['configuration']['decisions'] == [[30, 30, 3], [100, 100, 10]]


def test_a_disagreeing_reference_fails_the_benchmark(tmp_path, monkeypatch, capsys):
    real = B.reference_partition

    def off_by_one(grid, blocked, states, model='A'):
        owner = real(grid, blocked, states, model).copy()
        owner[np.flatnonzero(owner >= 0)[-1]] += 1  # one cell to the next agent
        return owner

    monkeypatch.setattr(B, 'reference_partition', off_by_one)
    args = _args(tmp_path, ['--decisions'])
    assert B.main(args) == 1
    assert 'disagree' in capsys.readouterr().err
    res = json.loads(args.json.read_text())
    assert res['decisions'] == [] and all(r['same_owners'] is False for r in res['rows'])


def test_copies_that_decide_differently_fail_the_benchmark(tmp_path, monkeypatch, capsys):
    calls = iter(range(10**6))
    monkeypatch.setattr(B, '_decision_key', lambda d: next(calls))
    args = _args(tmp_path, ['--ref-repeats', '0'])
    assert B.main(args) == 1
    assert 'decided differently' in capsys.readouterr().err


@pytest.mark.parametrize(
    'text,want', [('30x30:3', (30, 30, 3)), ('100X100:10', (100, 100, 10)), ('7x5:1', (7, 5, 1))]
)
def test_decision_argument(text, want):
    assert B._decision(text) == want


@pytest.mark.parametrize('text', ['30x30', '30x30:0', '30:3', 'ax30:3', '30x30:3:1', '0x30:2'])
def test_decision_argument_rejects(text):
    with pytest.raises(argparse.ArgumentTypeError, match='expected WIDTHxHEIGHT:AGENTS'):
        B._decision(text)


def test_a_team_too_big_for_its_grid_is_refused():
    with pytest.raises(ValueError, match='teams: 7 agents do not fit in 6 cells'):
        B.bench_decision([(4, 3, 7)])
