"""Anti-entropy for the team's maps: which readings an agent holds, and which a teammate lacks.

An agent's maps are a function of the *set* of readings it has fused (fusion is
order-independent for every scenario: see :func:`order_independent`), and every reading is
named by ``(agent_id, seq)``.  Two agents that hold the same set hold the same maps, whatever
the order the readings came in.  So an agent that restarts with empty maps, one that joins
late, and the two sides of a healed radio partition re-converge exactly by exchanging what the
other is missing:

* each agent keeps a :class:`SeqSet` per sender (the seqs it has fused, as disjoint ranges)
  and a :class:`ReadingLog` of the readings themselves;
* it sends its :meth:`ReadingLog.digest` (sender -> ranges) with its share;
* an agent that hears a teammate's digest answers, in its own next shares, with the readings
  the digest lacks (:meth:`ReadingLog.missing`): oldest first, at most ``limit`` per share, and
  only readings old enough that they cannot still be in flight to that teammate
  (``before_step``), so a working channel with delay d causes no resends at all.

Duplicates cost nothing: a reading whose ``(agent_id, seq)`` is already in the set is dropped
as a duplicate, so a reading sent twice (by its author and by a relay) is fused once.

The log keeps every reading of the last ``window`` steps (0: of the whole mission): memory is
O(readings in the window).  A teammate missing a reading older than the window cannot get it
from this agent any more; :attr:`ReadingLog.forgotten` counts what was dropped.
"""

from __future__ import annotations

import bisect

from coopsearch_agent.core.types import Reading

#: Ranges a digest holds per sender at most.  The simulator numbers one sender's readings
#: 1, 2, 3, ... so a complete set is one range; each lost reading splits it once.  Beyond this
#: the oldest ranges are merged in the digest (a teammate then resends nothing for the gaps
#: between them: never a wrong map, at worst a reading not recovered).
MAX_DIGEST_RANGES = 64


class SeqSet:
    """A set of sequence numbers as sorted, disjoint, non-adjacent closed ranges."""

    __slots__ = ('_lo', '_hi', 'count')

    def __init__(self, ranges=()):
        self._lo: list[int] = []
        self._hi: list[int] = []
        self.count = 0
        for lo, hi in ranges:
            for s in range(int(lo), int(hi) + 1):
                self.add(s)

    def __contains__(self, seq: int) -> bool:
        k = bisect.bisect_right(self._lo, seq) - 1
        return k >= 0 and seq <= self._hi[k]

    def __len__(self) -> int:
        return self.count

    @property
    def max(self) -> int:
        """The largest seq held (-1 when empty)."""
        return self._hi[-1] if self._hi else -1

    def add(self, seq: int) -> bool:
        """Add ``seq``; False if it was already held."""
        seq = int(seq)
        k = bisect.bisect_right(self._lo, seq) - 1  # the last range starting at or before seq
        if k >= 0 and seq <= self._hi[k]:
            return False
        joins_left = k >= 0 and self._hi[k] == seq - 1
        joins_right = k + 1 < len(self._lo) and self._lo[k + 1] == seq + 1
        if joins_left and joins_right:
            self._hi[k] = self._hi[k + 1]
            del self._lo[k + 1], self._hi[k + 1]
        elif joins_left:
            self._hi[k] = seq
        elif joins_right:
            self._lo[k + 1] = seq
        else:
            self._lo.insert(k + 1, seq)
            self._hi.insert(k + 1, seq)
        self.count += 1
        return True

    def ranges(self, limit: int | None = None) -> tuple[tuple[int, int], ...]:
        """The ranges ``((lo, hi), ...)``, ascending; with ``limit``, at most that many: the
        oldest are merged into one (which then claims the gaps between them)."""
        out = list(zip(self._lo, self._hi))
        if limit is not None and len(out) > limit:
            keep = out[len(out) - limit + 1 :]
            out = [(out[0][0], out[len(out) - limit][1]), *keep]
        return tuple(out)


def covered(ranges, seq: int) -> bool:
    """Whether ``seq`` lies in one of the sorted disjoint ``ranges`` ``((lo, hi), ...)``."""
    los = [lo for lo, _ in ranges]
    k = bisect.bisect_right(los, seq) - 1
    return k >= 0 and seq <= ranges[k][1]


def check_digest(digest, n_agents: int) -> dict:
    """A teammate's digest as ``{sender: ((lo, hi), ...)}``, checked: senders in
    ``[1, n_agents]``, each sender once, ranges ``0 <= lo <= hi`` ascending and disjoint, at
    most :data:`MAX_DIGEST_RANGES` per sender.  Raises ValueError naming what is wrong."""
    out: dict[int, tuple] = {}
    for sender, ranges in digest.items() if isinstance(digest, dict) else digest:
        sender = int(sender)
        if not 1 <= sender <= n_agents:
            raise ValueError(f'digest: sender {sender} is not an agent id in [1, {n_agents}]')
        if sender in out:
            raise ValueError(f'digest: sender {sender} appears twice')
        ranges = tuple((int(lo), int(hi)) for lo, hi in ranges)
        if len(ranges) > MAX_DIGEST_RANGES:
            raise ValueError(
                f'digest: sender {sender} has {len(ranges)} ranges, at most {MAX_DIGEST_RANGES}'
            )
        prev = -2
        for lo, hi in ranges:
            if not (0 <= lo <= hi and lo > prev + 1):
                raise ValueError(
                    f'digest: sender {sender} ranges must be ascending, disjoint and '
                    f'non-adjacent with 0 <= lo <= hi, got {ranges}'
                )
            prev = hi
        out[sender] = ranges
    return out


class ReadingLog:
    """The readings an agent has fused, by sender and seq, for the last ``window`` steps.

    Parameters
    ----------
    window : int
        Steps of readings kept (readings of steps ``< newest - window`` are forgotten);
        0 keeps every reading of the mission.
    """

    def __init__(self, window: int = 0):
        if isinstance(window, bool) or not isinstance(window, int) or window < 0:
            raise ValueError(f'window must be an integer >= 0 [steps], got {window!r}')
        self.window = window
        self.held: dict[int, SeqSet] = {}  # sender -> seqs fused (forgotten ones included)
        self._readings: dict[int, dict[int, Reading]] = {}  # sender -> seq -> reading
        self._by_step: dict[int, list[tuple[int, int]]] = {}  # step -> keys, for forgetting
        self.newest_step = -1
        self.forgotten = 0
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def holds(self, agent_id: int, seq: int) -> bool:
        s = self.held.get(agent_id)
        return s is not None and seq in s

    def add(self, r: Reading) -> bool:
        """Log a fused reading; False if ``(agent_id, seq)`` was held already (a duplicate)."""
        if not self.held.setdefault(r.agent_id, SeqSet()).add(r.seq):
            return False
        if self.window and r.step < self.newest_step - self.window:
            self.forgotten += 1  # older than the window already: held, not kept
            return True
        self._readings.setdefault(r.agent_id, {})[r.seq] = r
        self._by_step.setdefault(r.step, []).append((r.agent_id, r.seq))
        self._size += 1
        if r.step > self.newest_step:
            self.newest_step = r.step
            self._forget()
        return True

    def _forget(self) -> None:
        if not self.window:
            return
        oldest = self.newest_step - self.window
        for step in [s for s in self._by_step if s < oldest]:
            for sender, seq in self._by_step.pop(step):
                del self._readings[sender][seq]
                self._size -= 1
                self.forgotten += 1

    def digest(self) -> tuple[tuple[int, tuple], ...]:
        """``((sender, ((lo, hi), ...)), ...)`` by ascending sender: every seq fused."""
        return tuple((j, self.held[j].ranges(MAX_DIGEST_RANGES)) for j in sorted(self.held))

    def missing(self, digest, before_step: int, limit: int, n_agents: int) -> list[Reading]:
        """The readings held here that ``digest`` (a teammate's, :func:`check_digest`) lacks,
        of steps ``<= before_step`` (newer ones may still be in flight to it), oldest first by
        ``(step, agent_id, seq)``, at most ``limit``."""
        theirs = check_digest(digest, n_agents)
        out = []
        for sender, readings in self._readings.items():
            ranges = theirs.get(sender, ())
            if ranges == self.held[sender].ranges(MAX_DIGEST_RANGES):
                continue  # the same set (the usual case): nothing to look at
            out.extend(
                r
                for seq, r in readings.items()
                if r.step <= before_step and not covered(ranges, seq)
            )
        out.sort(key=lambda r: (r.step, r.agent_id, r.seq))
        return out[: max(0, int(limit))]
