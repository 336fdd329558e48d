"""`coopsearch experiment --engine dask` on a real Dask cluster (two worker processes) against
the local process pool: the same runs, the same files."""

import json
import pathlib
import sys
import time

import pytest

from coopsearch_tools import cli
from coopsearch_tools.experiments import jobs, registry

pytestmark = pytest.mark.system

#: The cheapest chapter 3 experiment (20 x 20, 30 steps), with --runs 2.
EXPERIMENT = 'ch3-probabilistic'
N_RUNS = 2 * len(registry.get(EXPERIMENT).variants)

#: results.json fields that hold wall-clock times, which no two runs share.
WALL_TIME_KEYS = frozenset({'wall_time_s', 'decision_time_mean_ms', 'decision_time_median_ms'})


@pytest.fixture(scope='module')
def cluster():
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    ) as c:
        yield c


def _without_wall_times(value):
    if isinstance(value, dict):
        return {k: _without_wall_times(v) for k, v in value.items() if k not in WALL_TIME_KEYS}
    if isinstance(value, list):
        return [_without_wall_times(v) for v in value]
    return value


def _experiment(where, monkeypatch, *engine) -> dict:
    """Run the experiment with its outputs in ``where/out`` (the same relative --out for both
    engines, so the recorded command line is the same); the files by relative path."""
    where.mkdir()
    monkeypatch.chdir(where)
    argv = ['experiment', EXPERIMENT, '--runs', '2', '--seed', '7', '--out', 'out', *engine]
    assert cli.main(argv) == 0
    return {p.relative_to(where / 'out'): p for p in (where / 'out').rglob('*') if p.is_file()}


def test_dask_engine_writes_what_the_local_engine_writes(cluster, tmp_path, monkeypatch):
    t0 = time.monotonic()
    local = _experiment(tmp_path / 'local', monkeypatch, '--jobs', '2')
    t1 = time.monotonic()
    engine = ['--engine', 'dask', '--scheduler', cluster.scheduler_address]
    dask = _experiment(tmp_path / 'dask', monkeypatch, *engine)
    print(f'local {t1 - t0:.1f} s, dask {time.monotonic() - t1:.1f} s')
    # every run went through the cluster's scheduler (its in-process state: LocalCluster)
    assert cluster.scheduler.task_prefixes['run_one'].state_counts['memory'] == N_RUNS
    assert local.keys() == dask.keys()
    csvs = sorted(k for k in local if k.suffix == '.csv')
    assert len(csvs) == N_RUNS  # one CSV per run
    for k in csvs:
        assert dask[k].read_bytes() == local[k].read_bytes(), k
    a, b = (json.loads(d[pathlib.Path('results.json')].read_text()) for d in (local, dask))
    # the cluster has 2 threads: recorded as jobs=2, as the local run's --jobs 2
    assert b['jobs'] == a['jobs'] == 2
    assert a['wall_time_s'] > 0 and b['wall_time_s'] > 0
    assert _without_wall_times(b) == _without_wall_times(a)
    png = next(k for k in local if k.suffix == '.png')
    assert dask[png].read_bytes() == local[png].read_bytes()  # the plot draws no wall time


def _slow_echo():
    """A run that takes its time, ``job = (value, seconds)``, made inside the test: the workers
    cannot import this module, and a local function goes to them by value (cloudpickle)."""

    def slow_echo(job: tuple):
        value, seconds = job
        time.sleep(seconds)
        return value

    return slow_echo


def test_rows_come_back_in_job_order_whichever_worker_finishes_first(cluster, capsys):
    # the first job takes longest: on two workers every other job finishes before it
    job_list = [(0, 1.5), (1, 0.0), (2, 0.0), (3, 0.0), (4, 0.2)]
    with jobs.dask_engine(cluster.scheduler_address) as client:
        assert jobs.cluster_threads(client) == 2
        rows = jobs.run_jobs(_slow_echo(), job_list, 1, 'echo', sys.stderr)
    assert rows == [0, 1, 2, 3, 4]
    assert '5/5' in capsys.readouterr().err  # the bar counted every run


def test_a_failing_run_raises_its_error_here(cluster):
    with jobs.dask_engine(cluster.scheduler_address):
        with pytest.raises(ValueError, match='not enough values to unpack'):
            jobs.run_jobs(_slow_echo(), [(0, 0.0), (1,)], 1, 'echo', sys.stderr)
