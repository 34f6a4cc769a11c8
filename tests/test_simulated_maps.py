"""Simulated stability maps: classification, stores, settings, re-simulation; the design
disk cache and the reuse of switched systems they rely on."""
from __future__ import annotations

import dataclasses
import json
import warnings
from concurrent.futures import ThreadPoolExecutor
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

import saf_core as saf
from saf_core._util import disk_cache as _disk_cache
from saf_core.simulation.switched import build_switched_system, switched_system
from saf_core import MapCellStudy, MapSettings, read_map, simulated_map
from saf_core.studies.simulated_maps import (CI_GRID, DRIFT, SLOW_EFOLDS, _continued,
                                             _label0_reasons, _off_prediction, _probe_ics,
                                             agreement_summary, cell_centres,
                                             resimulate, resonance_margin, settings_path)

SIGN = saf.SignForcing(0.02)


class _Omega:
    def __init__(self, *w):
        self.omega = np.array(w, float)


@pytest.mark.parametrize("ratio, odd, every", [(2.0, 1 / 3, 0.0), (2.7, 0.1, 0.1),
                                               (4.4, 0.12, 0.1), (1.63, 1 - 1.63 / 3, 0.185)])
def test_resonance_margin_by_hand(ratio, odd, every):
    # sign forcing has odd harmonics only, Heaviside every integer
    heav = saf.HeavisideForcing(0.05, 0.03)
    assert resonance_margin(_Omega(1.0, ratio), SIGN) == pytest.approx(abs(odd), abs=1e-3)
    assert resonance_margin(_Omega(1.0, ratio), heav) == pytest.approx(min(
        abs(ratio / k - 1) for k in range(1, 6)), abs=1e-12)
    assert resonance_margin(_Omega(1.0, ratio), heav) == pytest.approx(every, abs=1e-3)


def test_cell_centres_avoid_table1_boundaries():
    q = cell_centres(0.1, 3.1, 30)
    assert q[0] == pytest.approx(0.15) and q[-1] == pytest.approx(3.05)
    ratios = (q[None, :] / q[:, None]).ravel()
    for threshold in (0.5, 2.0):
        assert np.min(np.abs(q - threshold)) > 0.04
        assert np.min(np.abs(ratios - threshold)) > 1e-3


def test_agreeing_cell_reports_table1_prediction():
    # (1.6, 1.6), the cell used here before issue #18, agrees no longer: the exact mode-1
    # cycle of its chain is unstable and its runs end on steady mixed-mode motion
    ch = saf.design_for_q([1.05, 0.65], beta=0.02)
    row = MapCellStudy(n_ics=30)(ch, SIGN)
    # Table 1 from the q values alone, independent of the chain
    assert row["code"] == saf.stability_code_from_q([1.05, 0.65]) == "SSS"
    assert row["predicted"] == "1,2,3" and row["modes_reached"] == "1,2,3"
    assert row["agree"] and row["reason"] == ""
    assert row["m1"] == ch.masses[0] and row["k3"] == ch.stiffnesses[2]


def test_unreached_stable_mode_is_a_tiny_basin():
    # Two initial conditions cannot reach all three stable modes of an SSS cell; the
    # probe started on the missing cycle stays there, so its basin exists.
    ch = saf.design_for_q([1.05, 0.65], beta=0.02)
    row = MapCellStudy(n_ics=2)(ch, SIGN)
    assert not row["agree"] and row["missing"]
    assert row["reason"] == "tiny basin"
    assert all(float(v.split(":")[1]) >= 0.5 for v in row["probe_fraction"].split(";"))


def test_amplitude_off_needs_ratio_beyond_amp_rtol():
    # A run labelled 0 counts as "amplitude off" only when it passes every test of mode
    # k's label but the amplitude (frequency of omega_k, the other mode at its forced
    # level) and A_k/A_k* is more than amp_rtol (10 %) from 1: at 0.98 the amplitude
    # agrees and the run is labelled 0 for another reason.
    ch = saf.design_for_q([1.6], beta=0.02)
    labeller = saf.LimitCycleLabeller(ch, SIGN)
    A1, A2 = labeller._A_star
    quiet2, quiet1 = labeller._levels[0, 1], labeller._levels[1, 0]
    w1, w2 = ch.omega
    runs = SimpleNamespace(
        labels=np.array([0, 0, 0, 0, 1, 0, 0, 0]),
        amplitudes=np.array([[0.98 * A1, quiet2], [1.3 * A1, quiet2], [0.7 * A1, 0.0],
                             [1.3 * A1, 0.0], [1.3 * A1, 0.0], [quiet1, 1.25 * A2],
                             [1.095 * A1, 0.0], [1.3 * A1, 10 * quiet2]]),
        frequency=np.array([w1, w1, 1.005 * w1, 1.5 * w1, w1, w2, w1, w1]))
    off, ratio = _off_prediction(ch, SIGN, runs, amp_rtol=0.1, freq_rtol=0.01, other_factor=3.0)
    # in order: amplitude within 10 %, off, off, wrong frequency, labelled, off (mode 2),
    # within 10 %, other mode far above its forced level (a mixed state)
    assert off.tolist() == [False, True, True, False, False, True, False, False]
    np.testing.assert_allclose(ratio[off], [1.3, 0.7, 1.25])
    assert np.isnan(ratio[~off]).all()


def test_continuation_tells_transients_from_settled_states():
    # Stopped after two decay times, most runs from the sampled ball not yet on a cycle
    # are still on their way: continued for a quarter more, they reach a label or move
    # by more than DRIFT.  Runs on a limit cycle after 40 decay times move by less (the
    # ripple of the instantaneous modal amplitudes), so DRIFT separates the two.
    ch = saf.design_for_q([1.6, 1.6], beta=0.02)
    opts = {"n_workers": 1, "progress": False}
    short = {**opts, "window": 0.5}
    early = saf.basin_fractions(ch, SIGN, settings=saf.BasinSettings(n_ics=8, seed=1, t_max=2.0,
                                                                     settle=False, window=0.5),
                                **opts)
    on_the_way = np.flatnonzero(early.labels == 0)
    assert on_the_way.size >= 4
    drift, later = _continued(ch, SIGN, early, on_the_way, short, t_max=2.0)
    assert ((drift > DRIFT) | (later != 0)).sum() > on_the_way.size / 2
    late = saf.basin_fractions(ch, SIGN, settings=saf.BasinSettings(n_ics=4, seed=1, settle=False),
                               **opts)
    assert (late.labels > 0).all()
    drift, labels = _continued(ch, SIGN, late, [0, 1, 2, 3], opts, t_max=40.0)
    assert (drift < DRIFT).all() and labels.tolist() == late.labels.tolist()


def test_missing_mode_whose_probes_settle_off_amplitude_is_amplitude_off():
    # Near q~2 = 2 no sampled run reaches mode 2's cycle at the first-order amplitude, and
    # the probes started on it end at about 1.3 A_2* with every other test of the label
    # passed, and stay there when continued: "amplitude off", not "slow transient".
    heav = saf.HeavisideForcing(0.05, 0.03)
    ch = saf.design_for_q_tilde([None, 1.9375, None, 1.3125], eps=0.05, beta=0.02)
    opts = {"n_workers": 1, "progress": False}
    probe = saf.basin_fractions(ch, heav, ics=_probe_ics(ch, heav, 2, 4, seed=2), **opts)
    assert probe.fractions[2] < 0.5          # not a tiny basin
    off, ratio = _off_prediction(ch, heav, probe, amp_rtol=0.1, freq_rtol=0.01,
                                 other_factor=3.0)
    assert off.all() and (ratio > 1.2).all()
    drift, labels = _continued(ch, heav, probe, np.arange(4), opts, t_max=40.0)
    assert (drift < DRIFT).all() and (labels == 0).all()
    reasons = _label0_reasons(ch, heav, probe, off, opts, MapCellStudy().basin_settings(), 4,
                              locked=True)
    assert reasons == {"amplitude off"}


def test_slow_efolds_threshold_is_what_was_measured():
    # tools/slow_efolds_evidence.py: runs still on a predicted-unstable cycle at the time
    # limit left it later only in cells with few e-foldings in the time limit, never in
    # cells with more; the threshold must lie between the two.
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "book" / "data" / "maps_slow_efolds.json"
    evidence = json.loads(path.read_text())
    summary = evidence["summary"]
    assert summary["late_departures"] >= 3
    assert summary["slow_efolds_lower_bound"] < SLOW_EFOLDS <= summary["slow_efolds_upper_bound"]
    late = [r for r in evidence["runs"] if r["left"] and r["t_leave"] > 40.0]
    assert max(r["efolds_in_time_limit"] for r in late) == pytest.approx(
        summary["slow_efolds_lower_bound"], abs=0.01)
    assert min(r["efolds_to_leave"] for r in late) > summary["slow_efolds_lower_bound"]


def test_map_store_resumes_refuses_other_settings_and_resimulates(tmp_path):
    store = tmp_path / "maps_sign.parquet"
    settings = MapSettings.for_plane("sign", n_cells=1, n_ics=12)
    with ThreadPoolExecutor(1) as pool:
        first = simulated_map(settings, store=store, executor=pool, progress=False)
        again = simulated_map(settings, store=store, executor=pool, progress=False)
    assert len(first) == 1 and first["q1"].tolist() == [1.6]
    assert again.drop(columns="seconds").equals(first.drop(columns="seconds"))
    meta = json.loads(settings_path(store).read_text())
    assert meta["settings"] == settings.to_dict()
    frame, stored = read_map(store)
    assert stored == settings
    assert agreement_summary(frame)["cells"] == 1
    with pytest.raises(ValueError, match="`store` .* other settings"):
        simulated_map(MapSettings.for_plane("sign", n_cells=1, n_ics=13), store=store,
                      progress=False)
    # a store from before the designer's screen (its JSON names none) was designed without it
    legacy = {k: v for k, v in settings.to_dict().items() if k != "screen"}
    settings_path(store).write_text(json.dumps({"settings": legacy}))
    assert read_map(store)[1] == dataclasses.replace(settings, screen="off")
    with pytest.raises(ValueError, match="`store` .* other settings"):
        simulated_map(settings, store=store, progress=False)
    settings_path(store).write_text(json.dumps(meta))
    check = resimulate(frame, stored, n_cells=1)
    assert check["fresh"].tolist() == check["stored"].tolist()
    assert check["max_fraction_change"].tolist() == [0.0]
    assert check["chain_rel_change"].max() < 1e-12


@pytest.mark.parametrize("kwargs, match", [({"plane": "tilde"}, "`plane`"),
                                           ({"n_cells": 0}, "`n_cells`"),
                                           ({"n_ics": 2.5}, "`n_ics`"),
                                           ({"screen": "on"}, "`screen` must be one of"),
                                           ({"design": {"screen": "off"}}, "`design` must not")])
def test_map_settings_reject_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MapSettings(**kwargs)


def test_simulated_map_needs_settings():
    with pytest.raises(ValueError, match="`settings`"):
        simulated_map({"plane": "sign"})


# -- the design disk cache ----------------------------------------------------------------
def test_design_disk_cache_round_trip(tmp_path, monkeypatch):
    monkeypatch.setenv("SAF_CACHE_DIR", str(tmp_path))
    q = [0.8123456]
    ch = saf.design_for_q(q, beta=0.031)
    files = list(tmp_path.rglob("*.json"))
    assert files, "a design must leave a cache entry"
    stored = [json.loads(f.read_text()) for f in files]
    assert any(s["value"].get("masses") == ch.masses.tolist() for s in stored)
    # an unreadable entry is recomputed, never trusted
    for f in files:
        f.write_text("{not json")
    saf.design_for_q.cache_clear()
    with pytest.warns(saf.DiskCacheWarning, match="not JSON"):
        again = saf.design_for_q(q, beta=0.031)
    np.testing.assert_array_equal(again.masses, ch.masses)


def test_disk_cache_can_be_switched_off(tmp_path, monkeypatch):
    monkeypatch.setenv("SAF_CACHE_DIR", "off")
    assert _disk_cache.cache_root() is None
    cache = _disk_cache.DiskCache("x", "f")
    cache.put(["k"], {"v": 1})
    assert cache.get(["k"]) is None
    monkeypatch.setenv("SAF_CACHE_DIR", str(tmp_path))
    cache.put(["k"], {"v": 1})
    assert cache.get(["k"]) == {"v": 1}
    assert cache.get(["other"]) is None
    # another fingerprint (edited code) never sees the entry
    assert _disk_cache.DiskCache("x", "g").get(["k"]) is None


def test_unreachable_design_error_is_cached_and_raised_again(tmp_path, monkeypatch):
    monkeypatch.setenv("SAF_CACHE_DIR", str(tmp_path))
    for _ in range(2):
        with pytest.raises(saf.DesignError, match="`q` .* is not reachable"):
            saf.design_for_q([1e-4, 1e4], beta=0.02, n_starts=2)
    assert any("error" in json.loads(f.read_text())["value"] for f in tmp_path.rglob("*.json"))


# -- switched systems reused ----------------------------------------------------------------
def test_switched_system_is_shared_by_equal_chains_only():
    a = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)
    b = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)
    c = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.021)
    assert switched_system(a, SIGN) is switched_system(b, SIGN)
    assert switched_system(a, SIGN) is not switched_system(c, SIGN)
    assert switched_system(a, SIGN) is not switched_system(a, saf.SignForcing(0.03))
    heav = saf.HeavisideForcing(0.05, 0.03)
    assert switched_system(a, heav) is not switched_system(a, saf.HeavisideForcing(0.05, 0.02))
    fresh = build_switched_system(a, heav)
    for cached_arr, fresh_arr in zip(switched_system(a, heav).kernel, fresh.kernel):
        np.testing.assert_array_equal(cached_arr, fresh_arr)


def test_switched_system_rejects_bad_arguments():
    with pytest.raises((TypeError, ValueError), match="`chain`"):
        switched_system("chain", SIGN)
    ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.05)
    with pytest.raises((TypeError, ValueError), match="`forcing`"):
        switched_system(ch, 0.02)


def test_make_maps_ci_grid_end_to_end(tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "tools" / "make_maps.py"
    spec = importlib.util.spec_from_file_location("make_maps", path)
    make_maps = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_maps)
    assert make_maps.main(["--fidelity", "ci", "--planes", "sign", "--workers", "1",
                           "--out-dir", str(tmp_path)]) == 0
    frame, settings = read_map(tmp_path / "maps_sign.parquet")
    assert settings == MapSettings.for_plane("sign", **CI_GRID["sign"])
    assert settings.n_cells == 3 and len(frame) == 9
    # every cell's prediction is Table 1 from its q values alone
    for _, row in frame.iterrows():
        assert row["code"] == saf.stability_code_from_q([row["q1"], row["q2"]])
        assert row["agree"] == (row["predicted"] == row["modes_reached"])
        assert row["agree"] or row["reason"]


def test_a_cell_without_a_chain_clear_of_locking_says_so_in_its_row_not_in_a_warning():
    # chapter 4's (2.05, 1.2): every candidate chain has modes 2-3 inside a 1:1 locking
    # width (tests/test_design.py); (1.14, 1.19) has a clear chain
    settings = MapSettings.for_plane("sign", n_cells=1, n_ics=6, probe_ics=2)
    build, study = settings.builder(), settings.study()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        locked, forcing = build((2.05, 1.2))
        clear, _ = build((1.14, 1.19))
    with pytest.warns(saf.AveragingValidityWarning, match="clear of locking"):
        designed = saf.design_for_q([2.05, 1.2], beta=settings.beta)
    np.testing.assert_array_equal(locked.masses, designed.masses)
    rows = [study(ch, forcing) for ch in (locked, clear)]
    assert [bool(r["clear_of_locking"]) for r in rows] == [False, True]
    assert agreement_summary(pd.DataFrame(rows))["not clear of locking"] == 1
