"""Bessel-product phase averages (issue 11) against independent references, n up to 20.

References: the nested phase quadrature (a different algorithm), the 2-DOF closed form
(eqs. 3-4), adaptive ``scipy.integrate.quad`` (of the phase integrals for n = 2-3, of the
1-D Bessel integral for n >= 8), Monte Carlo with its standard error, and central
differences of a tightened right-hand side for the exact Jacobian.
"""
import json
from pathlib import Path

import numpy as np
import pytest

import saf_core as saf
from saf_core.averaging import bessel_average as ba
from saf_core.averaging.slowflow import (general_path, heaviside_average, sign_average,
                                         sign_average_two_modes)

from reference_averages import (bessel_quad_sign_average, heaviside_fraction_2, monte_carlo_averages,
                                sign_average_3)

SIGN = saf.SignForcing(eps=0.02)


def comparable(n, seed):
    return np.random.default_rng(seed).uniform(0.2, 1.0, n)


def dominant(n, seed):
    return np.r_[1.0, np.random.default_rng(seed).uniform(0.02, 0.1, n - 1)]


@pytest.mark.parametrize("n", [3, 4, 5, 6])
@pytest.mark.parametrize("make", [comparable, dominant])
def test_sign_average_matches_nested_quadrature(n, make):
    a = make(n, n)
    assert np.allclose(ba.sign_average(a), sign_average(a, nodes=40), rtol=0, atol=1e-9)


@pytest.mark.parametrize("a", [[1, 0.3], [0.3, 1], [1, 0.999], [1, 1e-3], [2.5, 0.7]])
def test_two_modes_match_closed_form(a):
    a = np.array(a, float)
    assert np.allclose(ba.sign_average(a), sign_average_two_modes(*a), rtol=0, atol=1e-10)


@pytest.mark.parametrize("a", [[1, 0.7, 0.5], [1, 0.5, 0.5], [1, 0.5, 0.501], [0.2, 0.3, 1], [1, 1, 1]])
def test_three_modes_match_adaptive_quad_including_tangency(a):
    # [1, 0.5, 0.5]: a1 = a2 + a3 exactly, a non-oscillating tail term (omega = 0)
    assert np.allclose(ba.sign_average(np.array(a, float)), sign_average_3(a), rtol=0, atol=1e-9)


@pytest.mark.parametrize("n", [8, 12, 20])
def test_many_modes_match_adaptive_quad_of_the_bessel_integral(n):
    a = comparable(n, 100 + n)
    ref = np.array([bessel_quad_sign_average(a, i) for i in range(n)])
    assert np.allclose(ba.sign_average(a), ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("n", [12, 20])
def test_many_modes_one_dominant_match_nested_quadrature(n):
    a = dominant(n, n)
    assert np.allclose(ba.sign_average(a), sign_average(a), rtol=0, atol=1e-9)


@pytest.mark.parametrize("n", [4, 9, 20])
def test_sign_average_within_monte_carlo_error_bar(n):
    a = comparable(n, 7 * n)
    mean, err = monte_carlo_averages(a, seed=n)
    assert np.all(np.abs(ba.sign_average(a) - mean) < 5 * err)
    assert err.max() < 2e-3  # the check has teeth: differences of 1e-2 fail


@pytest.mark.parametrize("p, x0", [([0.05, 0.02], 0.03), ([0.02, 0.05], 0.03), ([0.04, 0.04], 0.01),
                                   ([0.05, 0.02], -0.01), ([0.01, 0.01], 0.03)])
def test_heaviside_two_modes_match_adaptive_quad(p, x0):
    assert np.allclose(ba.heaviside_average(np.array(p), x0), heaviside_fraction_2(p, x0), atol=1e-9)


@pytest.mark.parametrize("n, x0", [(3, 0.3), (4, -0.2), (5, 0.05), (6, 0.6)])
def test_heaviside_matches_nested_quadrature(n, x0):
    p = comparable(n, 3 * n)
    assert np.allclose(ba.heaviside_average(p, x0), heaviside_average(p, x0, nodes=40), atol=1e-9)


@pytest.mark.parametrize("n, x0", [(8, 0.4), (20, -0.5)])
def test_heaviside_within_monte_carlo_error_bar(n, x0):
    p = comparable(n, 5 * n)
    mean, err = monte_carlo_averages(p, x0=x0, seed=n)
    assert np.all(np.abs(ba.heaviside_average(p, x0) - mean) < 5 * err)


def test_zero_contributions_drop_out():
    a = np.array([0.8, 0.0, 0.5, 0.3, 0.0])
    G = ba.sign_average(a)
    assert G[1] == 0 and G[4] == 0
    assert np.allclose(G[[0, 2, 3]], ba.sign_average(a[[0, 2, 3]]), atol=1e-14)
    P = ba.heaviside_average(a, 0.2)
    assert np.allclose(P, heaviside_average(a, 0.2, nodes=40), atol=1e-9)


def central_difference(f, x, h):
    cols = [(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(x.size)]
    return np.array(cols).T


def tight_sign(a):
    return ba.sign_average(a, tol=1e-14)


@pytest.mark.parametrize("n", [3, 4, 6, 8, 12])
def test_sign_jacobian_matches_central_differences(n):
    a = comparable(n, 11 * n)
    _, dG = ba.sign_average(a, want_jac=True)
    fd = central_difference(tight_sign, a, 1e-5)
    assert np.allclose(dG, fd, rtol=0, atol=1e-7)
    assert np.allclose(a @ dG.T, 0, atol=1e-8)  # G is homogeneous of degree 0


@pytest.mark.parametrize("n, x0", [(2, 0.3), (3, -0.2), (5, 0.4), (8, 0.1)])
def test_heaviside_jacobian_matches_central_differences(n, x0):
    p = comparable(n, 13 * n)
    _, dP = ba.heaviside_average(p, x0, want_jac=True)
    fd = central_difference(lambda q: ba.heaviside_average(q, x0, tol=1e-14), p, 1e-5)
    assert np.allclose(dP, fd, rtol=0, atol=1e-7)


def random_chain(n, seed):
    rng = np.random.default_rng(seed)
    return saf.Chain(rng.uniform(0.3, 2, n), rng.uniform(0.3, 2, n), beta=0.01)


@pytest.mark.parametrize("n", [2, 3, 5])
@pytest.mark.parametrize("forcing", [SIGN, saf.HeavisideForcing(eps=0.03, x0=0.01)])
def test_slow_flow_jacobian_with_signs_and_a_zero_amplitude(n, forcing):
    ch = random_chain(n, n)
    sf = saf.SlowFlow(ch, forcing)
    rng = np.random.default_rng(n)
    A = rng.uniform(0.2, 1.0, n) * np.where(rng.uniform(size=n) < 0.5, -1, 1) / ch.tip
    if isinstance(forcing, saf.SignForcing):
        A /= ch.omega
    else:
        A *= 0.03
    for zero in (None, n - 1):
        B = A.copy()
        if zero is not None:
            B[zero] = 0.0
        h = 1e-5 * np.abs(B).max()
        fd = central_difference(sf.rhs, B, h)
        J = sf.jacobian(B)
        scale = np.abs(J).max()
        assert np.allclose(J, fd, rtol=0, atol=2e-5 * scale), (zero, np.abs(J - fd).max() / scale)


def test_zero_amplitude_slope_is_the_out_of_plane_eigenvalue_of_eq_9():
    ch = saf.design_for_q([1.14, 1.19], beta=0.02)
    for point in saf.mixed_points(ch, SIGN, modes=(1, 2)):
        J = saf.SlowFlow(ch, SIGN).jacobian(point.amplitudes)
        assert J[2, 2] == pytest.approx(saf.out_of_plane_eigenvalue(ch, SIGN, point.amplitudes, 3),
                                        rel=1e-10)


def test_path_choice():
    assert general_path(comparable(8, 1)) == "bessel"
    assert general_path(np.array([1.0, 0.6, 1e-4])) == "nested"  # a tiny contribution stretches T
    assert general_path(np.array([1.0, 0.4])) == "nested"
    ch = random_chain(4, 2)
    A = np.array([0.3, 0.2, 0.25, 0.4]) / ch.tip
    nested = saf.SlowFlow(ch, SIGN, method="nested").rhs(A)
    bessel = saf.SlowFlow(ch, SIGN, method="bessel").rhs(A)
    assert np.allclose(nested, bessel, rtol=0, atol=1e-9 * np.abs(nested).max())


REFERENCE = json.loads((Path(__file__).parent / "critical_points_reference.json").read_text())


@pytest.mark.parametrize("case", REFERENCE["cases"], ids=[c["name"] for c in REFERENCE["cases"]])
def test_find_critical_points_finds_the_same_points_as_before(case):
    ch = saf.Chain(case["masses"], case["stiffnesses"], beta=case["beta"])
    f = case["forcing"]
    forcing = saf.SignForcing(f["eps"]) if f["kind"] == "sign" else saf.HeavisideForcing(f["eps"], f["x0"])
    found = saf.find_critical_points(saf.SlowFlow(ch, forcing), **case["kwargs"])
    assert len(found) == len(case["points"])
    for new, old in zip(found, case["points"]):
        assert list(new.modes) == old["modes"] and new.kind == old["kind"]
        assert np.allclose(new.amplitudes, old["amplitudes"], rtol=1e-7, atol=1e-12)
        assert np.allclose(np.sort(np.real(new.eigenvalues)), np.sort(old["eigenvalues_real"]),
                           rtol=1e-5, atol=1e-7 * np.abs(old["eigenvalues_real"]).max())


def test_jacobian_tol_is_checked_and_looser_tol_stays_close():
    ch = random_chain(4, 9)
    sf = saf.SlowFlow(ch, SIGN)
    A = np.array([0.3, 0.2, 0.25, 0.4]) / (ch.tip * ch.omega)
    for bad in (0, -1e-3, np.nan):
        with pytest.raises(ValueError, match="`tol` must be positive and finite"):
            sf.jacobian(A, tol=bad)
    tight, loose = sf.jacobian(A), sf.jacobian(A, tol=1e-6)
    assert np.allclose(tight, loose, rtol=0, atol=1e-5 * np.abs(tight).max())


@pytest.mark.parametrize("A", [0.005, 0.02, 0.05, 0.3])
def test_sdof_heaviside_jacobian_is_the_slope_of_eq_18(A):
    beta, eps, x0 = 0.02, 0.03, 0.01
    ch = saf.Chain([1.0], [1.0], beta=beta)
    sf = saf.SlowFlow(ch, saf.HeavisideForcing(eps, x0))
    f = lambda a: saf.heaviside_sdof_rhs(a, omega=1.0, beta=beta, q_tilde=eps / beta, x0=x0)
    h = 1e-6 * A
    assert sf.jacobian([A])[0, 0] == pytest.approx((f(A + h) - f(A - h)) / (2 * h), rel=1e-7, abs=1e-12)


@pytest.mark.parametrize("x0", [0.03, -0.03])
@pytest.mark.parametrize("A_scale", [1e-310, 1e-200, 1e-3])
def test_heaviside_amplitudes_below_the_offset_follow_the_linear_branch_of_eq_18(x0, A_scale):
    # all |x_n| < |x0|: the step is always on (x0 > 0) or always off (x0 < 0), so every
    # mode follows the A < x0 branch of eq. 18: dA/dt = (beta omega^2 A / 2)(-1 + q~ H(x0))
    ch = saf.Chain([1.0, 0.6, 0.3, 0.1], [1.0, 0.8, 0.5, 0.3], beta=0.02)
    forcing = saf.HeavisideForcing(0.05, x0)
    A = A_scale * np.array([1.0, 2.0, 0.5, 1.5])
    expected = ch.decay_rates * A * (-1 + (ch.q_tilde(0.05) if x0 > 0 else 0.0))
    with np.errstate(over="raise", divide="raise", invalid="raise"):  # underflow is harmless
        assert general_path(np.abs(A * ch.tip), heaviside=True, x0=x0) == "nested"
        got = saf.SlowFlow(ch, forcing).rhs(A)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=0)
