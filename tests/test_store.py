"""Sweep stores: settings recorded and checked, verified on read, locked, durable, and
sweeps that lose nothing under kill -9 / SIGTERM (issue 10, part 1)."""
from __future__ import annotations

import io
import os
import stat
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import saf_core as saf
from saf_core import StoreError
from saf_core.cli import main
from saf_core import BasinStudy, CodeStudy, ChainFromQ, ChainFromQTilde, sweep

import probe_inputs  # tests/probe_inputs.py, beside reference_averages.py

POINTS = [(0.3,), (1.0,), (3.0,)]


def run_codes(store, build=None, **kwargs):
    with ThreadPoolExecutor(1) as pool:
        return sweep(POINTS, build or ChainFromQ(), CodeStudy(), executor=pool, store=store,
                     progress=False, **kwargs)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_other_settings_are_refused_naming_them_and_overwrite_starts_afresh(tmp_path, suffix):
    store = tmp_path / f"s{suffix}"
    run_codes(store, ChainFromQ(beta=0.02))
    with pytest.raises(StoreError, match=r"other settings \(build\.beta: stored 0\.02, now 0\.05"):
        run_codes(store, ChainFromQ(beta=0.05))
    with pytest.raises(StoreError, match=r"build\.eps"):
        run_codes(store, ChainFromQ(eps=0.03))
    df = run_codes(store, ChainFromQ(beta=0.05), overwrite=True)
    assert df["code"].tolist() == ["SU", "SS", "US"]
    run_codes(store, ChainFromQ(beta=0.05))                     # same settings: resumes


def test_study_parameters_are_part_of_the_identity(tmp_path):
    store = tmp_path / "b.csv"
    sweep([(0.3,)], ChainFromQ(), BasinStudy(n_ics=4, seed=5), executor=ThreadPoolExecutor(1),
          store=store, progress=False)
    with pytest.raises(StoreError, match=r"study\.n_ics: stored 4, now 6"):
        sweep([(0.3,)], ChainFromQ(), BasinStudy(n_ics=6, seed=5), store=store, progress=False)
    with pytest.raises(StoreError, match=r"study\.seed: stored 5, now 0"):
        sweep([(0.3,)], ChainFromQ(), BasinStudy(n_ics=4, seed=0), store=store, progress=False)


def test_cli_settings_mismatch_exits_2_with_one_line_and_overwrite(tmp_path, capsys):
    store = str(tmp_path / "r.csv")
    argv = ["sweep", "--axis", "0.3", "3", "2", "--study", "code", "--workers", "1",
            "--no-progress", "--out", store]
    assert main(argv, out=io.StringIO()) == 0
    capsys.readouterr()
    assert main(argv + ["--beta", "0.05"], out=io.StringIO()) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "build.beta" in err and "--overwrite" in err
    assert main(argv + ["--beta", "0.05", "--overwrite"], out=io.StringIO()) == 0


def test_a_plain_table_is_not_taken_for_a_store(tmp_path):
    store = tmp_path / "plain.csv"
    store.write_text("q1,code,error\n0.3,SU,\n")
    with pytest.raises(StoreError, match="no saf_core settings record"):
        run_codes(store)
    assert run_codes(store, overwrite=True).shape[0] == 3


@pytest.mark.parametrize("kwargs, match", [
    (dict(build=ChainFromQ(), points=[(-0.3,)]), "`q`"),
    (dict(build=ChainFromQTilde(n=2, modes=(1,)), points=[(0.0,)]), "`q_tilde`"),
])
def test_impossible_points_fail_before_any_work(tmp_path, kwargs, match):
    store = tmp_path / "x.csv"
    with pytest.raises(ValueError, match=match):
        sweep(study=CodeStudy(), store=store, progress=False, **kwargs)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("make, match", [
    (lambda: ChainFromQ(beta=0), "`beta`"), (lambda: ChainFromQ(eps=-1), "`eps`"),
    (lambda: ChainFromQ(design={"colour": 1}), "`design`"),
    (lambda: ChainFromQTilde(n=0), "`n`"), (lambda: ChainFromQTilde(modes=(0, 5)), "`modes`"),
    (lambda: ChainFromQTilde(modes=(2, 2)), "`modes`"), (lambda: ChainFromQTilde(x0=float("nan")), "`x0`"),
    (lambda: BasinStudy(n_ics=0), "`n_ics`"), (lambda: BasinStudy(seed=-1), "`seed`"),
    (lambda: BasinStudy(seed=1.5), "`seed`"), (lambda: BasinStudy(options={"nics": 3}), "`options`"),
])
def test_invalid_builder_and_study_parameters(make, match):
    with pytest.raises(ValueError, match=match):
        make()


@pytest.mark.parametrize("names", [("code",), ("error",), ("omega1",)])
def test_point_names_colliding_with_result_columns_are_refused(names):
    with pytest.raises(ValueError, match="`names`.*collide"):
        sweep(POINTS, ChainFromQ(), CodeStudy(), names=names, store=None, progress=False)


def test_study_returning_no_dict_is_a_clear_error():
    with pytest.raises(TypeError, match="`study` must return a dict"):
        sweep(POINTS, ChainFromQ(), lambda ch, f: 3, executor=ThreadPoolExecutor(1), store=None,
              progress=False)


def test_out_is_checked_before_computing(tmp_path, capsys):
    missing = tmp_path / "no" / "such" / "r.csv"
    with pytest.raises(ValueError, match="does not exist"):
        run_codes(missing)
    assert not (tmp_path / "no").exists()                 # no silent mkdir
    for argv in (["sweep", "--axis", "0.3", "3", "2", "--out", str(missing)],
                 ["basins", "--q", "0.3", "--out", str(missing), "--no-progress"],
                 ["basins", "--q", "0.3", "--out", str(tmp_path / "x.txt"), "--no-progress"]):
        assert main(argv, out=io.StringIO()) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "`out`" in err
    assert list(tmp_path.iterdir()) == []


def test_read_only_folder_is_refused_before_computing(tmp_path, monkeypatch):
    folder = tmp_path / "ro"
    folder.mkdir()
    if os.geteuid() != 0:
        folder.chmod(stat.S_IRUSR | stat.S_IXUSR)
    else:  # root ignores permission bits: make the check see what a user would
        real_access = os.access
        monkeypatch.setattr(os, "access", lambda p, mode, **kw: False if Path(p) == folder
                            else real_access(p, mode, **kw))
    try:
        with pytest.raises(ValueError, match="not writable"):
            run_codes(folder / "r.csv")
    finally:
        folder.chmod(0o755)
    assert list(folder.iterdir()) == []


def test_files_honour_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        run_codes(tmp_path / "u.csv")
        run_codes(tmp_path / "u.parquet")
    finally:
        os.umask(old)
    for name in ("u.csv", "u.parquet"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o640


def test_cut_and_flipped_stores_are_refused_naming_the_file(tmp_path):
    injected, survived = probe_inputs.fault_truncate(tmp_path)
    assert injected > 300 and survived == injected
    store = tmp_path / "good.csv"
    store.write_bytes(store.read_bytes()[:-10])
    with pytest.raises(StoreError, match=r"good\.csv.*damaged"):
        run_codes(store)


def test_second_writer_is_refused_at_once_and_the_first_loses_nothing(tmp_path):
    assert probe_inputs.fault_concurrent(tmp_path) == (1, 1)


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_kill_9_at_random_moments_resumes_byte_identical(tmp_path, suffix):
    injected, survived = probe_inputs.fault_kill9(tmp_path, kills=3, seed=3, n_points=10,
                                                  suffix=suffix)
    assert injected >= 1 and survived == injected      # a kill can come after the end


def test_sigkill_sigterm_and_ctrl_c_stop_the_pool_workers_too(tmp_path):
    pytest.importorskip("psutil")
    failures = []
    assert probe_inputs.fault_orphans(tmp_path, failures) == (3, 3), failures


def test_ctrl_c_prints_one_line_and_exits_130(tmp_path, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(saf.studies.sweeps, "sweep", interrupted)
    code = main(["sweep", "--axis", "0.3", "3", "2", "--out", str(tmp_path / "r.csv")],
                out=io.StringIO())
    err = capsys.readouterr().err
    assert code == 130 and err.count("\n") == 1 and "interrupted" in err


def test_full_disk_is_one_line_exit_1(tmp_path, monkeypatch, capsys):
    import errno

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(saf.studies.sweeps, "write_store", full)
    code = main(["sweep", "--axis", "0.3", "3", "2", "--study", "code", "--workers", "1",
                 "--no-progress", "--out", str(tmp_path / "r.csv")], out=io.StringIO())
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "No space left" in err and "r.csv" in err
