"""Where the work of a basin study or a sweep runs: one executor set-up for both."""
from __future__ import annotations

from contextlib import contextmanager


@contextmanager
def executor_for(executor, default_type, n_workers: int):
    """Yield something with ``submit``: ``executor`` itself, the executor of a
    ``dask.distributed.Client`` (its ``get_executor()``), or -- when ``executor`` is
    None -- a new ``default_type(max_workers=n_workers)`` that is shut down on exit
    (pending work cancelled, so an interrupted run stops promptly)."""
    own = executor is None
    if own:
        executor = default_type(max_workers=n_workers)
    elif hasattr(executor, "get_executor"):       # dask.distributed.Client
        executor = executor.get_executor()
    if not hasattr(executor, "submit"):
        raise ValueError("`executor` must be a concurrent.futures.Executor or a dask Client")
    try:
        yield executor
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
