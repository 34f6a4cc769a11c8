"""A real dask cluster on this machine, for the tests and benchmarks: a ``dask scheduler``
and ``dask worker`` processes bound to 127.0.0.1 only, each stopped by its PID.

Every listening socket is on the loopback address: the scheduler's HTTP server too
(``--dashboard-address``; without it ``dask scheduler`` serves it on every interface,
even with ``--no-dashboard``).  Workers run without a nanny (``--no-nanny``), so one
``dask worker`` is one process: SIGKILL of that PID is the death of a worker, and
nothing is left behind.  As a last resort against orphans (this process killed before
it could stop them) the scheduler stops itself after ``--idle-timeout`` seconds without
tasks (a connected client does not count: keep it longer than any pause between maps)
and workers exit when their scheduler is gone.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

LOOPBACK = "127.0.0.1"
DASK = [sys.executable, "-m", "dask"]


def _stop(proc: subprocess.Popen):
    """Terminate, then kill, and reap one process."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


class LoopbackCluster:
    """``with LoopbackCluster(folder, n_workers=2) as cluster``: ``cluster.address`` is
    the scheduler's ``tcp://127.0.0.1:PORT``; logs go to ``folder``."""

    def __init__(self, folder, n_workers: int = 2, *, idle_timeout: int = 3600):
        self.folder = Path(folder)
        self.n_workers = n_workers
        self.idle_timeout = idle_timeout
        self.procs: list[subprocess.Popen] = []
        self.workers: dict[str, subprocess.Popen] = {}
        self.scheduler = None
        self.address = None

    def _start(self, args, name, env=None):
        # its own session: a Ctrl-C meant for the caller does not reach it (stop() does);
        # started in its log folder, as `python -m` puts the working directory first on
        # the import path
        log = (self.folder / f"{name}.log").open("wb")
        proc = subprocess.Popen([*DASK, *args], stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True, env=env,
                                cwd=self.folder)
        log.close()
        self.procs.append(proc)
        return proc

    def start(self, timeout: float = 60.0):
        scheduler_file = self.folder / "scheduler.json"
        self.scheduler = self._start(
            ["scheduler", "--host", LOOPBACK, "--port", "0", "--no-dashboard",
             "--dashboard-address", f"{LOOPBACK}:0", "--idle-timeout", str(self.idle_timeout),
             "--scheduler-file", str(scheduler_file)], "scheduler")
        deadline = time.monotonic() + timeout
        while True:
            try:
                self.address = json.loads(scheduler_file.read_text())["address"]
                break
            except (OSError, ValueError, KeyError):
                if self.scheduler.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError("dask scheduler did not start:\n" + self.log("scheduler"))
                time.sleep(0.1)
        if not self.address.startswith(f"tcp://{LOOPBACK}:"):
            raise RuntimeError(f"the scheduler listens on {self.address}, not on {LOOPBACK}")
        for i in range(self.n_workers):
            self.add_worker(f"w{i + 1}")
        return self

    def add_worker(self, name: str, env=None) -> subprocess.Popen:
        """One more ``dask worker`` process (one thread, no nanny) named ``name``."""
        (self.folder / name).mkdir(exist_ok=True)
        proc = self._start(
            ["worker", self.address, "--host", LOOPBACK, "--nthreads", "1", "--nworkers", "1",
             "--no-nanny", "--no-dashboard", "--dashboard-address", f"{LOOPBACK}:0",
             "--death-timeout", "60", "--name", name,
             "--local-directory", str(self.folder / name)], name, env)
        self.workers[name] = proc
        return proc

    def client(self, n_workers: int | None = None, timeout: float = 120.0):
        """A plain ``distributed.Client`` of this cluster, once ``n_workers`` (default:
        all started) have joined."""
        import distributed

        client = distributed.Client(self.address, timeout=30, set_as_default=False)
        try:
            client.wait_for_workers(self.n_workers if n_workers is None else n_workers,
                                    timeout=timeout)
        except BaseException:
            client.close()
            raise
        return client

    def log(self, name: str) -> str:
        path = self.folder / f"{name}.log"
        return path.read_text(errors="replace")[-3000:] if path.exists() else ""

    def stop(self):
        """Stop every process started here, workers first; all are reaped on return."""
        for proc in reversed(self.procs):
            _stop(proc)

    def __enter__(self):
        try:
            return self.start()
        except BaseException:
            self.stop()
            raise

    def __exit__(self, *exc):
        self.stop()
        return False
