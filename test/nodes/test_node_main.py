"""node_main.die_with_launcher: a child of `coopsearch launch` stops when the launcher is gone,
even when the launcher died before the child could ask the kernel (the check of its parent)."""

import os
import signal
import subprocess
import sys

import pytest
from testing_utils import wait_for

from coopsearch_agent.node_main import PARENT_ENV

CHILD = (
    'import time\n'
    'from coopsearch_agent.node_main import die_with_launcher\n'
    'die_with_launcher()\n'
    'print("alive", flush=True)\n'
    'time.sleep(30)\n'
)

pytestmark = pytest.mark.skipif(not sys.platform.startswith('linux'), reason='PR_SET_PDEATHSIG')


def _child(parent: str | None):
    env = dict(os.environ)
    env.pop(PARENT_ENV, None)
    if parent is not None:
        env[PARENT_ENV] = parent
    return subprocess.Popen(
        [sys.executable, '-c', CHILD], env=env, stdout=subprocess.PIPE, text=True
    )


def test_a_child_whose_launcher_is_already_gone_stops_at_once():
    proc = _child(str(2**22 + 12345))  # not its parent: the launcher that started it has died
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGTERM and out == ''


@pytest.mark.parametrize('parent', [None, 'own'])
def test_a_child_of_a_live_launcher_or_of_no_launcher_runs(parent):
    proc = _child(str(os.getpid()) if parent == 'own' else None)
    try:
        assert proc.stdout.readline() == 'alive\n'
        assert proc.poll() is None
    finally:
        proc.kill()
        proc.communicate()


def test_the_child_stops_when_its_launcher_is_killed():
    # a middle process plays the launcher: it starts the child with its own pid, prints the
    # child's pid and is SIGKILLed; the kernel then sends the child SIGTERM
    middle = (
        'import os, subprocess, sys, time\n'
        f'env = dict(os.environ, {PARENT_ENV}=str(os.getpid()))\n'
        f'p = subprocess.Popen([sys.executable, "-c", {CHILD!r}], env=env,\n'
        '                      stdout=subprocess.PIPE, text=True)\n'
        'assert p.stdout.readline() == "alive\\n"\n'
        'print(p.pid, flush=True)\n'
        'time.sleep(30)\n'
    )
    proc = subprocess.Popen([sys.executable, '-c', middle], stdout=subprocess.PIPE, text=True)
    child = int(proc.stdout.readline())
    proc.kill()
    proc.communicate()
    wait_for(lambda: _gone(child), 20, what='the child to stop after its launcher')


def _gone(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(') ', 1)[1].split()[0] == 'Z'  # exited, not reaped yet
    except FileNotFoundError:
        return True
