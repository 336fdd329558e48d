"""The emulated radio: delay, loss and range (coopsearch_sim.core.channel)."""

import numpy as np
import pytest

from coopsearch_sim.core.channel import Channel


@pytest.mark.parametrize('delay', [0, 1, 3])
def test_channel_delivers_after_delay_plus_one(delay):
    ch = Channel(3, delay, 0.0, 0.0, np.random.default_rng(0))
    pos = {1: (0, 0), 2: (1, 1), 3: (2, 2)}
    ch.send(5, 1, 'a', pos)
    ch.send(5, 3, 'c', pos)
    for step in range(6, 6 + delay):
        assert ch.deliver(step) == {}
    assert ch.deliver(6 + delay) == {1: ['c'], 2: ['a', 'c'], 3: ['a']}


def test_range_drops_exactly_the_receivers_out_of_range():
    ch = Channel(3, 0, 0.0, 5.0, np.random.default_rng(0))
    # agent 2 at distance exactly 5 (kept: the limit is inclusive), agent 3 just beyond
    ch.send(0, 1, 'x', {1: (0, 0), 2: (3, 4), 3: (3, 4.1)})
    assert ch.deliver(1) == {2: ['x']}
    assert (ch.sent, ch.dropped) == (2, 1)


def test_losses_are_the_seeded_draws_in_receiver_order():
    """One uniform draw per (message, receiver), receivers in id order: a message is lost when
    its draw is below ``drop``, so the lost messages are known from the seed alone."""
    drop, n = 0.3, 2000
    ch = Channel(3, 0, drop, 0.0, np.random.default_rng(11))
    pos = {1: (0, 0), 2: (0, 0), 3: (0, 0)}
    got = {2: [], 3: []}
    for k in range(n):
        ch.send(k, 1, k, pos)
        for receiver, payloads in ch.deliver(k + 1).items():
            got[receiver].extend(payloads)
    draws = np.random.default_rng(11).random((n, 2))
    assert got[2] == [k for k in range(n) if draws[k, 0] >= drop]
    assert got[3] == [k for k in range(n) if draws[k, 1] >= drop]
    assert ch.dropped == int((draws < drop).sum())
    assert abs(ch.dropped / ch.sent - drop) < 4 * np.sqrt(drop * (1 - drop) / ch.sent)


def test_a_same_step_relay_draws_like_a_send():
    """relay_now reaches the receivers it names (never the sender) now, with the loss and the
    range of a send, drawn from the same stream in receiver order."""
    drop = 0.5
    a = Channel(4, 2, drop, 5.0, np.random.default_rng(4))
    b = Channel(4, 2, drop, 5.0, np.random.default_rng(4))
    pos = {1: (0, 0), 2: (1, 0), 3: (9, 0), 4: (2, 0)}  # agent 3 out of range
    draws = np.random.default_rng(4).random((50, 3))  # receivers 2, 3, 4 of each relay
    for k in range(50):
        reached = a.relay_now(1, k, pos, [4, 3, 2, 1], k)
        b.send(k, 1, k, pos)
        assert reached == sorted(b.deliver(k + 3))
        assert reached == [j for j, u in zip((2, 3, 4), draws[k]) if u >= drop and j != 3]
    assert (a.sent, a.dropped) == (b.sent, b.dropped) and 0 < a.dropped < a.sent
    assert a.deliver(3) == {}  # nothing queued by a relay


def test_no_draw_without_loss():
    """drop = 0 consumes no random numbers, so adding a lossless channel changes no stream."""
    rng = np.random.default_rng(3)
    ch = Channel(2, 0, 0.0, 0.0, rng)
    ch.send(0, 1, 'x', {1: (0, 0), 2: (9, 9)})
    assert rng.random() == np.random.default_rng(3).random()


@pytest.mark.parametrize(
    'kwargs, match',
    [
        pytest.param(dict(n_agents=0), 'n_agents', id='no-agents'),
        pytest.param(dict(delay=-1), r'delay must be an integer >= 0', id='delay-negative'),
        pytest.param(dict(delay=1.5), 'delay', id='delay-float'),
        pytest.param(dict(drop=1.5), r'drop must be a probability in \[0, 1\]', id='drop-high'),
        pytest.param(dict(drop=float('nan')), 'drop', id='drop-nan'),
        pytest.param(dict(range_cells=-1.0), 'range_cells', id='range-negative'),
        pytest.param(dict(range_cells=float('inf')), 'range_cells', id='range-inf'),
        pytest.param(
            dict(rng=np.random.RandomState(0)), 'numpy.random.Generator', id='legacy-rng'
        ),
    ],
)
def test_channel_rejects(kwargs, match):
    args = dict(n_agents=2, delay=0, drop=0.0, range_cells=0.0, rng=np.random.default_rng(0))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        Channel(**args)


def test_an_outage_cuts_exactly_the_links_across_its_group_during_its_steps():
    ch = Channel(4, 0, 0.0, 0.0, np.random.default_rng(0), outages=[(3, 5, [3, 4])])
    pos = {i: (0, 0) for i in range(1, 5)}
    for k in range(8):
        for i in range(1, 5):
            ch.send(k, i, (k, i), pos)
        got = ch.deliver(k + 1)
        for i in range(1, 5):
            senders = {s for _, s in got.get(i, [])}
            across = 3 <= k <= 5
            same_side = {j for j in range(1, 5) if j != i and ((j >= 3) == (i >= 3))}
            assert senders == (same_side if across else set(range(1, 5)) - {i}), (k, i)
    assert ch.dropped == 3 * 8  # 8 cut links (4 agents x 2 across) at each of steps 3, 4, 5
    assert ch.cut(4, 1, 3) and not ch.cut(4, 3, 4) and not ch.cut(6, 1, 3)
    assert ch.relay_now(1, 'x', pos, [2, 3, 4], 4) == [2]  # a same-step relay is cut too


@pytest.mark.parametrize(
    'outages, match',
    [
        ([(5, 4, [1])], r'comms\.outages\[0\]: steps must satisfy 0 <= first <= last'),
        ([(0, 4, [5])], r'comms\.outages\[0\]: the group must be distinct agent ids in \[1, 4\]'),
        ([(0, 4)], r'comms\.outages\[0\] must be \[first_step, last_step, \[agent ids\]\]'),
    ],
)
def test_a_bad_outage_is_refused_by_name(outages, match):
    with pytest.raises(ValueError, match=match):
        Channel(4, 0, 0.0, 0.0, np.random.default_rng(0), outages=outages)
