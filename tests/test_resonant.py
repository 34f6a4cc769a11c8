"""Resonant slow flow: closed form vs root-based averages, recovery of the independent-phase
flow, large-detuning limits (eqs. 6-7), input errors, and the exact simulator."""
import numpy as np
import pytest

import saf_core as saf
from saf_core import ResonantSlowFlow, two_dof_chain

BETA, EPS = 0.02, 0.02
SIGN = saf.SignForcing(EPS)


def heaviside_for(ch, q_tilde=1.4, x0_factor=0.003):
    """Heaviside forcing giving mode 1 the ratio ``q_tilde``; offset scaled to the tip motion."""
    eps = q_tilde * ch.beta * ch.omega[0] ** 2 / ch.tip[0] ** 2
    return saf.HeavisideForcing(eps, x0_factor * ch.tip[-1])


# -- the averages ------------------------------------------------------------------------

@pytest.mark.parametrize("forcing_kind", ["sign", "heaviside"])
def test_one_to_one_reduction_matches_root_based_average(forcing_kind):
    ch = two_dof_chain(1.05, 1.3, BETA)
    f = SIGN if forcing_kind == "sign" else heaviside_for(ch)
    scale = saf.axial_amplitudes(ch, f)
    closed = ResonantSlowFlow(ch, f, (1, 2), (1, 1))
    general = ResonantSlowFlow(ch, f, (1, 2), (1, 1), method="general")
    assert closed.method == "one_to_one"
    rng = np.random.default_rng(3)
    for _ in range(6):
        A = rng.uniform(0.05, 1.2, 2) * scale
        psi = rng.uniform(0, 2 * np.pi)
        dA_c, dpsi_c = closed.rhs(A, psi)
        dA_g, dpsi_g = general.rhs(A, psi)
        np.testing.assert_allclose(dA_c, dA_g, rtol=1e-10, atol=1e-12 * ch.decay_rates.max() * scale.max())
        assert dpsi_c == pytest.approx(dpsi_g, rel=1e-10, abs=1e-12)


@pytest.mark.parametrize("forcing_kind", ["sign", "heaviside"])
def test_outside_mode_gauss_rule_agrees_with_nested_quadrature(forcing_kind):
    # 3-DOF, 1:1 pair (2, 3) and an active mode 1: the 1:1 path integrates mode 1 with the
    # package's nested quadrature, the general path with its kink-split Gauss rule
    ch = saf.Chain([1.0, 1.0, 0.002], [1.0, 1.0, 0.00045], beta=BETA)
    f = SIGN if forcing_kind == "sign" else saf.HeavisideForcing(0.002, 0.01)
    A = np.array([0.6, 0.9, 0.5]) * np.nanmax(saf.axial_amplitudes(ch, SIGN)) if forcing_kind == "sign" \
        else np.array([0.02, 0.04, 0.01])
    closed = ResonantSlowFlow(ch, f, (2, 3), (1, 1))
    general = ResonantSlowFlow(ch, f, (2, 3), (1, 1), method="general")
    for psi in (0.4, 2.5):
        dA_c, dpsi_c = closed.rhs(A, psi)
        dA_g, dpsi_g = general.rhs(A, psi)
        forcing_scale = np.abs(closed._coupling * closed.averages(A, psi)[0]).max()
        np.testing.assert_allclose(dA_c, dA_g, atol=1e-8 * forcing_scale)
        assert dpsi_c == pytest.approx(dpsi_g, rel=1e-8)


@pytest.mark.parametrize("forcing_kind, ratio, modes, A_factors", [
    ("sign", (1, 1), (1, 2), (1.0, 0.4)),
    ("sign", (3, 1), (1, 2), (1.0, 0.3)),
    ("sign", (2, 1), (1, 2), (0.7, 0.9)),
    ("heaviside", (1, 1), (1, 2), (1.0, 0.5)),
    ("heaviside", (2, 1), (1, 2), (0.8, 1.1)),
    ("heaviside", (3, 2), (1, 2), (1.0, 0.6)),
])
def test_average_over_psi_recovers_independent_phase_flow(forcing_kind, ratio, modes, A_factors):
    ch = two_dof_chain(ratio[0] / ratio[1] * 1.04 if ratio != (1, 1) else 1.1, 1.2, BETA)
    f = SIGN if forcing_kind == "sign" else heaviside_for(ch)
    rf = ResonantSlowFlow(ch, f, modes, ratio)
    A = np.array(A_factors) * np.nanmax(saf.axial_amplitudes(ch, f))
    expected = saf.SlowFlow(ch, f).rhs(A)
    scale = np.abs(expected).max() + ch.decay_rates.max() * A.max()
    np.testing.assert_allclose(rf.psi_average(A, nodes=400), expected, atol=1e-5 * scale)
    # and the phase drift averages to the bare detuning
    psis = 2 * np.pi * (np.arange(400) + 0.5) / 400
    mean_drift = np.mean([rf.rhs(A, s)[1] for s in psis])
    assert mean_drift == pytest.approx(rf.detuning, abs=1e-5 * ch.decay_rates.max())


def test_three_dof_psi_average_with_an_active_outside_mode():
    ch = saf.Chain([1.0, 1.0, 0.002], [1.0, 1.0, 0.00045], beta=BETA)
    rf = ResonantSlowFlow(ch, SIGN, (2, 3), (1, 1))
    A = np.array([0.6, 0.9, 0.5]) * np.nanmax(saf.axial_amplitudes(ch, SIGN))
    expected = saf.SlowFlow(ch, SIGN).rhs(A)
    np.testing.assert_allclose(rf.psi_average(A, nodes=400), expected,
                               atol=1e-5 * np.abs(expected).max())


def test_far_from_resonance_locked_state_is_the_axial_cycle_with_its_forced_partner():
    # Detuning 200 decay rates: A_1 -> A_1*, the partner -> the forced response
    # 2 c_2 / (pi sqrt(d_2^2 + Delta^2)), eigenvalues -> eqs. 6-7 (real parts)
    ch = two_dof_chain(1.1, 1.5, BETA)
    d = ch.decay_rates
    delta = 200 * d[0]
    rf = ResonantSlowFlow(ch, SIGN, (1, 2), (1, 1), detuning=delta)
    mode1 = [s for s in rf.locked_points() if s.dominant == 1 and s.stable]
    assert len(mode1) == 1
    s = mode1[0]
    A_star = saf.axial_amplitudes(ch, SIGN)
    c2 = EPS * ch.tip[1] / ch.omega[1]
    assert s.amplitudes[0] == pytest.approx(A_star[0], rel=2e-3)
    assert s.amplitudes[1] == pytest.approx(2 * c2 / (np.pi * np.hypot(d[1], delta)), rel=2e-2)
    lam1, lam2 = saf.axial_eigenvalues(ch, SIGN)[0]
    # the partner's amplitude and phase form a complex pair with the real part of eq. 6
    np.testing.assert_allclose(np.sort(np.real(s.eigenvalues)), np.sort([lam1, lam2, lam2]), rtol=2e-2)


def test_locked_states_are_critical_points_and_report_partner_share():
    ch = two_dof_chain(1.05, 1.5, BETA)
    rf = ResonantSlowFlow(ch, SIGN, (1, 2), (1, 1))
    states = rf.locked_points()
    assert {s.label for s in states} >= {"1<2", "2<1"}
    for s in states:
        dA, dpsi = rf.rhs(s.amplitudes, s.psi)
        assert np.max(np.abs(dA)) < 1e-8 * ch.decay_rates.max() * s.amplitudes.max()
        assert abs(dpsi) < 1e-8
        assert s.partner_share == pytest.approx(s.amplitudes[s.partner - 1] / s.amplitudes[s.dominant - 1])
    frame = states.to_frame()
    assert list(frame["label"]) == [s.label for s in states]


# -- input errors ------------------------------------------------------------------------

def test_bad_input():
    ch = two_dof_chain(1.05, 1.5, BETA)
    with pytest.raises(ValueError, match="`ratio`"):
        ResonantSlowFlow(ch, SIGN, (1, 2), (2, 2))
    with pytest.raises(ValueError, match="`ratio`"):
        ResonantSlowFlow(ch, SIGN, (1, 2), (1.5, 1))
    with pytest.raises(ValueError, match="`modes`"):
        ResonantSlowFlow(ch, SIGN, (1, 1), (1, 1))
    with pytest.raises(ValueError, match="`modes`"):
        ResonantSlowFlow(ch, SIGN, (1, 3), (1, 1))
    with pytest.raises(ValueError, match="`method`"):
        ResonantSlowFlow(ch, SIGN, (1, 2), (3, 1), method="one_to_one")
    with pytest.raises(ValueError, match="`forcing`"):
        ResonantSlowFlow(ch, 0.02, (1, 2), (1, 1))
    rf = ResonantSlowFlow(ch, SIGN, (1, 2), (1, 1))
    with pytest.raises(ValueError, match="`A`"):
        rf.rhs([1.0, 0.0], 0.3)
    with pytest.raises(ValueError, match="`psi`"):
        rf.rhs([1.0, 1.0], np.nan)
    with pytest.raises(ValueError, match="`detuning`"):
        ResonantSlowFlow(ch, SIGN, (1, 2), (1, 1), detuning=np.inf)
    with pytest.raises(ValueError, match="`frequency_ratio`"):
        two_dof_chain(0.9, 1.0, BETA)


# -- screening -----------------------------------------------------------------------------

def test_near_resonance_changes_the_code_and_warns():
    ch = two_dof_chain(1.05, 1.95, BETA)
    (row,) = saf.near_resonances(ch, SIGN, widths=False)
    assert (row.modes, row.ratio, row.independent, row.resonant) == ((1, 2), (1, 1), "SS", "US")
    assert not row.prediction_holds
    with pytest.warns(saf.AveragingValidityWarning, match="'SS' to 'US'"):
        assert saf.stability_code(ch, SIGN) == "SS"
    assert saf.resonant_stability_code(ch, SIGN) == "US"


def test_no_warning_where_the_resonance_does_not_change_the_answer():
    import warnings

    ch = two_dof_chain(1.05, 1.5, BETA)
    with warnings.catch_warnings():
        warnings.simplefilter("error", saf.AveragingValidityWarning)
        assert saf.stability_code(ch, SIGN) == "SS"
    assert saf.near_resonances(ch, SIGN, widths=False)[0].prediction_holds


def test_locking_width_separates_holding_from_failing_detunings():
    # The width is found by scanning an overridden detuning on one chain; chains of the
    # family whose own detuning lies inside / outside it must fail / keep the prediction.
    ch = two_dof_chain(1.1, 1.9, BETA)
    (row,) = saf.near_resonances(ch, SIGN)
    assert 2 < row.locking_width < 10
    omega1 = ch.omega[0]
    rate = ch.decay_rates.max()
    for factor, holds in ((0.8, False), (1.25, True)):
        ratio = 1 + factor * row.locking_width * rate / omega1
        (other,) = saf.near_resonances(two_dof_chain(ratio, 1.9, BETA), SIGN, widths=False)
        assert other.prediction_holds is holds
    frame = saf.near_resonances(ch, SIGN, widths=False).to_frame()
    assert list(frame.columns[:3]) == ["modes", "ratio", "frequency_ratio"]


def test_near_resonances_bad_input():
    ch = two_dof_chain(1.05, 1.5, BETA)
    with pytest.raises(ValueError, match="`max_order`"):
        saf.near_resonances(ch, SIGN, max_order=0)
    with pytest.raises(ValueError, match="`chain`"):
        saf.near_resonances("chain", SIGN)


def test_locking_screen_names_its_bad_arguments():
    from saf_core.resonance.screen import locking_screen

    ch = two_dof_chain(1.05, 1.5, 0.02)
    with pytest.raises(ValueError, match="`max_order`"):
        locking_screen(ch, saf.SignForcing(0.02), max_order=0)
    with pytest.raises(ValueError, match="`chain`"):
        locking_screen("chain", saf.SignForcing(0.02))
    with pytest.raises(ValueError, match="`forcing`"):
        locking_screen(ch, 0.02)


def test_locking_screen_reports_the_pairs_it_refuses():
    from saf_core.resonance.screen import locking_screen

    verdict = locking_screen(two_dof_chain(1.05, 1.95, 0.02), saf.SignForcing(0.02))
    assert not verdict.clear and verdict.clusters == ()
    (row,) = verdict.inside
    assert row.modes == (1, 2) and (row.independent, row.resonant) == ("SS", "US")
    assert verdict.summary().startswith("modes 1-2 at 1:1 (")
    clear = locking_screen(two_dof_chain(1.05, 1.5, 0.02), saf.SignForcing(0.02))
    assert clear.clear and clear.inside == () and clear.summary() == ""
    assert [r.modes for r in clear.examined] == [(1, 2)]
