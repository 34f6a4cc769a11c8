"""Slow-flow equations (eqs. 2-4, 12, 18): closed forms, general path, independent references."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import special

import saf_core as saf
from saf_core.averaging.slowflow import heaviside_average, sign_average, sign_average_two_modes

from reference_averages import heaviside_fraction_2, mean_abs_tip_velocity, sign_average_3

SIGN = saf.SignForcing(eps=0.02)


def paper_two_mode_average(a1, a2):
    """Eqs. 3-4 exactly as printed (K and E of delta^2 or delta^-2)."""
    d = a2 / a1
    c = 4 / np.pi**2
    if d < 1:
        m = d * d
        return c * special.ellipe(m), c * (special.ellipe(m) - (1 - m) * special.ellipk(m)) / d
    m = 1 / (d * d)
    return c * d * (special.ellipe(m) - (1 - m) * special.ellipk(m)), c * special.ellipe(m)


@pytest.mark.parametrize("a2", [0.05, 0.3, 0.9, 0.999, 1.001, 1.7, 6.0])
def test_two_mode_closed_form_matches_printed_equations(a2):
    assert np.allclose(sign_average_two_modes(1.0, a2), paper_two_mode_average(1.0, a2), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("a", [[1, 0.3], [0.3, 1], [1, 1], [1, 1e-9], [1e-9, 1], [1, 0.999999],
                               [1, 1.0000001], [2.5, 0.0], [0.0, 0.7], [1, 0.5]])
def test_general_path_agrees_with_two_mode_closed_form(a):
    a = np.array(a, float)
    assert np.allclose(sign_average(a), sign_average_two_modes(*a), rtol=0, atol=1e-10)


def test_closed_form_is_clean_at_delta_one():
    g1, g2 = sign_average_two_modes(1.0, 1.0)
    assert g1 == pytest.approx(4 / np.pi**2, rel=1e-14) and g2 == pytest.approx(4 / np.pi**2, rel=1e-14)
    near = np.array(sign_average_two_modes(1.0, 1 - 1e-13))
    assert np.all(np.isfinite(near)) and np.allclose(near, 4 / np.pi**2, rtol=1e-10)


@pytest.mark.parametrize("a", [[1, 0.7, 0.5], [0.3, 1, 0.8], [1, 1, 1], [1, 0.5, 0.5], [1, 0.5, 0.501],
                               [1, 1e-6, 1e-3], [0.2, 0.3, 1], [1, 0.6, 0.6]])
def test_three_mode_general_path_matches_adaptive_quadrature(a):
    assert np.allclose(sign_average(np.array(a, float)), sign_average_3(a), rtol=0, atol=1e-8)


@pytest.mark.parametrize("a", [[1, 0.8, 0.6, 0.4], [1, 1 / 3, 1 / 3, 1 / 3], [0.2, 1, 0.9, 0.05],
                               [1, 0.9, 0.8, 0.7, 0.6], [1, 0.2, 0.2, 0.2, 0.2, 0.2]])
def test_euler_identity_against_bessel_integral(a):
    a = np.array(a, float)
    assert a @ sign_average(a) == pytest.approx(mean_abs_tip_velocity(a), abs=1e-8)


@pytest.mark.parametrize("p, x0", [([0.05, 0.02], 0.03), ([0.02, 0.05], 0.03), ([0.04, 0.04], 0.01),
                                   ([0.05, 0.02], -0.01), ([0.01, 0.01], 0.03), ([0.05, 1e-7], 0.03)])
def test_heaviside_two_mode_matches_adaptive_quadrature(p, x0):
    assert np.allclose(heaviside_average(np.array(p), x0), heaviside_fraction_2(p, x0), atol=1e-9)


def test_heaviside_zero_offset_is_a_quarter():
    # with x0 = 0 the active region covers half of every symmetric orbit
    assert np.allclose(heaviside_average(np.array([0.3, 0.2, 0.1]), 0.0), 0.25, atol=1e-10)


def test_sdof_sign_matches_section_2_1():
    ch = saf.Chain([2.0], [3.0], beta=0.02)
    sf = saf.SlowFlow(ch, SIGN)
    w, phi = np.sqrt(1.5), 1 / np.sqrt(2.0)
    A = np.array([[0.1], [1.0], [-0.4]])
    expected = -0.02 * w**2 * A / 2 + np.sign(A) * 2 * 0.02 * phi / (np.pi * w)
    assert np.allclose(sf.rhs(A), expected, rtol=1e-14)
    assert np.allclose(saf.SlowFlow(ch, SIGN, method="quadrature").rhs(A), expected, rtol=1e-13)


@pytest.mark.parametrize("A", [0.01, 0.03, 0.05, 0.2, 3.0])
def test_sdof_heaviside_matches_eq_18(A):
    beta, eps, x0 = 0.02, 0.03, 0.03
    ch = saf.Chain([1.0], [1.0], beta=beta)
    sf = saf.SlowFlow(ch, saf.HeavisideForcing(eps, x0))
    qt = eps / beta
    if A < x0:
        expected = beta * A / 2 * (-1 + qt)
    else:
        d = x0 / A
        expected = beta * A / 2 * (-1 + qt / np.pi * (np.pi - np.arccos(d) + d * np.sqrt(1 - d * d)))
    assert sf.rhs([A])[0] == pytest.approx(expected, rel=1e-13)


def random_chain(n, seed):
    rng = np.random.default_rng(seed)
    return saf.Chain(rng.uniform(0.3, 2, n), rng.uniform(0.3, 2, n), beta=0.01)


def two_mode_jacobian(sf, A):
    """Analytic Jacobian of eqs. 3-4 (both delta < 1 and > 1) from dE/dm = (E - K)/(2m)."""
    ch, eps = sf.chain, sf.forcing.eps
    b = np.abs(A * ch.tip * ch.omega)
    big, small = (0, 1) if b[0] >= b[1] else (1, 0)
    r = b[small] / b[big]
    m = r * r
    E, K = special.ellipe(m), special.ellipk(m)
    dE = (E - K) / (2 * m)
    B = (E - (1 - m) * K) / m
    dB = (K - 2 * B) / (2 * m)  # from d/dm[(E - (1-m)K)/m], using dK/dm = (E - (1-m)K)/(2m(1-m))
    c = 4 / np.pi**2
    g = np.empty(2)
    dg_dr = np.empty(2)
    g[big], dg_dr[big] = c * E, c * dE * 2 * r
    g[small], dg_dr[small] = c * r * B, c * (B + r * dB * 2 * r)
    dr = np.zeros(2)
    dr[small], dr[big] = 1 / b[big], -b[small] / b[big] ** 2
    dg = dg_dr[:, None] * dr[None, :] * (ch.tip * ch.omega)[None, :]
    coupling = eps * ch.tip / ch.omega
    return -np.diag(ch.decay_rates) + coupling[:, None] * dg


@pytest.mark.parametrize("A", [[1.0, 0.05], [0.2, 0.08], [0.01, 0.3]])
def test_jacobian_matches_differentiated_closed_form(A):
    ch = saf.Chain([1.0, 0.05], [1.0, 0.79], beta=0.02)
    for method in ("closed_form", "quadrature"):
        sf = saf.SlowFlow(ch, SIGN, method=method)
        J_exact = two_mode_jacobian(sf, np.array(A))
        assert np.allclose(sf.jacobian(A), J_exact, rtol=1e-6, atol=1e-7 * np.abs(J_exact).max())


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 4), st.integers(0, 10**6), st.lists(st.floats(-1, 1), min_size=4, max_size=4))
def test_slow_flow_is_odd_in_each_amplitude(n, seed, signs):
    ch = random_chain(n, seed)
    sf = saf.SlowFlow(ch, SIGN)
    A = np.abs(np.array(signs[:n])) + 0.1
    flips = np.where(np.array(signs[:n]) < 0, -1.0, 1.0)
    assert np.allclose(sf.rhs(A * flips), sf.rhs(A) * flips, rtol=1e-12, atol=1e-15)


def test_rhs_is_vectorised_over_leading_axes():
    ch = random_chain(3, 5)
    sf = saf.SlowFlow(ch, SIGN)
    A = np.random.default_rng(0).uniform(0.1, 1, (2, 3, 3))
    out = sf.rhs(A)
    assert out.shape == A.shape
    assert np.allclose(out[1, 2], sf.rhs(A[1, 2]))
    assert sf.jacobian(A).shape == (2, 3, 3, 3)


def test_integrate_matches_sdof_exponential_approach():
    ch = saf.Chain([1.0], [1.0], beta=0.02)
    sf = saf.SlowFlow(ch, SIGN)
    A_star = 4 * 0.02 / (np.pi * 0.02)
    t = np.linspace(0, 200, 11)
    traj = sf.integrate([0.2], (0, 200), t_eval=t)
    assert traj.success
    assert np.allclose(traj.A[0], A_star + (0.2 - A_star) * np.exp(-0.01 * t), rtol=1e-7)
    assert list(traj.to_frame().columns) == ["t", "A1"]


def test_bad_arguments():
    ch = random_chain(2, 0)
    sf = saf.SlowFlow(ch, SIGN)
    with pytest.raises(ValueError, match=r"`A` must have shape \(\.\.\., 2\)"):
        sf.rhs([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="`A` must be finite"):
        sf.rhs([np.nan, 1.0])
    with pytest.raises(ValueError, match="`method` must be one of"):
        saf.SlowFlow(ch, SIGN, method="grid")
    with pytest.raises(ValueError, match="`method`='closed_form' exists only"):
        saf.SlowFlow(random_chain(3, 0), SIGN, method="closed_form")
    with pytest.raises(ValueError, match="`forcing` must be"):
        saf.SlowFlow(ch, "sign")
    with pytest.raises(ValueError, match="`t_span` must be"):
        sf.integrate([0.1, 0.1], (1, 0))
    with pytest.raises(ValueError, match="not differentiable at the origin"):
        sf.jacobian([0.0, 0.0])
    with pytest.raises(ValueError, match="`eps` must be positive and finite"):
        saf.SignForcing(eps=-1)
    with pytest.raises(ValueError, match="`x0` must be finite"):
        saf.HeavisideForcing(eps=0.1, x0=np.inf)
