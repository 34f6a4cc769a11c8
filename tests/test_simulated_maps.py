"""Simulated stability maps: classification, stores, settings, re-simulation; the design
disk cache and the reuse of switched systems they rely on."""
from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import saf_core as saf
from saf_core import _disk_cache
from saf_core._switched import build_switched_system, switched_system
from saf_core.simulated_maps import (MapCellStudy, MapSettings, agreement_summary,
                                     cell_centres, read_map, resimulate, resonance_margin,
                                     settings_path, simulated_map)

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
    ch = saf.design_for_q([1.6, 1.6], beta=0.02)
    row = MapCellStudy(n_ics=30)(ch, SIGN)
    # Table 1 from the q values alone, independent of the chain
    assert row["code"] == saf.stability_code_from_q([1.6, 1.6]) == "SSS"
    assert row["predicted"] == "1,2,3" and row["modes_reached"] == "1,2,3"
    assert row["agree"] and row["reason"] == ""
    assert row["m1"] == ch.masses[0] and row["k3"] == ch.stiffnesses[2]


def test_unreached_stable_mode_is_a_tiny_basin():
    # Two initial conditions cannot reach all three stable modes of an SSS cell; the
    # probe started on the missing cycle stays there, so its basin exists.
    ch = saf.design_for_q([1.6, 1.6], beta=0.02)
    row = MapCellStudy(n_ics=2)(ch, SIGN)
    assert not row["agree"] and row["missing"]
    assert row["reason"] == "tiny basin"
    assert all(float(v.split(":")[1]) >= 0.5 for v in row["probe_fraction"].split(";"))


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
    check = resimulate(frame, stored, n_cells=1)
    assert check["fresh"].tolist() == check["stored"].tolist()
    assert check["max_fraction_change"].tolist() == [0.0]
    assert check["chain_rel_change"].max() < 1e-12


@pytest.mark.parametrize("kwargs, match", [({"plane": "tilde"}, "`plane`"),
                                           ({"n_cells": 0}, "`n_cells`"),
                                           ({"n_ics": 2.5}, "`n_ics`")])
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
    assert any(s.get("masses") == ch.masses.tolist() for s in stored)
    # an unreadable entry is recomputed, never trusted
    for f in files:
        f.write_text("{not json")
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
    assert any("error" in json.loads(f.read_text()) for f in tmp_path.rglob("*.json"))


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
    with pytest.raises((TypeError, ValueError), match="`ch`"):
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
    assert settings.n_cells == 2 and len(frame) == 4
    # every cell's prediction is Table 1 from its q values alone
    for _, row in frame.iterrows():
        assert row["code"] == saf.stability_code_from_q([row["q1"], row["q2"]])
        assert row["agree"] == (row["predicted"] == row["modes_reached"])
        assert row["agree"] or row["reason"]
