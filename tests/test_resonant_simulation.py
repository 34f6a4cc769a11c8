"""Phase-locked states of the resonant slow flow against the exact simulator.

Every run starts on a locked state ``(A, psi)`` of :class:`ResonantSlowFlow` (modal phases
``theta_i = 0``, ``theta_j = psi/r``) and the modal amplitudes are averaged over the last
10 % of the run.  The independent-phase theory (eqs. 2, 12) puts the partner at zero.
"""
import dataclasses

import numpy as np
import pytest

import saf_core as saf
from saf_core import ResonantSlowFlow, near_resonances, two_dof_chain
from saf_core.resonance.screen import locking_screen
from saf_core.resonance.two_dof import one_to_one_boundary, weakest_locked_state
from saf_core.studies.amplitudes import simulated_amplitudes

BETA, EPS = 0.02, 0.02
SIGN = saf.SignForcing(EPS)


def heaviside_for(ch, q_tilde=1.4, x0_factor=0.003):
    eps = q_tilde * ch.beta * ch.omega[0] ** 2 / ch.tip[0] ** 2
    return saf.HeavisideForcing(eps, x0_factor * ch.tip[-1])


@pytest.mark.parametrize("ratio, q", [(1.02, 1.5), (1.05, 1.0), (1.05, 1.5), (1.1, 1.0), (1.2, 1.5)])
def test_sign_one_to_one_stable_locked_states_are_reached(ratio, q):
    ch = two_dof_chain(ratio, q, BETA)
    states = [s for s in ResonantSlowFlow(ch, SIGN, (1, 2), (1, 1)).locked_points() if s.stable]
    assert states
    for s in states:
        end = simulated_amplitudes(ch, SIGN, s, 30, factors=(1.01, 0.98))
        np.testing.assert_allclose(end, s.amplitudes, rtol=0.02)
        assert end[s.partner - 1] > 0.05 * end[s.dominant - 1]  # a partner the paper sets to 0


def _mode1_locked(q):
    ch = two_dof_chain(1.05, q, BETA)
    rf = ResonantSlowFlow(ch, SIGN, (1, 2), (1, 1))
    mode2 = [s for s in rf.locked_points() if s.dominant == 2 and s.stable]
    return ch, weakest_locked_state(rf, 1), mode2


def test_shifted_stability_boundary_of_mode_one_near_one_to_one():
    q_c = one_to_one_boundary(1.05, SIGN, BETA, q_range=(1.7, 1.97), xtol=1e-3)
    assert q_c is not None
    # several per cent below the paper's q = 2, where eqs. 6-7 still call mode 1 stable
    assert 1.8 < q_c < 1.95
    ch_above, locked_above, mode2_above = _mode1_locked(q_c + 0.05)
    assert saf.stability_code(ch_above, SIGN) == "SS"
    assert not locked_above.stable and len(mode2_above) == 1
    # below: a run started on the locked mode-1 state stays there
    ch_below, locked_below, _ = _mode1_locked(q_c - 0.07)
    assert locked_below.stable
    end = simulated_amplitudes(ch_below, SIGN, locked_below, 60, factors=(1.0, 1.02))
    np.testing.assert_allclose(end, locked_below.amplitudes, rtol=0.025)
    # above: the same start ends on the locked mode-2 state
    end = simulated_amplitudes(ch_above, SIGN, locked_above, 150, factors=(1.0, 1.02))
    np.testing.assert_allclose(end, mode2_above[0].amplitudes, rtol=0.02)


def test_sign_three_to_one_partner_is_driven_by_the_third_harmonic():
    ch = two_dof_chain(3.05, 1.0, BETA)
    rf = ResonantSlowFlow(ch, SIGN, (1, 2), (3, 1))
    (s,) = [s for s in rf.locked_points() if s.stable]
    assert s.dominant == 1
    end = simulated_amplitudes(ch, SIGN, s, 30)
    np.testing.assert_allclose(end, s.amplitudes, rtol=0.02)


@pytest.mark.parametrize("ratio, pr", [(1.05, (1, 1)), (2.05, (2, 1))])
def test_heaviside_locked_states_are_reached(ratio, pr):
    ch = two_dof_chain(ratio, 1.0, BETA)
    f = heaviside_for(ch)
    states = [s for s in ResonantSlowFlow(ch, f, (1, 2), pr).locked_points() if s.stable]
    assert states
    for s in states:
        end = simulated_amplitudes(ch, f, s, 30)
        np.testing.assert_allclose(end, s.amplitudes, rtol=0.02)
        assert end[s.partner - 1] > 0.05 * end[s.dominant - 1]


def test_basin_labels_name_locked_cycles_by_their_dominant_mode():
    ch = two_dof_chain(1.05, 1.5, BETA)
    locked = saf.LockedCycleLabeller(ch, SIGN)
    plain = saf.LimitCycleLabeller(ch, SIGN)
    assert {s.label for s in locked.locked_states} == {"1<2", "2<1"}
    for s in locked.locked_states:
        x, v = s.initial_state(ch)
        T = 30 / ch.decay_rates[0]
        res = saf.simulate(ch, SIGN, x, v, (0.0, T))
        assert locked.label_run(res) == s.dominant
        # a state off the locked one (partner doubled) is not taken for it
        xs, vs = dataclasses.replace(s, amplitudes=s.amplitudes * np.where(
            np.arange(2) == s.partner - 1, 2.0, 1.0)).initial_state(ch)
        assert locked.label_states([xs], [vs], [np.nan])[0] == plain.label_states([xs], [vs], [np.nan])[0]
    bf = saf.basin_fractions(ch, SIGN, settings=saf.BasinSettings(n_ics=8, seed=2), progress=False, n_workers=1)
    assert bf.locked_modes == (1, 2)
    assert bf.fractions[0] == 0.0 and bf.fractions[1] + bf.fractions[2] == 1.0
    assert bf.to_frame().set_index("label").loc[[1, 2], "locked"].all()


def test_three_mutually_near_modes_form_a_cluster_the_pair_flow_cannot_answer():
    # modes 4, 5, 6 of this 6-mass chain (chapter 7's study) lie within 7 % of each other;
    # the pair flow (5, 6) has only a mode-6 locked state, the exact motion from either
    # axial start settles on a mode-5-dominated cycle with modes 4 and 6 locked to it
    ch = saf.Chain([1.0, 3.295421774068171, 2.034786893271305, 1.9502655225433714,
                    0.6871656977370277, 0.02397538527010609],
                   [1.0, 1.3658598621883298, 1.8393726888950874, 1.6584533709137999,
                    1.0113587401735484, 0.06436469542472294], beta=BETA)
    rows = saf.near_resonances(ch, SIGN, max_order=1, widths=False)
    assert saf.resonance_clusters(rows) == ((4, 5, 6),)
    code = saf.resonant_stability_code(ch, SIGN, max_order=1)
    assert code[3:] == "???"
    A_star = saf.axial_amplitudes(ch, SIGN)
    x, v = ch.from_modal(np.where(np.arange(6) == 5, A_star, 0.01 * A_star), np.zeros(6))
    T = 100 / ch.decay_rates[4]
    res = saf.simulate(ch, SIGN, x, v, (0.0, T), t_eval=np.linspace(0.9 * T, T, 2000))
    end = saf.modal_amplitudes(res, ch).mean(axis=1)
    assert end[4] > end[5] > end[3] > 0.2 * end[4]


@pytest.mark.parametrize("q, clear", [(1.5, True), (1.95, False)])
def test_the_designers_screen_agrees_with_the_locked_states_and_the_exact_motion(q, clear):
    """One chain each side of the mode-1 locking width at omega_2/omega_1 = 1.05: the screen
    (no detuning scan, the flow at the chain's own detuning) against the flow's locked
    states and a run of the exact simulator from the locked mode-1 state."""
    ch = two_dof_chain(1.05, q, BETA)
    verdict = locking_screen(ch, SIGN)
    assert verdict.clear is clear
    assert saf.stability_code(ch, SIGN, check_resonances=False) == "SS"  # the paper's answer
    flow = ResonantSlowFlow(ch, SIGN, (1, 2), (1, 1))
    state = weakest_locked_state(flow, 1)
    assert state.stable is clear
    # the width found by scanning the detuning lies on the same side of the chain's own
    (row,) = near_resonances(ch, SIGN, 1)
    assert (row.detuning_in_decay_rates < row.locking_width) is not clear
    end = simulated_amplitudes(ch, SIGN, state, 60 if clear else 150, factors=(1.0, 1.02))
    if clear:   # stays on the locked mode-1 cycle
        np.testing.assert_allclose(end, state.amplitudes, rtol=0.025)
    else:       # leaves it for the locked mode-2 cycle
        (mode2,) = [s for s in flow.locked_points() if s.dominant == 2 and s.stable]
        np.testing.assert_allclose(end, mode2.amplitudes, rtol=0.02)
