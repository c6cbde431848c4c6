"""One runner of independent jobs: in-process, a spawn process pool or a Dask cluster (suite
cells, tune trials, sweep samples)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

from uvdp_mj.core.errors import UvdpInputError

#: environment variables that size the BLAS/OpenMP thread pools of a worker process
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def process_pool(workers: int):
    """A spawn process pool of ``workers`` (None for 1): reused across calls of ``map_jobs``, its
    workers keep the imported modules and the loaded compiled kernels between jobs.

    The workers get single-threaded BLAS (``OPENBLAS_NUM_THREADS`` etc. = 1 unless already set,
    as Dask's nanny does): the compiled loop's small linear algebra goes through OpenBLAS, whose
    helper thread spins between calls and took ≈ 15 % of a core per run — with one worker per
    core, two workers then ran at 0.78 of one's speed each instead of 0.9–0.95.
    """
    if workers <= 1:
        return None
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    for var in BLAS_THREAD_VARS:  # inherited by the spawned workers (this process is unaffected)
        os.environ.setdefault(var, "1")
    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))


def map_jobs(
    fn: Callable[[Any], dict],
    jobs: list,
    workers: int = 1,
    scheduler: str | None = None,
    pool=None,
) -> Iterator[tuple[int, dict]]:
    """(index, fn(job)) as jobs finish: in-process (1 worker), a spawn process pool (``pool``, or
    one made for this call) or a Dask scheduler at ``scheduler``. ``fn`` must be importable (a
    module-level function)."""
    if scheduler:
        try:
            from dask.distributed import Client, as_completed
        except ImportError:
            raise UvdpInputError("--scheduler: needs Dask: pip install 'uvdp-mj[dask]'") from None
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, ValueError, TimeoutError) as exc:
            raise UvdpInputError(f"--scheduler: cannot connect to {scheduler}: {exc}") from None
        with client:
            futures = client.map(fn, jobs, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                yield index[fut.key], fut.result()
        return
    if pool is None and workers <= 1:
        for i, job in enumerate(jobs):
            yield i, fn(job)
        return
    from concurrent.futures import as_completed

    own = pool is None
    pool = process_pool(workers) if own else pool
    try:
        futures = {pool.submit(fn, job): i for i, job in enumerate(jobs)}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    finally:
        if own:
            pool.shutdown()
