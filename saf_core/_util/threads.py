"""Numerics whose result must not depend on the BLAS thread count run on one BLAS thread.

OpenBLAS sums some products in an order that depends on its thread count even for tiny
operands: its threaded ``dtpmv`` (triangular packed matrix times vector) splits a 2 x 2
triangle between two threads, so that the product differs in the last bit from the
single-threaded one in 52 of 200 random 2 x 2 cases and in 199 of 200 8 x 8 ones
(scipy 1.17.1's bundled OpenBLAS, 1 thread against 2).  scipy's
SLSQP keeps its quasi-Newton matrix as a packed triangular factor and calls ``dtpmv`` at
every step, so its iterates -- and the inverse design's polish, :mod:`saf_core.design` --
depended on ``OMP_NUM_THREADS``/``OPENBLAS_NUM_THREADS`` in the last bits, and where a
design target lies on a threshold of the paper that was enough to flip the
locking-width screen's verdict on a candidate: ``design_for_q([0.5, 0.5])`` gave chains up
to 75 % apart.  :func:`single_threaded_blas` fixes the count at one for the duration of
such a computation, whatever the environment says.

The limit is process-wide (BLAS libraries have no per-thread setting that every build
honours), so nested and concurrent users share it: it is set when the first enters and
restored when the last leaves.  Meanwhile other threads' BLAS calls run on one thread
too, which changes their speed, not their results beyond what the thread count already
changed.

The exact orbit code (:mod:`saf_core.orbits`) runs on one thread for speed as well: its
BLAS calls are on matrices of size ``2n`` (a few to a few dozen entries a side), where
OpenBLAS's threads cost more than they save -- on two busy cores one 3-DOF orbit took
about four times the CPU time with two threads as with one.  Its public functions are
decorated with ``@single_threaded_blas()``; entering costs about 0.01-0.04 ms (one
``threadpoolctl`` limit and restore), 1-3 % of one 3-DOF orbit, and only the outermost
call pays it (nested users share the limit).
"""
from __future__ import annotations

import threading
from contextlib import contextmanager

_lock = threading.Lock()
_users = 0
_limit = None
_controller = None


def _blas_controller():
    from threadpoolctl import ThreadpoolController

    global _controller
    if _controller is None:
        _controller = ThreadpoolController()
    return _controller


@contextmanager
def single_threaded_blas():
    """Run the block with every loaded BLAS library (numpy's, scipy's) on one thread.

    Used as a context manager, or as a decorator (``@single_threaded_blas()``) that runs
    each call of the function under the limit.

    Examples
    --------
    >>> import numpy as np
    >>> from saf_core._util.threads import single_threaded_blas
    >>> with single_threaded_blas():
    ...     float(np.ones(3) @ np.ones(3))
    3.0
    """
    global _users, _limit
    with _lock:
        if _users == 0:
            _limit = _blas_controller().limit(limits=1, user_api="blas")
        _users += 1
    try:
        yield
    finally:
        with _lock:
            _users -= 1
            if _users == 0:
                _limit.restore_original_limits()
                _limit = None
