"""Sweeps: executors, atomic resumable stores, dask."""
from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pandas as pd
import pytest

import saf_core as saf
from saf_core import BasinStudy, CodeStudy, ChainFromQ, ChainFromQTilde, read_store, sweep

POINTS_2DOF = [(0.3,), (1.0,), (3.0,)]


class CountingBuild:
    """ChainFromQ that counts its calls and can fail at one point (an 'interruption')."""

    def __init__(self, fail_at=None):
        self.inner = ChainFromQ(beta=0.02, eps=0.02)
        self.calls = []
        self.fail_at = fail_at
        self.lock = threading.Lock()

    def names(self, k):
        return self.inner.names(k)

    def __call__(self, point):
        with self.lock:
            self.calls.append(tuple(point))
        if self.fail_at is not None and tuple(point) == self.fail_at:
            raise RuntimeError("interrupted")
        return self.inner(point)


def test_codes_match_direct_evaluation(tmp_path):
    with ThreadPoolExecutor(2) as pool:
        df = sweep(POINTS_2DOF, ChainFromQ(), CodeStudy(), executor=pool,
                   store=tmp_path / "codes.csv", progress=False)
    assert list(df["q1"]) == [0.3, 1.0, 3.0]
    for q, code in zip(df["q1"], df["code"]):
        ch = saf.design_for_q((q,), beta=0.02)
        assert code == saf.stability_code(ch, saf.SignForcing(0.02))
        assert ch.q[0] == pytest.approx(q)
    assert df["code"].tolist() == ["SU", "SS", "US"]       # eq. 8: both stable for 0.5 < q < 2


def test_interrupted_sweep_resumes_without_recomputing(tmp_path):
    store = tmp_path / "run.parquet"
    points = [(0.3,), (0.7,), (1.0,), (1.5,), (3.0,)]
    broken = CountingBuild(fail_at=(1.0,))
    with ThreadPoolExecutor(1) as pool, pytest.raises(RuntimeError, match="interrupted"):
        sweep(points, broken, CodeStudy(), executor=pool, store=store, progress=False)
    saved = read_store(store)
    assert saved["q1"].tolist() == [0.3, 0.7]               # nothing finished was lost
    assert [p.name for p in tmp_path.iterdir()] == ["run.parquet"]   # no temp files left
    resumed = CountingBuild()
    with ThreadPoolExecutor(1) as pool:
        df = sweep(points, resumed, CodeStudy(), executor=pool, store=store, progress=False)
    assert sorted(resumed.calls) == [(1.0,), (1.5,), (3.0,)]
    assert df["q1"].tolist() == [p[0] for p in points]
    again = CountingBuild()
    sweep(points, again, CodeStudy(), executor=ThreadPoolExecutor(1), store=store,
          progress=False)
    assert again.calls == []
    pd.testing.assert_frame_equal(read_store(store), df)


def test_csv_and_parquet_stores_round_trip(tmp_path):
    frames = []
    for name in ("a.csv", "a.parquet"):
        with ThreadPoolExecutor(1) as pool:
            sweep(POINTS_2DOF, ChainFromQ(), CodeStudy(), executor=pool, store=tmp_path / name,
                  progress=False)
        frames.append(read_store(tmp_path / name))
    pd.testing.assert_frame_equal(frames[0], frames[1], check_dtype=False)
    assert frames[0]["error"].tolist() == ["", "", ""]


def test_error_rows_are_retried_on_resume(tmp_path):
    store = tmp_path / "err.csv"
    build = CountingBuild()
    with ThreadPoolExecutor(1) as pool:
        df = sweep([(-1.0,), (1.0,)], build, CodeStudy(), executor=pool, store=store,
                   progress=False)
    assert "`q`" in df["error"][0] and df["error"][1] == ""
    build2 = CountingBuild()
    with ThreadPoolExecutor(1) as pool:
        sweep([(-1.0,), (1.0,)], build2, CodeStudy(), executor=pool, store=store,
              progress=False)
    assert build2.calls == [(-1.0,)]          # the failed point, never the finished one


def test_default_process_pool_runs_basin_study(tmp_path):
    study = BasinStudy(n_ics=12, seed=0)
    df = sweep([(0.3,), (3.0,)], ChainFromQ(), study, n_workers=2, store=tmp_path / "b.parquet",
               progress=False)
    fractions = df[[c for c in df.columns if c.startswith("f_")]]
    np.testing.assert_allclose(fractions.sum(axis=1), 1.0)
    # eq. 6-7: q < 0.5 only mode 1 stable, q > 2 only mode 2
    assert df["modes_reached"].tolist() == ["1", "2"]
    assert df["code"].tolist() == ["SU", "US"]
    direct = saf.basin_fractions(*ChainFromQ()((0.3,)), settings=saf.BasinSettings(n_ics=12, seed=0),
                                 progress=False)
    assert df["f_mode1"][0] == direct.fractions[1]


def test_q_tilde_builder_fixes_the_requested_entries():
    ch, forcing = ChainFromQTilde(n=4, modes=(2, 4))((1.5, 1.2))
    qt = ch.q_tilde(forcing.eps)
    np.testing.assert_allclose(qt[[1, 3]], [1.5, 1.2], rtol=1e-9)
    assert qt[0] < 1 and qt[2] < 1 and forcing.x0 == 0.03
    with pytest.raises(ValueError, match="`point`"):
        ChainFromQTilde()((1.5,))


def test_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        df = sweep(POINTS_2DOF, ChainFromQ(), CodeStudy(), executor=client,
                   store=tmp_path / "dask.parquet", progress=False)
        ch, forcing = ChainFromQ()((1.0,))
        on_dask = saf.basin_fractions(ch, forcing, settings=saf.BasinSettings(n_ics=8),
                                      executor=client, progress=False)
    local = saf.basin_fractions(ch, forcing, settings=saf.BasinSettings(n_ics=8), progress=False)
    np.testing.assert_array_equal(on_dask.labels, local.labels)
    assert df["code"].tolist() == ["SU", "SS", "US"]
    assert read_store(tmp_path / "dask.parquet").shape[0] == 3


@pytest.mark.parametrize("kwargs, match", [
    (dict(points=[]), "`points`"),
    (dict(points=[(0.3,), (0.3, 0.2)]), "`points`"),
    (dict(points=[(np.nan,)]), "`points`"),
    (dict(build="q"), "`build`"),
    (dict(study=3), "`study`"),
    (dict(names=("a", "b")), "`names`"),
    (dict(store="out.txt"), "`store`"),
    (dict(executor="pool"), "`executor`"),
    (dict(n_workers=0), "`n_workers`"),
])
def test_bad_input(kwargs, match):
    args = dict(points=POINTS_2DOF, build=ChainFromQ(), study=CodeStudy(), store=None,
                progress=False)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        sweep(**args)


def test_store_from_another_sweep_is_refused(tmp_path):
    store = tmp_path / "x.csv"
    pd.DataFrame({"other": [1.0]}).to_csv(store, index=False)
    with pytest.raises(ValueError, match="`store`"):
        sweep(POINTS_2DOF, ChainFromQ(), CodeStudy(), store=store, progress=False)
