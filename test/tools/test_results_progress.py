"""The progress display of `coopsearch run` and `coopsearch launch` (a tqdm bar): what it shows
(step, targets found, live agents, state), on a terminal and in a log."""

import io
import re

from coopsearch_sim.core.world import MissionState, StepRecord
from coopsearch_tools.launcher import Progress


def _rec(step, state=MissionState.RUNNING, found=0, live=3):
    return StepRecord(step, state, 2, found, 1, live, 0, 0, (), (), (), ())


class _Terminal(io.StringIO):
    def isatty(self):
        return True


LINE = re.compile(
    r'step (\d+)/40  found (\d)/2 \(\+1 false\)  live agents (\d)  \[(\w+)\]  \|[# 0-9]{20}\| '
    r'\d\d:\d\d'
)


def test_in_a_log_each_redraw_is_a_line_and_the_last_shows_the_end():
    log = io.StringIO()
    progress = Progress(40, log)
    for k in range(40):
        progress(_rec(k, found=k // 20, live=3 - k // 30))
    progress(_rec(40, MissionState.TIMED_OUT, found=2, live=2))
    progress(_rec(41))  # after the end: ignored
    text = log.getvalue()
    assert '\r' not in text and text.endswith('\n')
    lines = text.splitlines()
    # the first record, then at most one line per LOG_INTERVAL_S (far less than one a step)
    assert 2 <= len(lines) <= 3, lines
    assert LINE.fullmatch(lines[0]).groups() == ('0', '0', '3', 'RUNNING')
    assert LINE.fullmatch(lines[-1]).groups() == ('40', '2', '2', 'TIMED_OUT')


def test_on_a_terminal_it_redraws_in_place():
    tty = _Terminal()
    progress = Progress(40, tty)
    progress(_rec(0))
    progress(_rec(7, MissionState.FINISHED, found=2))
    text = tty.getvalue()
    assert text.startswith('\r') and text.endswith('\n') and text.count('\n') == 1
    assert (
        text.rstrip()
        .rsplit('\r', 1)[-1]
        .startswith('step 7/40  found 2/2 (+1 false)  live agents 3  [FINISHED]')
    )


def test_close_ends_an_unfinished_run_on_its_last_record():
    log = io.StringIO()
    progress = Progress(40, log)
    progress(_rec(0))
    progress(_rec(12, found=1))
    progress.close()
    progress.close()  # idempotent
    assert LINE.fullmatch(log.getvalue().splitlines()[-1]).groups() == ('12', '1', '3', 'RUNNING')


def test_a_mission_without_targets_shows_no_found_count():
    log = io.StringIO()
    progress = Progress(40, log)
    progress(StepRecord(3, MissionState.RUNNING, 0, 0, 0, 3, 0, 0, (), (), (), ()))
    progress.close()
    assert log.getvalue().startswith('step 3/40  live agents 3  [RUNNING]  |')


def test_nothing_is_drawn_before_the_first_record():
    log = io.StringIO()
    Progress(40, log).close()
    assert log.getvalue() == ''
