"""Where the work of a basin study or a sweep runs: one executor set-up for both."""
from __future__ import annotations

import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager


def _worker_init(parent: int):
    """Pool workers leave Ctrl-C to the parent (which stops them) and exit when the
    parent dies, even by SIGKILL, instead of living on under PID 1."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _stop_now(executor):
    """Stop an own pool at once: pending work cancelled, process workers terminated (a
    running piece of work is abandoned; a sweep computes it again on resume)."""
    processes = list((getattr(executor, "_processes", None) or {}).values())
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    executor.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        proc.join(timeout=5)


class TerminateAsExit:
    """While an own pool runs in the main thread, SIGTERM unwinds like Ctrl-C (so the
    pool is stopped and stores are closed) and then exits with status 143."""

    def __enter__(self):
        self.previous = None
        if threading.current_thread() is threading.main_thread():
            self.previous = signal.signal(signal.SIGTERM, self._raise)
        return self

    @staticmethod
    def _raise(signum, frame):
        raise SystemExit(128 + signum)

    def __exit__(self, *exc):
        if self.previous is not None:
            signal.signal(signal.SIGTERM, self.previous)
        return False


@contextmanager
def executor_for(executor, default_type, n_workers: int):
    """Yield something with ``submit``: ``executor`` itself, the executor of a
    ``dask.distributed.Client`` (its ``get_executor()``), or -- when ``executor`` is
    None -- a new ``default_type(max_workers=n_workers)`` that is shut down on exit.

    An own pool is stopped at once when the block is left by an exception (Ctrl-C,
    SIGTERM, an error): pending work is cancelled and process workers are terminated,
    so none finishes its piece and lives on.  Process workers ignore Ctrl-C (the
    parent handles it) and exit by themselves if the parent is killed.
    """
    own = executor is None
    if own:
        options = {}
        if issubclass(default_type, ProcessPoolExecutor):
            options = {"initializer": _worker_init, "initargs": (os.getpid(),)}
        executor = default_type(max_workers=n_workers, **options)
    elif hasattr(executor, "get_executor"):       # dask.distributed.Client
        executor = executor.get_executor()
    if not hasattr(executor, "submit"):
        raise ValueError("`executor` must be a concurrent.futures.Executor or a dask Client")
    try:
        with TerminateAsExit() if own else _NoSignals():
            yield executor
    except BaseException:
        if own:
            _stop_now(executor)
        raise
    if own:
        executor.shutdown(wait=True, cancel_futures=True)


class _NoSignals:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False
