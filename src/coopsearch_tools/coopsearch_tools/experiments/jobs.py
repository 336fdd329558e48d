"""The loop every experiment runs its runs in: this process, a local process pool, or a Dask
cluster.

Every chapter's experiment calls :func:`run_jobs`; which engine runs the jobs is chosen around
the call, not by the chapters: inside ``with dask_engine(address):`` every :func:`run_jobs`
sends its jobs to the Dask distributed scheduler at ``address`` (``coopsearch experiment NAME
--engine dask --scheduler ADDRESS``), otherwise they run on ``jobs`` local worker processes.
A run is a pure function of its job (a seeded mission), so the engines give the same rows, and
rows always come back in the order of the jobs, whichever worker finished first.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import contextvars

from tqdm import tqdm

#: How long to wait for a Dask scheduler to answer, and then for a first worker [s].
CONNECT_TIMEOUT_S = 10.0

#: The Dask client of the enclosing :func:`dask_engine`, or None: run locally.
_CLIENT: contextvars.ContextVar = contextvars.ContextVar('coopsearch_dask_client', default=None)


class EngineError(RuntimeError):
    """The Dask cluster cannot run the experiment (no scheduler answers, or no worker)."""


@contextlib.contextmanager
def dask_engine(address: str, timeout_s: float = CONNECT_TIMEOUT_S):
    """Run every :func:`run_jobs` inside on the Dask scheduler at ``address``.

    Yields the connected ``distributed.Client``.

    Raises
    ------
    EngineError
        If no scheduler answers at ``address`` within ``timeout_s``, or it has no worker
        within ``timeout_s`` more (the message names the address).
    """
    from distributed import Client

    if not timeout_s > 0:
        raise ValueError(f'timeout_s: must be > 0, got {timeout_s!r}')
    try:
        # set_as_default=False: the client is for run_jobs only, not every dask call after
        client = Client(address, timeout=timeout_s, set_as_default=False)
    except Exception as exc:
        # Beyond the timeout's OSError, whatever else answers on that port makes the handshake
        # fail in its own way (e.g. a MemoryError on a garbage frame length): all of them mean
        # "no Dask scheduler there".
        raise EngineError(
            f'no Dask scheduler answered at {address} within {timeout_s:g} s '
            f'({type(exc).__name__}: {exc})'
        ) from None
    try:
        try:
            client.wait_for_workers(1, timeout=timeout_s)
        except TimeoutError:
            raise EngineError(
                f'the Dask scheduler at {address} has no worker after {timeout_s:g} s '
                f'(start one with: dask worker {address})'
            ) from None
        token = _CLIENT.set(client)
        try:
            yield client
        finally:
            _CLIENT.reset(token)
    finally:
        client.close()


def cluster_threads(client) -> int:
    """How many runs the cluster runs at once: its workers' threads, summed."""
    return sum(client.nthreads().values())


def run_jobs(run, jobs_list: list, jobs: int, name: str, stream) -> list:
    """``[run(job) for job in jobs_list]`` in order, with a tqdm bar named ``name`` on ``stream``:
    every experiment's loop.

    Inside :func:`dask_engine` the runs go to its cluster (``jobs`` is then only what the
    experiment records); otherwise they run on ``jobs`` local worker processes (1: in this one).
    ``run`` and the jobs must be picklable: a module-level function and plain tuples.
    """
    client = _CLIENT.get()
    with tqdm(total=len(jobs_list), desc=name, unit='run', file=stream) as bar:
        if client is not None:
            return _on_dask(client, run, jobs_list, bar)
        rows = []
        if jobs > 1:
            with cf.ProcessPoolExecutor(max_workers=jobs) as pool:
                for row in pool.map(run, jobs_list, chunksize=1):
                    rows.append(row)
                    bar.update()
        else:
            for job in jobs_list:
                rows.append(run(job))
                bar.update()
    return rows


def _on_dask(client, run, jobs_list: list, bar) -> list:
    """The runs on the cluster, the bar advancing as each finishes, the rows in job order."""
    from distributed import as_completed

    # pure=False: every job runs, even two equal ones, and nothing is served from another
    # client's results under the same key
    futures = client.map(run, jobs_list, pure=False)
    index = {f.key: k for k, f in enumerate(futures)}
    rows = [None] * len(jobs_list)
    try:
        for future in as_completed(futures, loop=client.loop):  # not a default client
            rows[index[future.key]] = future.result()  # a run's error is raised here, as locally
            bar.update()
    except BaseException:
        client.cancel(futures)  # the runs still queued do not go on running for nobody
        raise
    return rows
