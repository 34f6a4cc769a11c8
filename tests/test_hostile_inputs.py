"""Issue 20: the surfaces added after the validation module (resonance, simulated maps, the
design cache, user labellers) as hard to break as the old ones.  Each item of the issue,
with the message naming the argument; the worst ones (hangs, NaN, wrong answers served
silently) first."""
from __future__ import annotations

import errno
import io
import json
import math
import os
import subprocess
import sys
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import saf_core as saf
from saf_core.cli import main
from saf_core.resonance.screen import locking_screen
from saf_core.studies import simulated_maps as sm
from saf_core.studies.store import StoreError, StoreLock
from saf_core.studies.sweeps import ChainFromQ, CodeStudy, sweep

ROOT = Path(__file__).resolve().parents[1]
TWO = saf.two_dof_chain(1.05, 1.95, beta=0.02)
SIGN = saf.SignForcing(0.02)
RF = saf.ResonantSlowFlow(TWO, SIGN, modes=(1, 2), ratio=(1, 1))
A = [1.0, 0.1]
SMALL = saf.Chain([1.0, 0.05], [1.0, 0.79], beta=0.02)


def _quick(call, seconds=5.0):
    start = time.perf_counter()
    call()
    assert time.perf_counter() - start < seconds


# -- worst: hangs, NaN, silent wrong answers -----------------------------------------------
@pytest.mark.parametrize("call", [
    lambda: saf.near_resonances(TWO, SIGN, max_order=10**5),
    lambda: saf.near_resonances(TWO, SIGN, max_order=10**9),
    lambda: saf.near_resonances(TWO, SIGN, max_order=2**70),
    lambda: saf.resonant_stability_code(TWO, SIGN, max_order=10**9),
    lambda: locking_screen(TWO, SIGN, max_order=10**9),
])
def test_a_huge_max_order_is_refused_at_once(call):
    def refused():
        with pytest.raises(ValueError, match="`max_order` must be an integer <= 12"):
            call()
    _quick(refused, 2.0)


def test_every_order_up_to_the_cap_is_searched():
    # the nearest coprime p/r with r <= p <= max_order, against a brute force over fractions
    from saf_core.resonance.screen import nearest_ratio

    rng = np.random.default_rng(3)
    for x in rng.uniform(1.0, 13.0, 200):
        for order in (1, 3, 12):
            best = min(((p, r) for p in range(1, order + 1) for r in range(1, p + 1)
                        if math.gcd(p, r) == 1), key=lambda pr: abs(math.log(x * pr[1] / pr[0])))
            assert nearest_ratio(x, order) == best
    with pytest.raises(ValueError, match="`max_order`"):
        nearest_ratio(1.5, 13)
    assert nearest_ratio(1.05, 3) == (1, 1) and nearest_ratio(1.05, 12) == (12, 11)


@pytest.mark.parametrize("call, match", [
    (lambda: RF.jacobian(A, 0.3, rel_step=0), "`rel_step`"),
    (lambda: RF.psi_average(A, nodes=0), "`nodes`"),
    (lambda: RF.psi_average(A, nodes=-3), "`nodes`"),
    (lambda: RF.locked_points(tol=-1), "`tol`"),
    (lambda: RF.locked_points(tol=math.nan), "`tol`"),
    (lambda: RF.rhs([1e-320, 1.0], 0.3), "`A`"),
    (lambda: RF.rhs([1.0, 1e-320], 0.3), "`A`"),
])
def test_no_nan_or_infinity_from_the_resonant_flow(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_the_smallest_pair_amplitudes_with_a_finite_phase_rate_still_work():
    dA, dpsi = RF.rhs([1e-300, 1.0], 0.3)
    assert np.all(np.isfinite(dA)) and math.isfinite(dpsi)


class FixedLabeller:
    """A user labeller returning ``make(k)`` for ``k`` states."""

    def __init__(self, make):
        self.make = make

    def label_states(self, x, v, frequency=None):
        return self.make(len(x))


@pytest.mark.parametrize("make, match", [
    (lambda k: np.full(k, -7), r"FixedLabeller.*-7.*0\.\.2"),
    (lambda k: np.full(k, np.nan), "FixedLabeller.*integers"),
    (lambda k: np.full(k, 99), r"FixedLabeller.*99.*0\.\.2"),
    (lambda k: np.full(k, 1.5), "FixedLabeller.*integers"),
    (lambda k: np.ones(k - 1, dtype=int), r"FixedLabeller.*\d+ labels for \d+ states"),
    (lambda k: None, "FixedLabeller"),
    (lambda k: np.ones((k, 2), dtype=int), "FixedLabeller"),
    (lambda k: ["a"] * k, "FixedLabeller.*integers"),
    (lambda k: np.full(k, True), "FixedLabeller.*integers"),
])
def test_a_labellers_output_is_checked_and_the_labeller_named(make, match):
    with pytest.raises(ValueError, match="`labeller` " + match):
        saf.basin_fractions(SMALL, SIGN, saf.BasinSettings(n_ics=4), labeller=FixedLabeller(make), n_workers=1,
                            progress=False)


def test_a_labeller_with_integer_labels_in_range_is_used_as_it_is():
    bf = saf.basin_fractions(SMALL, SIGN, saf.BasinSettings(n_ics=4), labeller=FixedLabeller(
        lambda k: np.full(k, 2, dtype=np.int32)), n_workers=1, progress=False)
    assert bf.counts[2] == 4


# -- the design disk cache -----------------------------------------------------------------
DESIGN = dict(beta=0.02, resonance_tol=0.2, screen="off", n_starts=1)


def _design_entry(tmp_path, monkeypatch):
    from saf_core.design.cache import entry_path

    monkeypatch.setenv("SAF_CACHE_DIR", str(tmp_path))
    saf.design_for_q.cache_clear()
    chain = saf.design_for_q([1.2345], **DESIGN)
    path = entry_path(saf.design_for_q, [1.2345], **DESIGN)
    assert path.exists()
    saf.design_for_q.cache_clear()
    return chain, path


def _tamper(path, change):
    record = json.loads(path.read_text())
    record["value"] = change(record["value"])
    path.write_text(json.dumps(record))


@pytest.mark.parametrize("change, reason", [
    (lambda v: {**v, "masses": [1, 1], "stiffnesses": [1, 1]}, "q"),
    (lambda v: {"masses": v["masses"]}, "keys"),
    (lambda v: {**v, "masses": [1, 1, 1], "stiffnesses": [1, 1, 1]}, "masses"),
    (lambda v: {**v, "masses": ["a", 1]}, "masses"),
    (lambda v: [1, 2], "record"),
    (lambda v: {**v, "beta": 0.5}, "beta"),
    (lambda v: {"error": 5}, "error"),
    (lambda v: {**v, "masses": [float("nan"), 1.0]}, "masses"),
    (lambda v: {**v, "warnings": [3]}, "warnings"),
])
def test_a_bad_cache_entry_is_dropped_and_recomputed_with_one_warning(tmp_path, monkeypatch,
                                                                       change, reason):
    good, path = _design_entry(tmp_path, monkeypatch)
    _tamper(path, change)
    with pytest.warns(saf.DiskCacheWarning, match=f"{path.name}.*{reason}") as caught:
        chain = saf.design_for_q([1.2345], **DESIGN)
    assert len([w for w in caught if issubclass(w.category, saf.DiskCacheWarning)]) == 1
    np.testing.assert_array_equal(chain.masses, good.masses)
    np.testing.assert_array_equal(chain.stiffnesses, good.stiffnesses)
    plain = saf.Chain(chain.masses, chain.stiffnesses, chain.beta)
    assert abs(plain.q[0] / 1.2345 - 1) < 1e-10
    saf.design_for_q.cache_clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error", saf.DiskCacheWarning)    # the entry was replaced
        saf.design_for_q([1.2345], **DESIGN)


@pytest.mark.parametrize("text", ["", "{", "[1, 2]", '{"value": {}}', "null"])
def test_a_malformed_cache_file_is_dropped_and_recomputed(tmp_path, monkeypatch, text):
    good, path = _design_entry(tmp_path, monkeypatch)
    path.write_text(text)
    with pytest.warns(saf.DiskCacheWarning, match=path.name):
        chain = saf.design_for_q([1.2345], **DESIGN)
    np.testing.assert_array_equal(chain.masses, good.masses)


def test_a_cache_entry_of_other_code_or_other_arguments_is_not_served(tmp_path, monkeypatch):
    good, path = _design_entry(tmp_path, monkeypatch)
    record = json.loads(path.read_text())
    path.write_text(json.dumps({**record, "fingerprint": "0" * 64}))
    with pytest.warns(saf.DiskCacheWarning, match="code version"):
        saf.design_for_q([1.2345], **DESIGN)
    saf.design_for_q.cache_clear()
    path.write_text(json.dumps({**record, "key": [[1.5], record["key"][1]]}))
    with pytest.warns(saf.DiskCacheWarning, match="other arguments"):
        saf.design_for_q([1.2345], **DESIGN)


def test_a_tampered_q_tilde_entry_is_verified_too(tmp_path, monkeypatch):
    from saf_core.design.cache import entry_path

    monkeypatch.setenv("SAF_CACHE_DIR", str(tmp_path))
    options = dict(eps=0.05, beta=0.02, resonance_tol=0.2, screen="off", n_starts=1)
    saf.design_for_q_tilde.cache_clear()
    good = saf.design_for_q_tilde([1.5, None], **options)
    path = entry_path(saf.design_for_q_tilde, [1.5, None], **options)
    saf.design_for_q_tilde.cache_clear()
    _tamper(path, lambda v: {**v, "stiffnesses": [v["stiffnesses"][0] * 2, v["stiffnesses"][1]]})
    with pytest.warns(saf.DiskCacheWarning, match="q_tilde"):
        chain = saf.design_for_q_tilde([1.5, None], **options)
    np.testing.assert_array_equal(chain.stiffnesses, good.stiffnesses)


BLAS_CHILD = r"""
import json, sys
import saf_core as saf
out = []
for q in json.loads(sys.argv[1]):
    ch = saf.design_for_q(q, beta=0.02)
    out.append([ch.masses.tolist(), ch.stiffnesses.tolist()])
for qt in json.loads(sys.argv[2]):
    ch = saf.design_for_q_tilde(qt, eps=0.05, beta=0.02)
    out.append([ch.masses.tolist(), ch.stiffnesses.tolist()])
print(json.dumps([[m.hex() for m in row] for pair in out for row in pair]))
"""


def test_designs_do_not_depend_on_the_blas_thread_count():
    # (0.5, 0.5) and (2.0,) lie on thresholds of Table 1, [2.0, None] on q~ = 2 (Table 3);
    # the others are ordinary points.  Before the fix (0.5, 0.5) gave chains up to 75 %
    # apart under OMP_NUM_THREADS=1 and the default.
    qs = json.dumps([[0.5, 0.5], [2.0], [0.75], [1.067, 0.422]])
    qts = json.dumps([[2.0, None], [None, 1.55, None, 1.55]])
    results = []
    for threads in (None, "1"):
        env = dict(os.environ, SAF_CACHE_DIR="off")
        for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            env.pop(name, None)
            if threads:
                env[name] = threads
        run = subprocess.run([sys.executable, "-c", BLAS_CHILD.replace("m.hex()", "float(m).hex()"),
                              qs, qts], capture_output=True, text=True, env=env, timeout=900,
                             cwd=ROOT)
        assert run.returncode == 0, run.stderr[-2000:]
        results.append(run.stdout.strip().splitlines()[-1])
    assert results[0] == results[1]


# -- simulated maps ------------------------------------------------------------------------
TINY = dict(n_cells=1, n_ics=2, probe_ics=1, design={"n_starts": 1}, screen="off")


def _tiny_map(store, **changes):
    settings = sm.MapSettings.for_plane("sign", **{**TINY, **changes})
    with ThreadPoolExecutor(1) as pool:
        return sm.simulated_map(settings, store=store, executor=pool, progress=False)


def test_a_store_without_its_settings_is_refused(tmp_path):
    store = tmp_path / "m.csv"
    _tiny_map(store)
    sm.settings_path(store).unlink()
    with pytest.raises(ValueError, match="`store` .*m.csv.* has no settings file m.json"):
        _tiny_map(store, n_cells=2)
    with pytest.raises(ValueError, match="`store` .*m.json.* missing"):
        sm.read_map(store)
    assert sm.read_store(store).shape[0] == 1           # the finished cell is kept


@pytest.mark.parametrize("text", ['{"settings": {"plane": "sig', "", "[1]", '{"cells": 1}'])
def test_damaged_settings_json_is_one_clear_error(tmp_path, text):
    store = tmp_path / "m.csv"
    _tiny_map(store)
    sm.settings_path(store).write_text(text)
    for call in (lambda: sm.read_map(store), lambda: _tiny_map(store)):
        with pytest.raises(ValueError, match="`store` .*m.json.* damaged"):
            call()


def test_read_map_refuses_more_rows_than_its_grid_has(tmp_path):
    store = tmp_path / "m.csv"
    _tiny_map(store, n_cells=2)
    meta = json.loads(sm.settings_path(store).read_text())
    meta["settings"]["n_cells"] = 1
    sm.settings_path(store).write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="`store` .*4 rows.*1 cells"):
        sm.read_map(store)


@pytest.mark.parametrize("changes, match", [
    (dict(beta=-1), "`beta`"), (dict(beta=math.nan), "`beta`"), (dict(eps=0), "`eps`"),
    (dict(x0=math.nan), "`x0`"), (dict(seed=-1), "`seed`"), (dict(seed="a"), "`seed`"),
    (dict(options=5), "`options`"), (dict(options={"bogus": 1}), "`options`"),
    (dict(design={"bogus": 1}), "`design`"), (dict(design=None), "`design`"),
    (dict(design={"resonance_tol": 0.5}), "`resonance_tol`"),
    (dict(n_cells=10**6), "`n_cells`"), (dict(n_ics=10**9), "`n_ics`"),
    (dict(plane=None), "`plane`"),
])
def test_map_settings_are_checked(changes, match):
    with pytest.raises(ValueError, match=match):
        sm.MapSettings(**changes)


@pytest.mark.parametrize("stored, match", [
    (None, "`stored` must be a dict"), ([1], "`stored` must be a dict"),
    ({"n_cells": 2, "colour": "red"}, r"`stored` has unknown settings \['colour'\]"),
])
def test_map_settings_from_stored_are_checked(stored, match):
    with pytest.raises(ValueError, match=match):
        sm.MapSettings.from_stored(stored)


def test_valid_stored_settings_read_back_equal():
    settings = sm.MapSettings.for_plane("heaviside", n_cells=4, design={"n_starts": 3})
    assert sm.MapSettings.from_stored(json.loads(json.dumps(settings.to_dict()))) == settings


@pytest.mark.parametrize("store, match", [
    (1.5, "`store` must be a file name"), ("m.txt", "`store` must end in"),
    ("no/such/m.csv", "`store` folder .* does not exist"),
])
def test_a_bad_map_store_is_refused_before_any_file_is_written(tmp_path, monkeypatch, store,
                                                              match):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=match):
        _tiny_map(store)
    assert list(tmp_path.iterdir()) == []


def test_a_refused_run_leaves_no_settings_claim(tmp_path):
    store = tmp_path / "m.csv"
    with StoreLock(store):            # another run holds the store: this one is refused
        with pytest.raises(StoreError, match="another"):
            _tiny_map(store)
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    assert len(_tiny_map(store)) == 1                     # the next valid run is not refused


def test_a_second_make_maps_is_refused_in_one_line(tmp_path):
    store = tmp_path / "maps_sign.parquet"
    with StoreLock(store):
        run = subprocess.run([sys.executable, "tools/make_maps.py", "--fidelity", "ci",
                              "--planes", "sign", "--out-dir", str(tmp_path)],
                             capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert run.returncode == 2, run.stderr
    assert run.stderr.count("\n") == 1 and "another" in run.stderr and "Traceback" not in run.stderr


# -- labellers, sweeps, slow flow ------------------------------------------------------------
LABELLER = saf.LimitCycleLabeller(SMALL, SIGN)


@pytest.mark.parametrize("call, match", [
    (lambda: LABELLER.label_states(np.zeros((2, 2)), np.zeros((2, 2)), [1, 2, 3]), "`frequency`"),
    (lambda: LABELLER.label_states(np.zeros((2, 2)), np.zeros((2, 2)), "x"), "`frequency`"),
    (lambda: LABELLER.label_run(None), "`result`"),
    (lambda: sweep([(0.3,)], lambda p: 1, CodeStudy(), store=None,
                   executor=ThreadPoolExecutor(1), progress=False), "`build` must return"),
    (lambda: sweep([(0.3,)], lambda p: 1, CodeStudy(), store=None, n_workers=1,
                   progress=False), "`build` .*picklable"),
    (lambda: saf.SlowFlow(SMALL, SIGN).jacobian([0.1, 0.1], tol=10), "`tol`"),
    (lambda: ChainFromQ(design={"resonance_tol": 0.5}), "`resonance_tol`"),
    (lambda: ChainFromQ(design={"screen": "maybe"}), "`screen`"),
    (lambda: ChainFromQ(design={"n_starts": 0}), "`n_starts`"),
])
def test_bad_inputs_of_labellers_sweeps_and_the_slow_flow(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_a_sweep_that_cannot_write_its_lock_leaves_no_lock_and_names_the_store(tmp_path,
                                                                               monkeypatch):
    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "pwrite", full)
    store = tmp_path / "r.csv"
    with pytest.raises(OSError, match="r.csv.*No space left"):
        sweep([(0.3,)], ChainFromQ(), CodeStudy(), store=store, progress=False)
    assert list(tmp_path.iterdir()) == []


# -- resonance: named errors ---------------------------------------------------------------
@pytest.mark.parametrize("call, match", [
    (lambda: saf.ResonantSlowFlow(TWO, SIGN, modes=(1.5, 2)), "`modes`"),
    (lambda: saf.ResonantSlowFlow(TWO, SIGN, modes=None), "`modes`"),
    (lambda: saf.ResonantSlowFlow(TWO, SIGN, ratio=(math.inf, 1)), "`ratio`"),
    (lambda: saf.ResonantSlowFlow(TWO, SIGN, ratio=(10**6 + 1, 10**6)), "`ratio`"),
    (lambda: saf.ResonantSlowFlow(TWO, SIGN, ratio=(1.5, 1)), "`ratio`"),
    (lambda: RF.integrate(A, 0.3, t_span=None), "`t_span`"),
    (lambda: RF.integrate(A, 0.3, t_span="ab"), "`t_span`"),
    (lambda: RF.integrate(A, 0.3, (0, 10), t_eval=[20]), "`t_eval`"),
    (lambda: RF.integrate(A, 0.3, (0, 10), t_eval=[math.nan]), "`t_eval`"),
    (lambda: RF.integrate(A, 0.3, (0, 10), rtol=-1), "`rtol`"),
    (lambda: RF.integrate(A, 0.3, (0, 10), rtol=math.nan), "`rtol`"),
    (lambda: RF.integrate(A, 0.3, (0, 10), atol=-1), "`atol`"),
    (lambda: RF.integrate(A, 0.3, (0, 10), atol=[1, 1]), "`atol`"),
    (lambda: RF.jacobian(A, 0.3, rel_step=math.nan), "`rel_step`"),
    (lambda: RF.jacobian(A, 0.3, rel_step="x"), "`rel_step`"),
    (lambda: RF.jacobian(A, 0.3, rel_step=10), "`rel_step`"),
    (lambda: RF.locked_points(n_psi=-1), "`n_psi`"),
    (lambda: RF.locked_points(n_psi=1.5), "`n_psi`"),
    (lambda: RF.locked_points(n_psi="a"), "`n_psi`"),
    (lambda: RF.locked_points(n_psi=math.nan), "`n_psi`"),
    (lambda: RF.locked_points(tol=1), "`tol`"),
    (lambda: RF.locked_point_near(A, 0.3, tol=1), "`tol`"),
    (lambda: RF.psi_average(A, nodes=2.5), "`nodes`"),
    (lambda: saf.near_resonances(TWO, SIGN, scan=-1), "`scan`"),
    (lambda: saf.near_resonances(TWO, SIGN, widths="no"), "`widths`"),
    (lambda: saf.near_resonances(TWO, SIGN, max_order=1.5), "`max_order`"),
    (lambda: saf.resonance_clusters(None), "`rows`"),
    (lambda: saf.resonance_clusters([1, 2]), "`rows`"),
    (lambda: saf.two_dof_chain(1.05, 1.5, beta=0), "`beta`"),
    (lambda: saf.two_dof_chain(1.05, 1.5, beta=-0.02), "`beta`"),
    (lambda: saf.two_dof_chain(1e308, 1.5, beta=0.02), "`frequency_ratio`"),
    (lambda: saf.ResonantSlowFlow(TWO, SIGN, method=np.array([1.0, 2.0])), "`method`"),
])
def test_resonance_entry_points_name_the_bad_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_valid_resonant_calls_are_unchanged():
    # the 1:1 reduction against the general path at a generic point, and the documented
    # locked states of the docstring chain (as before the checks)
    general = saf.ResonantSlowFlow(TWO, SIGN, modes=(1, 2), ratio=(1, 1), method="general")
    a, b = RF.rhs(A, 0.3), general.rhs(A, 0.3)
    np.testing.assert_allclose(a[0], b[0], rtol=1e-6, atol=1e-9)
    assert saf.resonant_stability_code(TWO, SIGN) == "US"
    assert RF.jacobian(A, 0.3).shape == (3, 3)
    assert RF.psi_average(A, nodes=8).shape == (2,)
    empty = RF.integrate(A, 0.3, (0, 5), t_eval=[])
    assert empty.success and empty.A.shape == (2, 0) and empty.psi.shape == (0,)


# -- CLI ---------------------------------------------------------------------------------
def test_cli_docstring_exit_codes_are_true(tmp_path, capsys):
    import saf_core.cli as cli

    doc = " ".join(cli.__doc__.split())
    store = tmp_path / "r.csv"
    argv = ["sweep", "--axis", "0.3", "3", "2", "--study", "code", "--workers", "1",
            "--no-progress", "--out", str(store)]
    assert main(argv, out=io.StringIO()) == 0
    store.write_text(store.read_text()[:-10])           # a damaged store
    code = main(argv, out=io.StringIO())
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "r.csv" in err
    assert f"{code} a bad argument or a store that cannot be used" in doc
