"""Reasons for simulated-map disagreements that discriminate (issue #18): each reason's
test is evaluated on every cell, and a disagreeing mode counts as explained only by a
reason that accounts for that very mode."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import saf_core as saf
from saf_core.studies.map_reasons import (REASON_ORDER, TESTS, exact_map, explain_map,
                                          explanation_summary, read_exact, reason_statistics,
                                          stable_modes, write_exact)
from saf_core.studies.simulated_maps import MapSettings

SETTINGS = MapSettings.for_plane("sign", n_cells=2)


def _row(chain, code, reached, *, reason="", mode_reasons="", margin=0.3, clear=True, cell=0):
    predicted = stable_modes(code)
    reached_set = {int(k) for k in reached.split(",") if k}
    x, y = SETTINGS.axes
    row = {"q1": float(x[cell % 2]), "q2": float(y[cell // 2]), "code": code, "modes_reached": reached,
           "agree": predicted == reached_set, "reason": reason, "mode_reasons": mode_reasons,
           "resonance_margin": margin, "clear_of_locking": clear, "beta": chain.beta}
    row.update({f"m{i + 1}": float(m) for i, m in enumerate(chain.masses)})
    row.update({f"k{i + 1}": float(k) for i, k in enumerate(chain.stiffnesses)})
    return row


@pytest.fixture(scope="module")
def chain():
    return saf.Chain([1.0, 0.5, 0.2], [1.0, 0.8, 0.3], beta=0.02)


def test_stable_modes():
    assert stable_modes("SUN") == {1}
    assert stable_modes("USS") == {2, 3}
    assert stable_modes("") == frozenset()


def test_each_disagreeing_mode_needs_its_own_reason(chain):
    frame = pd.DataFrame([
        # agrees with Table 1; the exact code differs (the test holds in an agreeing cell)
        _row(chain, "SSU", "1,2"),
        # mode 1 extra: the exact code calls it stable -> exact threshold
        _row(chain, "USU", "1,2"),
        # mode 3 missing: the probes settled on mixed motion (a sim-time reason of mode 3)
        _row(chain, "SSS", "1,2", reason="mixed-mode attractor",
             mode_reasons="3:mixed-mode attractor"),
        # mode 1 extra, its reason is the slow transient of mode 3 only: not explained
        _row(chain, "USS", "1,2,3", reason="slow transient", mode_reasons="1:unexplained",
             margin=0.05),
    ])
    exact = ["SUU", "SSU", "SSS", "USS"]
    out = explain_map(frame, SETTINGS, exact=exact)
    assert out["exact_code"].tolist() == exact
    assert out["holds: exact threshold"].tolist() == [True, True, False, False]
    assert out["explains: exact threshold"].tolist() == [False, True, False, False]
    assert out["explains: mixed-mode attractor"].tolist() == [False, False, True, False]
    assert out["explained"].tolist() == [False, True, True, False]
    assert out["explanation"].tolist() == ["", "1:exact threshold", "3:mixed-mode attractor",
                                           "1:unexplained"]
    stats = reason_statistics(out).set_index("reason")
    assert list(stats.index) == list(TESTS)
    assert stats.loc["exact threshold", "holds where they disagree"] == 1
    assert stats.loc["exact threshold", "holds where they agree"] == 1
    assert stats.loc["exact threshold", "accounts for (cells)"] == 1
    assert stats.loc["near resonance (old)", "holds where they disagree"] == 1
    assert explanation_summary(out) == {"cells": 4, "disagree": 3, "explained": 2,
                                        "unexplained": 1}


def test_exact_codes_default_to_the_cells_own_chains(chain, tmp_path):
    other = saf.Chain([1.0, 2.12, 0.12], [1.0, 1.36, 0.30], beta=0.02)
    frame = pd.DataFrame([_row(chain, "SSS", "1,2,3", cell=3), _row(other, "SSU", "1,2", cell=0)])
    exact = exact_map(frame, SETTINGS)
    assert exact["exact_code"].tolist() == [saf.exact_stability_code(c, SETTINGS.forcing())
                                            for c in (chain, other)]
    assert exact["q1"].tolist() == frame["q1"].tolist()
    out = explain_map(frame, SETTINGS)
    assert out["exact_code"].tolist() == exact["exact_code"].tolist()
    # the CSV next to a store reads back the same codes and multipliers
    store = tmp_path / "maps_sign.parquet"
    write_exact(exact, store)
    back = read_exact(store)
    assert back["exact_code"].tolist() == exact["exact_code"].tolist()
    assert np.allclose(back["mu1"], exact["mu1"], rtol=1e-9, equal_nan=True)
    with pytest.raises(ValueError, match="no exact codes"):
        read_exact(tmp_path / "maps_heaviside.parquet")


def test_exact_codes_must_match_the_rows(chain):
    frame = pd.DataFrame([_row(chain, "SSS", "1,2,3")])
    with pytest.raises(ValueError, match="`exact`"):
        explain_map(frame, SETTINGS, exact=["SSS", "SSS"])


def test_reason_order_names_every_reason_with_a_test():
    assert set(REASON_ORDER) <= set(TESTS)
