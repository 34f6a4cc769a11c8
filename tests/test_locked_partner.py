"""The near-axis form of a 1:1 locked state (chapter 8, eq. partner-locked) against the
locked states ``ResonantSlowFlow.locked_points()`` finds numerically.

Near the mode-i cycle, to first order in the partner amplitude A_j,

    A_j exp(i psi_ij) = (2 c_j / pi) (d_j (1 - q_ij) + i Delta) / (Delta^2 + d_j^2 (1 - q_ij)),

with psi_ij = theta_j - theta_i and Delta = omega_j - omega_i.  The neglected terms are of
second order in the partner's share of the tip velocity, so the formula must come within
a multiple of share^2 of the numerical state (measured: psi within 0.2-0.4 share^2,
the amplitude within 0.5-0.7 share^2 on these chains); the form without the self-excitation
(q_ij -> 0, the book's earlier statement tan psi = Delta/d_j) must not.
"""
import numpy as np
import pytest

import saf_core as saf

BETA, EPS = 0.02, 0.02
SIGN = saf.SignForcing(eps=EPS)


def near_axis(ch, dominant, self_excitation=True):
    i, j = dominant - 1, 2 - dominant
    w, tip, d = ch.omega, ch.tip, ch.decay_rates
    c = EPS * tip / w
    q_ij = (tip[j] * w[i] / (tip[i] * w[j])) ** 2 if self_excitation else 0.0
    delta = w[j] - w[i]
    z = 2 * c[j] / np.pi * (d[j] * (1 - q_ij) + 1j * delta) / (delta**2 + d[j] ** 2 * (1 - q_ij))
    psi = np.angle(z) if dominant == 1 else -np.angle(z)   # the flow's psi = theta_2 - theta_1
    return psi % (2 * np.pi), abs(z)


def wrapped(a, b):
    return abs((a - b + np.pi) % (2 * np.pi) - np.pi)


def stable_states(ratio, q):
    ch = saf.two_dof_chain(ratio, q, beta=BETA)
    states = [s for s in saf.ResonantSlowFlow(ch, SIGN, modes=(1, 2), ratio=(1, 1)).locked_points()
              if s.stable]
    return ch, states


@pytest.mark.parametrize("ratio, q", [(1.1, 1.5), (1.2, 1.5), (1.1, 0.7), (1.05, 0.8),
                                      (1.05, 1.5), (1.1, 1.0)])
def test_near_axis_formula_matches_locked_points(ratio, q):
    ch, states = stable_states(ratio, q)
    assert sorted(s.dominant for s in states) == [1, 2]
    for s in states:
        psi, amp = near_axis(ch, s.dominant)
        share2 = s.partner_share**2
        assert wrapped(psi, s.psi) <= 0.5 * share2, (s.label, psi, s.psi)
        assert abs(amp / s.amplitudes[s.partner - 1] - 1) <= share2, (s.label, amp, s.amplitudes)


def test_without_self_excitation_the_formula_misses():
    # omega2/omega1 = 1.1, q = 1.5: the locked psi of the mode-1 state is 1.632; the form
    # without the self-excitation gives 1.454, far outside the bound the full form meets
    ch, states = stable_states(1.1, 1.5)
    (mode1,) = [s for s in states if s.dominant == 1]
    psi0, _ = near_axis(ch, 1, self_excitation=False)
    psi, _ = near_axis(ch, 1)
    bound = 0.5 * mode1.partner_share**2
    assert wrapped(psi, mode1.psi) <= bound < 0.1 < wrapped(psi0, mode1.psi)
    assert mode1.psi == pytest.approx(1.632, abs=1e-3) and psi0 == pytest.approx(1.454, abs=1e-3)
