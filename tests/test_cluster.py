"""Maps and sweeps on a real dask cluster: a `dask scheduler` and two `dask worker`
processes on 127.0.0.1 (loopback only), driven through `saf maps --scheduler`.

Every process is started here and torn down by its PID, also when a test fails
(the fixture's finalizer), and as a last resort the scheduler stops itself after
`--idle-timeout` and the workers after `--death-timeout` without it.  The map is small
(2 x 2 sign cells, few initial conditions) so that the file stays within the CI budget.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

distributed = pytest.importorskip("distributed")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import loopback_cluster  # noqa: E402

from saf_core.cli import main  # noqa: E402
from saf_core.studies.cluster import (ClusterError, connect_scheduler,  # noqa: E402
                                      environment_mismatch, points_per_task,
                                      worker_environment)
from saf_core.studies.simulated_maps import read_map  # noqa: E402
from saf_core.studies.sweeps import read_store  # noqa: E402

#: The small map of these tests: 2 x 2 sign cells of the ci grid's kind.
MAP = ["--fidelity", "ci", "--planes", "sign", "--n-cells", "2", "--n-ics", "12"]
CELLS = 4
#: Columns that time a run: the only ones allowed to differ between runs.
TIMING = ["seconds"]
SAF = [sys.executable, "-m", "saf_core"]
LOOPBACK = loopback_cluster.LOOPBACK
_stop = loopback_cluster._stop


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two workers, processes of their own, torn down by PID."""
    c = loopback_cluster.LoopbackCluster(tmp_path_factory.mktemp("cluster"), n_workers=2,
                                         idle_timeout=900)
    with c:
        c.monitor = c.client()
        try:
            yield c
        finally:
            c.monitor.close()
    assert all(proc.poll() is not None for proc in c.procs)
    psutil = pytest.importorskip("psutil")
    left = [p.cmdline() for p in psutil.Process().children(recursive=True)
            if "dask" in " ".join(p.cmdline()) or "saf_core" in " ".join(p.cmdline())]
    assert not left, f"processes left behind: {left}"


def run_saf(*args, env_extra=None, timeout=240):
    env = {**os.environ, **(env_extra or {})}
    return subprocess.run([*SAF, *args], capture_output=True, text=True, timeout=timeout,
                          env=env, stdin=subprocess.DEVNULL)


@pytest.fixture(scope="module")
def local_map(tmp_path_factory):
    """The small map computed locally (one process) with the same code."""
    out = tmp_path_factory.mktemp("local")
    done = run_saf("maps", *MAP, "--workers", "1", "--no-progress", "--out-dir", str(out))
    assert done.returncode == 0, done.stderr
    frame, settings = read_map(out / "maps_sign.parquet")
    assert len(frame) == CELLS
    return frame


def assert_same_map(store, local):
    frame, _ = read_map(store)
    pd.testing.assert_frame_equal(frame.drop(columns=TIMING), local.drop(columns=TIMING),
                                  check_exact=True)


def test_map_on_the_cluster_equals_the_local_map(cluster, local_map, tmp_path):
    done = run_saf("maps", *MAP, "--scheduler", cluster.address, "--no-progress",
                   "--out-dir", str(tmp_path))
    assert done.returncode == 0, done.stderr + cluster.log("w1") + cluster.log("w2")
    assert "2 workers" in done.stdout and "kernels warmed" in done.stdout
    assert_same_map(tmp_path / "maps_sign.parquet", local_map)
    meta = json.loads((tmp_path / "maps_sign.json").read_text())
    assert meta["last_run_workers"] == 2


def test_sweep_on_the_cluster_equals_the_local_sweep(cluster, tmp_path):
    grid = ["sweep", "--axis", "0.3", "3", "4", "--study", "code", "--no-progress"]
    local = run_saf(*grid, "--workers", "1", "--out", str(tmp_path / "local.csv"))
    remote = run_saf(*grid, "--out", str(tmp_path / "remote.csv"),
                     env_extra={"SAF_SCHEDULER": cluster.address})
    assert local.returncode == 0 and remote.returncode == 0, local.stderr + remote.stderr
    assert remote.stdout.startswith(f"dask scheduler {cluster.address}: 2 workers")
    pd.testing.assert_frame_equal(read_store(tmp_path / "remote.csv"),
                                  read_store(tmp_path / "local.csv"), check_exact=True)


def _wait_for(condition, timeout, what):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def _rows(store):
    try:
        return len(read_store(store))
    except (OSError, ValueError):
        return 0


def test_a_worker_killed_mid_map_loses_nothing(cluster, local_map, tmp_path):
    store = tmp_path / "maps_sign.parquet"
    pids = cluster.monitor.run(os.getpid)
    run = subprocess.Popen([*SAF, "maps", *MAP, "--no-progress", "--out-dir", str(tmp_path)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           env={**os.environ, "SAF_SCHEDULER": cluster.address})
    try:
        # kill a worker while it computes cells of this map (after the first landed)
        victim = {}

        def busy_worker():
            if run.poll() is not None:
                return True
            busy = [a for a, keys in cluster.monitor.processing().items()
                    if any(k.startswith("evaluate_batch") for k in keys)]
            if busy and 1 <= _rows(store) < CELLS:
                victim["address"] = busy[0]
                return True
            return False

        _wait_for(busy_worker, 180, "a worker computing cells")
        assert "address" in victim, "the map ended before a worker could be killed"
        os.kill(pids[victim["address"]], signal.SIGKILL)
        killed_at = _rows(store)
        out, err = run.communicate(timeout=240)
    finally:
        _stop(run)
    assert run.returncode == 0, err
    assert killed_at < CELLS
    name = next(n for n, p in cluster.workers.items() if p.pid == pids[victim["address"]])
    assert cluster.workers[name].wait(timeout=10) == -signal.SIGKILL
    assert_same_map(store, local_map)


def _our_tasks(client):
    return client.run_on_scheduler(
        lambda dask_scheduler: sorted(str(k) for k in dask_scheduler.tasks
                                      if "evaluate_batch" in str(k)))


def _computing(client):
    return any(any("evaluate_batch" in str(k) for k in keys)
               for keys in client.processing().values())


def _sigint_default():
    signal.signal(signal.SIGINT, signal.SIG_DFL)    # as a shell starts a foreground job


def test_ctrl_c_in_the_client_stops_it_with_one_line_and_a_store_to_resume(cluster, tmp_path):
    store = tmp_path / "maps_sign.parquet"
    run = subprocess.Popen([*SAF, "maps", *MAP, "--n-ics", "16", "--scheduler",
                            cluster.address, "--no-progress", "--out-dir", str(tmp_path)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           preexec_fn=_sigint_default)
    try:
        _wait_for(lambda: run.poll() is not None or _computing(cluster.monitor), 180,
                  "the map's first task")
        assert run.poll() is None, run.communicate()
        run.send_signal(signal.SIGINT)
        out, err = run.communicate(timeout=60)
    finally:
        _stop(run)
    assert run.returncode == 130 and err.count("\n") == 1 and "interrupted" in err, err
    _wait_for(lambda: not _our_tasks(cluster.monitor), 30, "the cluster to drop the tasks")
    assert len(read_store(store)) < CELLS        # verified, resumable


def test_ctrl_c_in_an_api_sweep_cancels_its_tasks_while_the_client_stays(cluster, tmp_path):
    import threading

    from saf_core.studies.simulated_maps import MapSettings, simulated_map

    settings = MapSettings.for_plane("sign", n_cells=3, n_ics=16, probe_ics=2,
                                     design={"n_starts": 3})

    def interrupt_when_computing():
        _wait_for(lambda: _computing(cluster.monitor), 180, "a running task")
        os.kill(os.getpid(), signal.SIGINT)

    # Ctrl-C raises KeyboardInterrupt, as in an interactive session; a pytest started as a
    # background job (`make test &`) inherits SIGINT ignored and would never see it
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Thread(target=interrupt_when_computing, daemon=True)
    try:
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            simulated_map(settings, tmp_path / "api.parquet", executor=cluster.monitor,
                          progress=False)
        timer.join(timeout=5)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert cluster.monitor.status == "running"
    _wait_for(lambda: not _our_tasks(cluster.monitor), 10, "the cluster to drop the tasks")
    assert len(read_store(tmp_path / "api.parquet")) < 9


def test_bad_scheduler_addresses_are_one_line_exit_2(tmp_path, capsys, monkeypatch):
    import socket

    with socket.socket() as s:          # a loopback port where nothing listens
        s.bind((LOOPBACK, 0))
        free = s.getsockname()[1]
    cases = [(["--scheduler", "localhost:8786"], "must be an address tcp://HOST:PORT"),
             (["--scheduler", "tcp://127.0.0.1:70000"], "must be an address"),
             (["--scheduler", f"tcp://127.0.0.1:{free}", "--scheduler-timeout", "1"],
              "did not answer within 1 s"),
             (["--scheduler", f"tcp://127.0.0.1:{free}", "--workers", "2"],
              "`workers` counts local processes")]
    for args, match in cases:
        start = time.monotonic()
        code = main(["maps", *MAP, "--no-progress", "--out-dir", str(tmp_path), *args],
                    out=open(os.devnull, "w"))
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and match in err, (args, err)
        assert time.monotonic() - start < 20
    monkeypatch.setenv("SAF_SCHEDULER", "scheduler.example:8786")
    code = main(["sweep", "--axis", "0.3", "3", "2", "--study", "code", "--no-progress",
                 "--out", str(tmp_path / "r.csv")], out=open(os.devnull, "w"))
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "`scheduler`" in err
    assert not list(tmp_path.iterdir())       # refused before any store was made
    with pytest.raises(ClusterError, match="`scheduler` tcp://127.0.0.1:.* did not answer"):
        connect_scheduler(f"tcp://127.0.0.1:{free}", timeout=0.5)
    with pytest.raises(ClusterError, match="`scheduler` must be an address"):
        connect_scheduler(8786)
    with pytest.raises(ValueError, match="`timeout`"):
        connect_scheduler(f"tcp://127.0.0.1:{free}", timeout=-1)


def test_environment_mismatch_names_the_worker_and_what_differs():
    here = worker_environment()
    same = {"tcp://127.0.0.1:1": dict(here), "tcp://127.0.0.1:2": dict(here)}
    assert environment_mismatch(same, here) is None
    other = {**same, "tcp://127.0.0.1:3": {**here, "numba": "0.1"}}
    text = environment_mismatch(other, here)
    assert text.startswith("dask worker tcp://127.0.0.1:3 differs") and "numba 0.1 there" in text
    broken = {**other, "tcp://127.0.0.1:0": ModuleNotFoundError("No module named 'saf_core'")}
    text = environment_mismatch(broken, here)
    assert "tcp://127.0.0.1:0 cannot run saf_core" in text and text.endswith("(and 1 more worker)")


@pytest.mark.parametrize("n, workers, runs, size", [
    (4, 2, 12, 1), (100, 2, 100, 2), (100, 2, 40, 5), (10_000, 2, 1000, 1),
    (1000, 2, 10, 20), (1000, 2, None, 63), (10_000, 100, None, 13)])
def test_points_per_task(n, workers, runs, size):
    assert points_per_task(n, workers, runs) == size


def test_a_worker_with_other_saf_core_code_is_refused_by_name(cluster, tmp_path):
    import shutil

    import saf_core

    alt = tmp_path / "alt"
    shutil.copytree(Path(saf_core.__file__).parent, alt / "saf_core",
                    ignore=shutil.ignore_patterns("__pycache__"))
    with (alt / "saf_core" / "__init__.py").open("a") as fh:
        fh.write("# an edit on one worker only\n")
    before = set(cluster.monitor.scheduler_info()["workers"])
    proc = cluster.add_worker("w3", env={**os.environ, "PYTHONPATH": str(alt)})
    try:
        _wait_for(lambda: len(set(cluster.monitor.scheduler_info()["workers"]) - before) == 1,
                  120, "the third worker")
        (address,) = set(cluster.monitor.scheduler_info()["workers"]) - before
        done = run_saf("maps", *MAP, "--scheduler", cluster.address, "--no-progress",
                       "--out-dir", str(tmp_path))
    finally:
        _stop(proc)
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert f"dask worker {address} differs from this client (source " in done.stderr
    assert not (tmp_path / "maps_sign.parquet").exists()


def test_scheduler_lost_mid_map_stops_the_client_with_one_line_and_it_resumes(
        cluster, local_map, tmp_path):
    store = tmp_path / "maps_sign.parquet"
    run = subprocess.Popen([*SAF, "maps", *MAP, "--scheduler", cluster.address,
                            "--no-progress", "--out-dir", str(tmp_path)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: run.poll() is not None or _rows(store) >= 1, 180, "a first cell")
        assert run.poll() is None, run.communicate()
        cluster.monitor.close()
        cluster.scheduler.kill()
        start = time.monotonic()
        out, err = run.communicate(timeout=120)
        took = time.monotonic() - start
    finally:
        _stop(run)
    assert run.returncode == 1 and err.count("\n") == 1, err
    assert "lost the dask scheduler" in err and "resume" in err
    assert took < 60
    assert 1 <= len(read_store(store)) < CELLS
    resumed = run_saf("maps", *MAP, "--scheduler", "local", "--workers", "1", "--no-progress",
                      "--out-dir", str(tmp_path))
    assert resumed.returncode == 0, resumed.stderr
    assert_same_map(store, local_map)


def test_the_slurm_example_of_the_book_parses_and_makes_a_job_script():
    # as far as a machine without SLURM goes: dask-jobqueue reads the configuration shown
    # in book/cluster.md and writes the job script; nothing is submitted or started
    yaml = pytest.importorskip("yaml")
    pytest.importorskip("dask_jobqueue")
    import dask
    from dask_jobqueue.slurm import SLURMJob

    page = (Path(__file__).resolve().parents[1] / "book" / "cluster.md").read_text()
    blocks = [b.split("\n", 1)[1] for b in page.split("```")[1::2] if b.startswith("yaml")]
    assert len(blocks) == 1
    slurm = yaml.safe_load(blocks[0])["jobqueue"]["slurm"]
    with dask.config.set({f"jobqueue.slurm.{k}": v for k, v in slurm.items()}):
        job = SLURMJob(scheduler=f"tcp://{LOOPBACK}:8786", name="saf-worker",
                       config_name="slurm")
        script = job.job_script()
    lines = script.splitlines()
    assert "#SBATCH --cpus-per-task=8" in lines and "#SBATCH -t 02:00:00" in lines
    assert "#SBATCH --mem=16G" in lines and "#SBATCH -p normal" in lines
    assert any(line.startswith("source $HOME/saf-venv/bin/activate") for line in lines)
    (command,) = [line for line in lines if "distributed.cli.dask_worker" in line]
    assert command.startswith("python3 -m distributed.cli.dask_worker tcp://127.0.0.1:8786")
    assert "--nthreads 1" in command and "--nworkers 8" in command
