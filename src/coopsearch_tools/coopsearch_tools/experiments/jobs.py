"""The loop every experiment runs its runs in."""

from __future__ import annotations

import concurrent.futures as cf

from tqdm import tqdm


def run_jobs(run, jobs_list: list, jobs: int, name: str, stream) -> list:
    """``[run(job) for job in jobs_list]`` in order, on ``jobs`` worker processes (1: in this
    one), with a tqdm bar named ``name`` on ``stream``: every experiment's loop."""
    rows = []
    with tqdm(total=len(jobs_list), desc=name, unit='run', file=stream) as bar:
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
