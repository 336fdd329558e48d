"""Anti-entropy (core.search.resync): SeqSet and ReadingLog against brute-force oracles (Python
sets and a linear scan), and the digest's checks."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopsearch_agent.core.search.resync import (
    MAX_DIGEST_RANGES,
    ReadingLog,
    SeqSet,
    check_digest,
    covered,
)
from coopsearch_agent.core.types import Reading


def ranges_of(values: set) -> tuple:
    """Maximal runs of consecutive integers, ascending: the oracle of SeqSet.ranges()."""
    out = []
    for v in sorted(values):
        if out and out[-1][1] == v - 1:
            out[-1][1] = v
        else:
            out.append([v, v])
    return tuple((lo, hi) for lo, hi in out)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(0, 60), max_size=80))
def test_seqset_holds_exactly_what_was_added_as_maximal_runs(values):
    s, seen = SeqSet(), set()
    for v in values:
        assert s.add(v) == (v not in seen)  # False exactly for a repeat
        seen.add(v)
    assert s.ranges() == ranges_of(seen)
    assert len(s) == len(seen) and s.max == (max(seen) if seen else -1)
    for v in range(-1, 62):
        assert (v in s) == (v in seen)
        assert covered(s.ranges(), v) == (v in seen)
    assert SeqSet(s.ranges()).ranges() == s.ranges()  # rebuilt from its ranges


def test_a_digest_of_too_many_ranges_merges_the_oldest_claiming_their_gaps():
    s = SeqSet()
    for v in range(0, 2 * (MAX_DIGEST_RANGES + 5), 2):  # 69 single-seq ranges
        s.add(v)
    r = s.ranges(MAX_DIGEST_RANGES)
    assert len(r) == MAX_DIGEST_RANGES
    assert r[1:] == s.ranges()[-(MAX_DIGEST_RANGES - 1) :]  # the newest kept as they are
    assert r[0] == (0, s.ranges()[-MAX_DIGEST_RANGES][1])  # the oldest six merged into one


@pytest.mark.parametrize(
    'digest, match',
    [
        ({0: ((1, 2),)}, r'sender 0 is not an agent id in \[1, 3\]'),
        ({4: ((1, 2),)}, r'sender 4 is not an agent id in \[1, 3\]'),
        (((1, ((1, 2),)), (1, ((5, 6),))), 'sender 1 appears twice'),
        ({1: ((3, 2),)}, 'ascending, disjoint and non-adjacent'),
        ({1: ((1, 4), (3, 8))}, 'ascending, disjoint and non-adjacent'),
        ({1: ((1, 4), (5, 8))}, 'ascending, disjoint and non-adjacent'),  # adjacent: one run
        ({1: ((-1, 2),)}, 'ascending, disjoint and non-adjacent'),
        ({1: tuple((3 * k, 3 * k) for k in range(MAX_DIGEST_RANGES + 1))}, 'ranges, at most'),
    ],
)
def test_a_bad_digest_is_refused_naming_what_is_wrong(digest, match):
    with pytest.raises(ValueError, match=match):
        check_digest(digest, 3)


def reading(agent, step, seq):
    return Reading(agent, step, seq, 0.5, 0.5, 0, np.array([seq % 7]), np.array([0]))


@st.composite
def logs(draw):
    """Readings of 3 agents (seq = step + 1, as the simulator numbers them), the subsets two
    agents hold, and a window."""
    steps = draw(st.integers(1, 25))
    every = [reading(a, k, k + 1) for k in range(steps) for a in (1, 2, 3)]
    index = st.integers(0, len(every) - 1)
    mine = [every[i] for i in draw(st.lists(index, unique=True, max_size=len(every)))]
    theirs = [every[i] for i in draw(st.lists(index, unique=True, max_size=len(every)))]
    return mine, theirs, draw(st.integers(0, 30)), draw(st.integers(-1, 25))


@settings(max_examples=300, deadline=None)
@given(logs(), st.integers(1, 80))
def test_missing_is_what_the_teammate_lacks_oldest_first(case, limit):
    mine, theirs, window, before = case
    log, other = ReadingLog(window), ReadingLog()
    for r in mine:
        assert log.add(r) and not log.add(r)  # a second copy is a duplicate
    for r in theirs:
        other.add(r)
    newest = max((r.step for r in mine), default=-1)
    kept = [r for r in mine if not window or r.step >= newest - window]
    assert len(log) == len(kept) and log.forgotten == len(mine) - len(kept)
    held = {(r.agent_id, r.seq) for r in theirs}
    want = sorted(
        (r for r in kept if r.step <= before and (r.agent_id, r.seq) not in held),
        key=lambda r: (r.step, r.agent_id, r.seq),
    )[:limit]
    assert log.missing(other.digest(), before, limit, 3) == want
    # forgotten readings stay held: a late copy of one is still a duplicate
    assert all(log.holds(r.agent_id, r.seq) for r in mine)


def test_a_bad_window_is_refused():
    with pytest.raises(ValueError, match=r'window must be an integer >= 0 \[steps\], got -1'):
        ReadingLog(-1)
