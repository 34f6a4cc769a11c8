"""The basin label of steady mixed-mode motion (issue #18).

The label rests on a decomposition of each passive mode into the cycle's forced response
and a free rest (saf_core.simulation.mixed_modes).  The tests check it against a spectrum of the tip
velocity over a long exact run -- an independent measure of which frequencies carry the
motion -- on the sign map's cell (q1, q2) = (2.15, 0.65), whose runs the earlier labels
called "mode 1", and on a clean single-mode cell.
"""
from __future__ import annotations

import numpy as np
import pytest

import saf_core as saf
from saf_core.studies.sweeps import basin_row
from saf_core.simulation.basins import BasinSettings
from saf_core.simulation.labellers import LimitCycleLabeller, LockedCycleLabeller
from saf_core.simulation.mixed_modes import MIXED, MIXED_SHARE, free_amplitudes, tip_velocity_shares

SIGN = saf.SignForcing(0.02)
BETA = 0.02
# The chains of the committed sign map's cells (book/data/maps_sign.parquet, masses and
# stiffnesses as stored): (2.15, 0.65), mixed motion beside a mode-2 cycle; (0.15, 0.15),
# every run on the mode-1 cycle.
MIXED_CELL = saf.Chain([1.0, 0.43882532977130567, 0.02702032998304609],
                       [1.0, 3.276062704585433, 0.2604014798738947], BETA)
CLEAN_CELL = saf.Chain([1.0, 1.0473873698153906, 0.34865332896163465],
                       [1.0, 0.905125545484031, 0.8128961638394147], BETA)


def _tip_spectrum(ch, x0, v0, decay_times, tail):
    """Power of the tip velocity over the last ``tail`` of ``decay_times`` slowest decay
    times, as fractions of the total: (near omega_j for each mode, near odd harmonics of
    the dominant frequency), each band 1 % wide."""
    tau = 1 / np.min(ch.decay_rates)
    dt = 2 * np.pi / ch.omega[-1] / 16
    t_eval = np.arange((decay_times - tail) * tau, decay_times * tau, dt)
    res = saf.simulate(ch, SIGN, x0, v0, (0.0, decay_times * tau), t_eval=t_eval,
                       record_switches=False)
    v_tip = res.v[-1] - res.v[-1].mean()
    power = np.abs(np.fft.rfft(v_tip * np.hanning(v_tip.size))) ** 2
    freq = 2 * np.pi * np.fft.rfftfreq(v_tip.size, dt)
    bin_width = freq[1]

    def band(w):
        return power[np.abs(freq - w) <= 0.01 * w + 2 * bin_width].sum() / power.sum()

    peak = freq[np.argmax(power)]
    harmonics = sum(band(m * peak) for m in range(1, 40, 2))
    return np.array([band(w) for w in ch.omega]), harmonics, res


def _run_to(ch, x0, v0, decay_times):
    tau = 1 / np.min(ch.decay_rates)
    res = saf.simulate(ch, SIGN, x0, v0, (0.0, decay_times * tau))
    switches = res.t_switch[res.t_switch > (decay_times - 1) * tau]
    freq = np.pi * (switches.size - 1) / (switches[-1] - switches[0])
    return res.x_final, res.v_final, freq


@pytest.fixture(scope="module")
def mixed_start():
    """A state of the mixed motion: a run of the map's sampling, 20 decay times on."""
    ics = saf.sample_initial_conditions(MIXED_CELL, SIGN, n=200, seed=0)
    # initial condition 100 of the map's sample ends there (the old labels said mode 1)
    return _run_to(MIXED_CELL, ics.x[100], ics.v[100], 20.0)


def test_mixed_cell_spectrum_shows_mode_2_at_its_own_frequency(mixed_start):
    x, v, _ = mixed_start
    bands, harmonics, _ = _tip_spectrum(MIXED_CELL, x, v, 40.0, 20.0)
    # mode 2 runs at omega_2 = 3.6 omega_1, between the harmonics 3 and 5 of the relay
    assert bands[1] > 0.05
    assert harmonics < 0.95
    # steady: its share of the power in the first and second half of a 40-decay-time span
    first, _, _ = _tip_spectrum(MIXED_CELL, x, v, 20.0, 20.0)
    assert bands[1] == pytest.approx(first[1], rel=0.3)


def test_mixed_state_gets_the_mixed_label_not_mode_1(mixed_start):
    x, v, freq = mixed_start
    old = LockedCycleLabeller(MIXED_CELL, SIGN, mixed_share=None)
    new = LockedCycleLabeller(MIXED_CELL, SIGN)
    assert old.label_states([x], [v], [freq])[0] == 1
    assert new.label_states([x], [v], [freq])[0] == MIXED
    y, yd = (c[None] for c in MIXED_CELL.to_modal(x, v))
    share = tip_velocity_shares(MIXED_CELL, SIGN, y, yd, 1, [freq])[0]
    assert share > 3 * MIXED_SHARE


def test_clean_single_mode_cell():
    ch = CLEAN_CELL
    ics = saf.sample_initial_conditions(ch, SIGN, n=4, seed=0)
    x, v, freq = _run_to(ch, ics.x[3], ics.v[3], 20.0)
    bands, harmonics, _ = _tip_spectrum(ch, x, v, 30.0, 10.0)
    assert harmonics > 0.999 and bands[1] < 1e-4 and bands[2] < 1e-4
    labeller = LockedCycleLabeller(ch, SIGN)
    assert labeller.label_states([x], [v], [freq])[0] == 1
    y, yd = (c[None] for c in ch.to_modal(x, v))
    assert tip_velocity_shares(ch, SIGN, y, yd, 1, [freq])[0] < 0.1 * MIXED_SHARE


def test_basin_study_counts_mixed_runs():
    bf = saf.basin_fractions(MIXED_CELL, SIGN, BasinSettings(n_ics=200), n_workers=1,
                             progress=False)
    assert bf.counts[MIXED] > 0 and bf.counts[1] == 0
    assert bf.modes_reached == (2,)
    # the mixed runs persisted for the longer settle rule before they stopped
    mixed = bf.labels == MIXED
    assert np.all(bf.t_final[mixed] >= BasinSettings().mixed_checks * bf.decay_time - 1e-9)
    row = basin_row(MIXED_CELL, SIGN, bf)
    assert row["f_mixed"] == bf.fractions[MIXED]


def test_free_part_of_a_free_oscillation_is_the_oscillation():
    # no forcing acts on a passive mode's free oscillation: added to a mode-1 state, it
    # comes back as the free part (to the forced level of the cycle, which is small)
    ch = CLEAN_CELL
    A = saf.axial_amplitudes(ch, SIGN)
    y = np.array([[A[0], 0.0, 0.0]])
    yd = np.zeros((1, 3))
    base = free_amplitudes(ch, SIGN, y, yd, 1, [np.nan])[0]
    y[0, 1] += 0.3 * A[1]
    assert free_amplitudes(ch, SIGN, y, yd, 1, [np.nan])[0, 1] == pytest.approx(
        0.3 * A[1], abs=2 * base[1] + 1e-12)


def test_bad_settings():
    with pytest.raises(ValueError, match="mixed_share"):
        LimitCycleLabeller(MIXED_CELL, SIGN, mixed_share=-0.1)
    with pytest.raises(ValueError, match="mixed_checks"):
        BasinSettings(mixed_checks=0)
