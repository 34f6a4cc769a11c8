"""Chains from modal data in closed form (saf_core.model.spectral).

Checked by independent routes: the modal data of the returned chain are recomputed
here from its masses and stiffnesses with scipy.linalg.eigh; and the averaged flow of
``chain_for_q`` / ``chain_for_q_tilde`` is compared, in the scaled amplitudes in which
it depends on q (q~) alone, with the flow of the chain the designer's search returns
for the same q (a different chain: other masses, stiffnesses and frequencies).
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import saf_core as saf

BETA = 0.02
SIGN = saf.SignForcing(0.02)
HEAV = saf.HeavisideForcing(eps=0.05, x0=0.03)


def _modal(chain):
    m, k = chain.masses, chain.stiffnesses
    K = np.diag(k + np.append(k[1:], 0.0)) - np.diag(k[1:], 1) - np.diag(k[1:], -1)
    w2, phi = scipy.linalg.eigh(K, np.diag(m))
    return np.sqrt(w2), np.abs(phi[-1])


@pytest.mark.parametrize("omega, tip", [([1.3], [0.7]), ([1.0, 2.5], [0.6, 0.9]),
                                        ([0.8, 1.9, 3.1, 4.4], [0.3, 1.1, 0.05, 0.7])])
def test_chain_from_spectrum_has_the_modal_data(omega, tip):
    chain = saf.chain_from_spectrum(omega, tip, beta=BETA)
    w, t = _modal(chain)
    np.testing.assert_allclose(w, omega, rtol=1e-11)
    np.testing.assert_allclose(t, tip, rtol=1e-9)
    assert np.all(chain.masses > 0) and np.all(chain.stiffnesses > 0)


@pytest.mark.parametrize("q", [(0.39,), (3.4,), (1.14, 1.19), (0.2, 3.5), (2.0, 0.5),
                               (0.7, 1.3, 2.2)])
def test_chain_for_q_meets_q_by_its_modal_data(q):
    chain = saf.chain_for_q(q, beta=BETA)
    w, t = _modal(chain)
    r = t / w
    np.testing.assert_allclose((r[1:] / r[0]) ** 2, q, rtol=1e-9)
    assert chain.q.tolist() == list(q)                   # reported as given
    assert chain.masses[0] == pytest.approx(1.0)


def test_chain_for_q_tilde_meets_q_tilde_by_its_modal_data():
    q_tilde = [0.5, 1.66, 0.5, 1.23]
    chain = saf.chain_for_q_tilde(q_tilde, eps=HEAV.eps, beta=BETA)
    w, t = _modal(chain)
    np.testing.assert_allclose(t**2 * HEAV.eps / (BETA * w**2), q_tilde, rtol=1e-9)


def _scaled_sign_rates(chain, x):
    """dA/dt in units of A*_i times the decay rate, at A = x A*."""
    a_star = saf.axial_amplitudes(chain, SIGN)
    return saf.SlowFlow(chain, SIGN).rhs(x * a_star) / (a_star * chain.decay_rates)


def _scaled_heaviside_rates(chain, u):
    """The same for Heaviside forcing in the tip-amplitude units Phi_ni A_i / x0."""
    scale = HEAV.x0 / chain.tip
    return saf.SlowFlow(chain, HEAV).rhs(u * scale) / (scale * chain.decay_rates)


@pytest.mark.parametrize("q", [(0.75,), (1.14, 1.19), (1.067, 0.422), (2.4, 0.8)])
def test_sign_flow_equals_the_designed_chains_flow(q):
    built = saf.chain_for_q(q, beta=BETA)
    designed = saf.design_for_q(q, beta=BETA, screen="off")
    assert not np.allclose(built.omega / built.omega[0], designed.omega / designed.omega[0])
    x = np.random.default_rng(1).uniform(-1.3, 1.3, size=(12, len(q) + 1))
    np.testing.assert_allclose(_scaled_sign_rates(built, x), _scaled_sign_rates(designed, x),
                               rtol=1e-8, atol=1e-9)
    for plane in [(i, j) for i in range(len(q) + 1) for j in range(i + 1, len(q) + 1)]:
        pts = [saf.mixed_points(c, SIGN, modes=(plane[0] + 1, plane[1] + 1))
               for c in (built, designed)]
        scaled = [sorted(tuple(np.round(p.amplitudes / saf.axial_amplitudes(c, SIGN), 6))
                         + (p.stable, p.label) for p in ps)
                  for c, ps in zip((built, designed), pts)]
        assert scaled[0] == scaled[1]
    assert (saf.stability_code(built, SIGN, check_resonances=False)
            == saf.stability_code(designed, SIGN, check_resonances=False))


@pytest.mark.parametrize("q2, q4", [(1.55, 1.55), (1.23, 1.77), (1.9, 1.1)])
def test_heaviside_flow_in_the_24_plane_equals_the_designed_chains_flow(q2, q4):
    designed = saf.design_for_q_tilde([None, q2, None, q4], eps=HEAV.eps, beta=BETA,
                                      screen="off")
    built = saf.chain_for_q_tilde([0.5, q2, 0.5, q4], eps=HEAV.eps, beta=BETA)
    free = designed.q_tilde(HEAV.eps)[[0, 2]]
    assert np.all(free < 1) and not np.allclose(free, 0.5)     # other q~1, q~3 there
    u = np.zeros((10, 4))
    u[:, [1, 3]] = np.random.default_rng(2).uniform(0.1, 4.0, size=(10, 2))
    rates = [_scaled_heaviside_rates(c, u) for c in (built, designed)]
    np.testing.assert_allclose(rates[0][:, [1, 3]], rates[1][:, [1, 3]], rtol=1e-8, atol=1e-10)
    pts = [saf.axial_points(c, HEAV) + saf.mixed_points(c, HEAV, modes=(2, 4))
           for c in (built, designed)]
    scaled = [sorted(tuple(np.round(p.amplitudes * c.tip / HEAV.x0, 6)) + (p.stable,)
                     for p in ps) for c, ps in zip((built, designed), pts)]
    assert scaled[0] == scaled[1]
    assert (saf.stability_code(built, HEAV, check_resonances=False)
            == saf.stability_code(designed, HEAV, check_resonances=False))


@pytest.mark.parametrize("call, match", [
    (lambda: saf.chain_for_q([1.0, -2.0], beta=BETA), "q"),
    (lambda: saf.chain_for_q([1.0], beta=0.0), "beta"),
    (lambda: saf.chain_for_q([1.0, 1.2], beta=BETA, omega=[1.0, 2.0]), "omega"),
    (lambda: saf.chain_for_q([1.0], beta=BETA, omega=[2.0, 1.0]), "omega"),
    (lambda: saf.chain_for_q_tilde([0.5, np.nan], eps=0.05, beta=BETA), "q_tilde"),
    (lambda: saf.chain_for_q_tilde([0.5, 1.5], eps=-1, beta=BETA), "eps"),
    (lambda: saf.chain_from_spectrum([1.0, 2.0], [0.5, 0.0], beta=BETA), "tip"),
])
def test_bad_input_names_the_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()
