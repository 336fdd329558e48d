"""`coopsearch experiment`'s engine options: what is refused before anything runs, and a Dask
scheduler that does not answer or has no worker (the cluster runs themselves:
test/system/test_experiment_dask.py)."""

import socket
import time

import pytest

from coopsearch_tools import cli
from coopsearch_tools.experiments import jobs
from coopsearch_tools.verbs.experiment import scheduler_address


@pytest.mark.parametrize(
    'argv,message',
    [
        pytest.param(
            ['--engine', 'dask'],
            '--scheduler: required with --engine dask',
            id='dask-without-scheduler',
        ),
        pytest.param(
            ['--scheduler', 'tcp://127.0.0.1:8786'],
            '--scheduler: only with --engine dask',
            id='scheduler-local',
        ),
        pytest.param(
            ['--connect-timeout', '3'],
            '--connect-timeout: only with --engine dask',
            id='timeout-local',
        ),
        pytest.param(
            ['--engine', 'dask', '--scheduler', 'tcp://127.0.0.1:8786', '--jobs', '2'],
            '--jobs: only with --engine local',
            id='jobs-dask',
        ),
    ],
)
def test_engine_options_that_do_not_fit_exit_2_naming_the_option(argv, message, tmp_path, capsys):
    out = tmp_path / 'out'
    t0 = time.monotonic()
    assert cli.main(['experiment', 'ch3-geometric', '--out', str(out), *argv]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists() and time.monotonic() - t0 < 5  # refused before any connection or run


@pytest.mark.parametrize(
    'text,message',
    [
        pytest.param('http://host:8786', "PROTOCOL one of ['tcp'", id='http'),
        pytest.param('host', 'HOST:PORT', id='no-port'),
        pytest.param('tcp://host:0', 'PORT in [1, 65535]', id='port-0'),
        pytest.param('tcp://host:65536', 'PORT in [1, 65535]', id='port-too-big'),
        pytest.param('tcp://ho st:8786', 'HOST:PORT', id='space'),
    ],
)
def test_a_malformed_scheduler_address_is_refused_by_argparse(text, message, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(['experiment', 'ch3-geometric', '--engine', 'dask', '--scheduler', text])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert 'argument --scheduler' in err and message in err and repr(text) in err


@pytest.mark.parametrize(
    'text,address',
    [
        ('10.0.0.5:8786', 'tcp://10.0.0.5:8786'),
        ('tcp://node-1.lab:8786', 'tcp://node-1.lab:8786'),
        ('tls://[::1]:8786', 'tls://[::1]:8786'),
    ],
)
def test_a_scheduler_address_without_protocol_is_tcp(text, address):
    assert scheduler_address(text) == address


def _closed_port() -> int:
    """A local TCP port nobody listens on (bound once by us, then released)."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_exits_2_within_the_timeout(tmp_path, capsys):
    address = f'tcp://127.0.0.1:{_closed_port()}'
    out = tmp_path / 'out'
    argv = ['experiment', 'ch3-geometric', '--out', str(out), '--engine', 'dask']
    t0 = time.monotonic()
    assert cli.main([*argv, '--scheduler', address, '--connect-timeout', '1']) == 2
    elapsed = time.monotonic() - t0
    err = capsys.readouterr().err
    assert f'--scheduler: no Dask scheduler answered at {address} within 1 s' in err
    assert 1 <= elapsed < 10 and not out.exists()


def test_a_scheduler_without_workers_is_a_clear_error():
    distributed = pytest.importorskip('distributed')
    # in this process (threads, no worker): only the scheduler answers
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as c:
        with pytest.raises(jobs.EngineError, match=f'{c.scheduler_address} has no worker after'):
            with jobs.dask_engine(c.scheduler_address, timeout_s=0.5):
                pytest.fail('the engine must not start without a worker')


def test_the_engine_is_only_used_inside_its_block():
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(
        n_workers=1, processes=False, threads_per_worker=1, dashboard_address=None
    ) as c:
        with jobs.dask_engine(c.scheduler_address):
            assert jobs.run_jobs(abs, [-3, 1, -2], 1, 'abs', None) == [3, 1, 2]
        assert c.scheduler.task_prefixes['abs'].state_counts['memory'] == 3
        assert jobs.run_jobs(abs, [-4], 1, 'abs', None) == [4]  # in this process again
        assert c.scheduler.task_prefixes['abs'].state_counts['memory'] == 3


@pytest.mark.parametrize('timeout_s', [0, -1.0, float('nan')])
def test_a_timeout_that_is_not_positive_is_refused(timeout_s):
    with pytest.raises(ValueError, match='timeout_s: must be > 0'):
        with jobs.dask_engine('tcp://127.0.0.1:8786', timeout_s):
            pass
