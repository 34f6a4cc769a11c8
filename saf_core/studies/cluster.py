"""Sweeps and simulated maps on a dask cluster: connect, check and warm the workers, run
the points in batches; the client alone writes the store.

A cluster is a ``dask scheduler`` and any number of ``dask worker`` processes with the
same ``saf-core[distributed]`` installed.  :func:`connect_scheduler` (the CLI's
``--scheduler tcp://HOST:PORT`` or ``SAF_SCHEDULER``) returns a
``dask.distributed.Client`` that ``saf_core.sweep`` and ``saf_core.simulated_map``
accept as ``executor``.  Before the first point runs:

* every worker reports its environment (:func:`worker_environment`): saf_core's version
  and a SHA-256 of its source files, the numba, numpy, scipy and Python versions and
  numba's code-generation settings.  A worker that differs from the client in any of
  them is refused in one line naming it (:class:`ClusterError`), since its rows would
  not be the client's bit for bit; every task checks the fingerprint again, so a worker
  that joins later with other code cannot contribute a row either;
* a worker plugin (``saf_core.studies.cluster_plugin.WarmKernels``) compiles or loads the
  numba kernels once per worker process (also on workers that join or are restarted
  later), not per task.

Points go to the workers in batches (:func:`points_per_task`); a finished batch is
written to the store by the client, atomically, as a local sweep writes a point.  A
worker that dies mid-task (even by SIGKILL) loses nothing: the scheduler runs its tasks
on another worker, and since a point's result does not depend on where it runs the store
equals a local run's.  If the scheduler goes away the sweep stops with
:class:`SchedulerLost` (a ``ConnectionError``) and the store holds every finished
point; Ctrl-C or SIGTERM cancels the sweep's tasks on the cluster before it returns.
"""
from __future__ import annotations

import hashlib
import math
import platform
import re
import sys
import threading
import weakref
from pathlib import Path

#: Seconds to wait for a scheduler to answer (and for a first worker to join).
DEFAULT_TIMEOUT = 10.0
#: A task holds at least this many simulated runs (initial conditions x points; about
#: 1 s of a worker for map cells of 100 initial conditions): the scheduler's cost per
#: task, 18 ms submit-to-result measured on this 2-core machine under load
#: (benchmarks/bench_cluster.py), is then about 2 % of the task.
MIN_RUNS_PER_TASK = 200
#: ... and every worker gets at least this many tasks of a sweep, so that the workers
#: finish together and a killed worker loses little (this also sizes the batches of
#: studies of unknown cost, e.g. ``CodeStudy``).
TASKS_PER_WORKER = 8

_ADDRESS = re.compile(r"^tcp://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(?P<port>\d{1,5})$")


class ClusterError(ValueError):
    """A scheduler that cannot be used: bad address, unreachable, no workers, or workers
    whose environment differs from the client's."""


class SchedulerLost(ConnectionError):
    """The scheduler went away during a sweep (the store holds every finished point)."""


def scheduler_address(scheduler) -> str:
    """``scheduler`` checked: ``tcp://HOST:PORT`` with a port in 1..65535."""
    if not isinstance(scheduler, str):
        raise ClusterError(f"`scheduler` must be an address tcp://HOST:PORT, got "
                           f"{type(scheduler).__name__}")
    text = scheduler.strip()
    match = _ADDRESS.match(text)
    if match is None or not 1 <= int(match.group("port")) <= 65535:
        raise ClusterError(f"`scheduler` must be an address tcp://HOST:PORT (as `dask "
                           f"scheduler` prints it), got {scheduler!r}")
    return text


# -- what a worker must share with the client ----------------------------------------------
_FINGERPRINT = None


def package_fingerprint() -> str:
    """SHA-256 (12 hex digits) of every ``.py`` file of the installed saf_core, with its
    path inside the package: equal on two machines exactly when they run the same code."""
    global _FINGERPRINT
    if _FINGERPRINT is None:
        root = Path(__file__).resolve().parents[1]
        digest = hashlib.sha256()
        for path in sorted(root.rglob("*.py")):
            digest.update(path.relative_to(root).as_posix().encode() + b"\0")
            digest.update(path.read_bytes() + b"\0")
        _FINGERPRINT = digest.hexdigest()[:12]
    return _FINGERPRINT


def worker_environment() -> dict:
    """What decides a point's result bit for bit, as this process has it: saf_core's
    version and source fingerprint, numba (version, JIT and optimisation settings),
    numpy, scipy, Python."""
    from importlib.metadata import PackageNotFoundError, version

    import numba
    import numpy
    import scipy

    try:
        saf = version("saf_core")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        saf = "unknown"
    return {"saf_core": saf, "source": package_fingerprint(), "numba": numba.__version__,
            "numba settings": f"jit={'off' if numba.config.DISABLE_JIT else 'on'} "
                              f"opt={numba.config.OPT}",
            "numpy": numpy.__version__, "scipy": scipy.__version__,
            "python": platform.python_version()}


def environment_mismatch(reports: dict, local: dict) -> str | None:
    """The first worker of ``reports`` (``{address: environment or exception}``) that
    differs from ``local``, as one sentence; None when all agree."""
    bad = []
    for address in sorted(reports):
        report = reports[address]
        if isinstance(report, BaseException):
            why = " ".join(str(report).split()) or type(report).__name__
            bad.append(f"dask worker {address} cannot run saf_core ({type(report).__name__}: "
                       f"{why[:100]}): install saf-core[distributed] {local['saf_core']} there")
            continue
        differs = [f"{key} {report.get(key, '<absent>')} there, {value} here"
                   for key, value in local.items() if report.get(key) != value]
        if differs:
            bad.append(f"dask worker {address} differs from this client ({'; '.join(differs)}): "
                       f"install the same saf-core[distributed] {local['saf_core']} on every "
                       "worker and restart it")
    if not bad:
        return None
    more = len(bad) - 1
    return bad[0] + (f" (and {more} more worker{'s' if more > 1 else ''})" if more else "")


# -- warming the compiled kernels, once per worker process ----------------------------------
_WARM = {}
_WARM_LOCK = threading.Lock()


def warm_kernels() -> dict:
    """Compile (or load from numba's disk cache) every kernel a map cell uses, once per
    process: one small simulation, basin study and map cell per forcing.  Returns
    ``{"seconds": ..., "compiled": n}`` of the first call (``n`` kernels compiled rather
    than loaded from the cache)."""
    with _WARM_LOCK:
        if not _WARM:
            _WARM.update(_warm())
        return dict(_WARM)


def _warm() -> dict:
    import time
    import warnings

    import numpy as np

    start = time.perf_counter()
    from ..averaging import bessel_average, phase_average
    from ..averaging.slowflow import SlowFlow
    from ..design import kernel as design_kernel
    from ..model.chain import Chain
    from ..model.forcing import HeavisideForcing, SignForcing
    from ..resonance import kernel as resonance_kernel
    from ..simulation import kernel as simulation_kernel
    from ..simulation.simulate import simulate
    from .simulated_maps import MapCellStudy

    ch = Chain(masses=[1.0, 0.5, 0.05], stiffnesses=[1.0, 0.8, 0.79], beta=0.02)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for forcing in (SignForcing(0.02), HeavisideForcing(0.05, 0.03)):
            start_state = ([0.01, 0.0, 0.0], [0.0, 0.0, 0.05], (0.0, 20.0))
            # streamed output (t_eval) and dense output (state_at) are separate compiled paths
            simulate(ch, forcing, *start_state, t_eval=np.linspace(0.0, 20.0, 5))
            simulate(ch, forcing, *start_state).state_at([10.0])
            SlowFlow(ch, forcing).rhs(np.array([0.3, 0.2, 0.1]))
            # a map cell: basin study, probes, continuation, locking screen
            MapCellStudy(n_ics=2, probe_ics=1, options={"t_max": 2.0})(ch, forcing)
        design_kernel.modal_log_derivatives(np.zeros(6))   # the design search's modal data
    compiled = 0
    for module in (simulation_kernel, design_kernel, resonance_kernel, bessel_average,
                   phase_average):
        for obj in vars(module).values():
            stats = getattr(obj, "stats", None)
            if stats is not None and hasattr(stats, "cache_misses"):
                compiled += sum(stats.cache_misses.values())
    return {"seconds": round(time.perf_counter() - start, 2), "compiled": compiled}


def warm_if_same_code(fingerprint):
    """:func:`warm_kernels` unless this process runs other saf_core code than
    ``fingerprint`` (the connect check refuses such a worker; warming it would only
    compile kernels no task of this client will run there)."""
    if fingerprint == package_fingerprint():
        warm_kernels()


def _warm_report():
    return {**worker_environment(), "warm": warm_kernels()}


# -- connecting ---------------------------------------------------------------------------
_PREPARED = weakref.WeakKeyDictionary()


def is_dask_client(executor) -> bool:
    """True for a ``dask.distributed.Client`` (not for its ``get_executor()``)."""
    distributed = sys.modules.get("distributed")     # not imported: cannot be a Client
    return distributed is not None and isinstance(executor, distributed.Client)


def connect_scheduler(scheduler, *, timeout: float = DEFAULT_TIMEOUT):
    """A ``dask.distributed.Client`` of the scheduler at ``scheduler``
    (``tcp://HOST:PORT``), its workers checked and warmed (:func:`prepare_cluster`).
    Close it when done (it is a context manager).

    Raises :class:`ClusterError` (a ``ValueError``) for a bad address, a scheduler that
    does not answer within ``timeout`` seconds, a cluster without workers, or workers
    whose environment differs from this process's.

    Examples
    --------
    >>> from saf_core import connect_scheduler
    >>> connect_scheduler("localhost:8786")
    Traceback (most recent call last):
    ...
    saf_core.studies.cluster.ClusterError: `scheduler` must be an address tcp://HOST:PORT (as `dask scheduler` prints it), got 'localhost:8786'
    """
    from .._util.validation import as_positive_scalar

    address = scheduler_address(scheduler)
    timeout = as_positive_scalar(timeout, "timeout")
    try:
        from distributed import Client
    except ImportError:
        raise ClusterError("`scheduler` needs dask.distributed: pip install "
                           "'saf-core[distributed]'") from None
    try:
        client = Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"`scheduler` {address} did not answer within {timeout:g} s "
                           f"({type(exc).__name__}); is `dask scheduler` running there?") from None
    try:
        prepare_cluster(client, timeout=timeout)
    except BaseException:
        client.close()
        raise
    return client


def prepare_cluster(client, *, timeout: float = DEFAULT_TIMEOUT) -> dict:
    """Check every worker of ``client`` against this process (:func:`worker_environment`)
    and warm its kernels (a worker plugin), once per client; returns
    ``{address: report}``."""
    if client in _PREPARED:
        return _PREPARED[client]
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (TimeoutError, OSError):
        raise ClusterError(f"`scheduler` {client.scheduler.address} has no workers (none "
                           f"joined within {timeout:g} s); start `dask worker "
                           f"{client.scheduler.address}` processes") from None
    local = worker_environment()
    mismatch = environment_mismatch(client.run(worker_environment, on_error="return"), local)
    if mismatch:
        raise ClusterError(mismatch)
    from .cluster_plugin import WarmKernels

    client.register_plugin(WarmKernels(), name=WarmKernels.name)
    reports = client.run(_warm_report, on_error="return")
    mismatch = environment_mismatch(
        {a: ({k: v for k, v in r.items() if k != "warm"} if isinstance(r, dict) else r)
         for a, r in reports.items()}, local)
    if mismatch:               # a worker that joined in between
        raise ClusterError(mismatch)
    _PREPARED[client] = reports
    return reports


def describe_cluster(client) -> str:
    """One line: scheduler, workers, saf_core, how the kernels were warmed."""
    reports = prepare_cluster(client)
    warm = [r["warm"] for r in reports.values()]
    compiled = sum(w["compiled"] for w in warm)
    env = next(iter(reports.values()))
    return (f"dask scheduler {client.scheduler.address}: {len(reports)} workers, saf_core "
            f"{env['saf_core']} (source {env['source']}), numba {env['numba']}; kernels "
            f"warmed on every worker in {max(w['seconds'] for w in warm):.1f} s or less"
            + (f" ({compiled} compiled, the rest from numba's cache)" if compiled else
               " (all from numba's cache)"))


def worker_count(client) -> int:
    return len(client.scheduler_info().get("workers", {}))


# -- running a sweep's points ----------------------------------------------------------------
def points_per_task(n_points: int, n_workers: int, runs_per_point: int | None) -> int:
    """Points per task: enough for ``MIN_RUNS_PER_TASK`` runs when a point's cost is
    known (``runs_per_point``, e.g. a study's ``n_ics``), but never so many that a
    worker gets fewer than ``TASKS_PER_WORKER`` tasks."""
    balanced = max(1, math.ceil(n_points / (TASKS_PER_WORKER * max(1, n_workers))))
    if not runs_per_point:
        return balanced
    return min(balanced, max(1, math.ceil(MIN_RUNS_PER_TASK / runs_per_point)))


def evaluate_batch(evaluate, points, fingerprint):
    """``[evaluate(p) for p in points]``: one task on a worker, which refuses to run if its
    saf_core is not the client's (``fingerprint``)."""
    if fingerprint != package_fingerprint():
        raise ClusterError(f"this dask worker runs saf_core source {package_fingerprint()}, "
                           f"the client {fingerprint}: install the same saf-core[distributed]")
    return [evaluate(p) for p in points]


def run_on_cluster(client, points, evaluate, runs_per_point, record):
    """``evaluate(point)`` for every point on ``client``'s cluster, in batches of
    :func:`points_per_task`; ``record({point: row})`` runs in this process for every
    finished batch.  Ctrl-C, SIGTERM or an error cancels the remaining tasks on the
    cluster; a lost scheduler raises :class:`SchedulerLost`."""
    from distributed import as_completed

    from .._util.executor import TerminateAsExit

    prepare_cluster(client)
    size = points_per_task(len(points), worker_count(client), runs_per_point)
    fingerprint = package_fingerprint()
    futures = {}
    try:
        with TerminateAsExit():
            for i in range(0, len(points), size):
                batch = points[i:i + size]
                fut = _talk(client, client.submit, evaluate_batch, evaluate, batch,
                            fingerprint, pure=False)
                futures[fut] = batch
            for fut in as_completed(list(futures), loop=client.loop):
                batch = futures.pop(fut)
                record(dict(zip(batch, _talk(client, fut.result))))
    finally:
        pending = [f for f in futures if not f.done()]
        if pending and client.status == "running":
            try:
                client.cancel(pending, force=True)
            except Exception:  # noqa: BLE001 - the scheduler is gone: nothing to cancel
                pass


def _talk(client, call, *args, **kwargs):
    """``call(*args, **kwargs)`` (a submission or a task's result); a failure that means
    the scheduler is gone becomes :class:`SchedulerLost`, other errors pass."""
    try:
        return call(*args, **kwargs)
    except ClusterError:
        raise
    except Exception as exc:
        if _scheduler_lost(client, exc):
            raise SchedulerLost(f"lost the dask scheduler {client.scheduler.address} "
                                f"({type(exc).__name__}); finished points are in the store: "
                                "run the same command again to resume") from None
        raise


def _scheduler_lost(client, exc) -> bool:
    """Whether ``exc`` (from submitting or collecting a task) means the scheduler is gone."""
    from distributed.comm.core import CommClosedError

    # a task's own error (even an OSError raised on a worker) comes back while the client
    # still runs; a lost scheduler closes the connection and sets the client reconnecting
    return client.status != "running" or isinstance(exc, CommClosedError)
