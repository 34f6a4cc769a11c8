"""Modal analysis of the fixed-free chain (eq. 1) against independent constructions."""
import warnings

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

import saf_core as saf

positive = st.floats(0.2, 5.0)


def chains(min_n=2, max_n=6):
    return st.integers(min_n, max_n).flatmap(
        lambda n: st.tuples(st.lists(positive, min_size=n, max_size=n),
                            st.lists(positive, min_size=n, max_size=n)))


def stiffness_by_energy(k):
    """K from the spring energy sum_j k_j (x_j - x_{j-1})^2 / 2, x_0 = 0."""
    n = len(k)
    K = np.zeros((n, n))
    for j, kj in enumerate(k):
        d = np.zeros(n)
        d[j] = 1.0
        if j > 0:
            d[j - 1] = -1.0
        K += kj * np.outer(d, d)
    return K


@settings(max_examples=40, deadline=None)
@given(chains())
def test_modes_are_mass_orthonormal_and_diagonalise_k(mk):
    m, k = mk
    ch = saf.Chain(m, k, beta=0.01)
    Phi = ch.modes
    assert np.allclose(ch.K, stiffness_by_energy(k))
    assert np.allclose(Phi.T @ np.diag(m) @ Phi, np.eye(len(m)), atol=1e-10)
    assert np.allclose(Phi.T @ ch.K @ Phi, np.diag(ch.omega**2), atol=1e-9 * ch.omega.max() ** 2)
    assert np.all(np.diff(ch.omega) > 0)
    assert np.all(ch.tip > 0)
    assert np.allclose(ch.C, 0.01 * ch.K)


@settings(max_examples=40, deadline=None)
@given(chains(), st.floats(0.1, 10.0), st.floats(0.1, 10.0))
def test_q_is_invariant_under_scaling_masses_or_stiffnesses(mk, mass_scale, stiffness_scale):
    m, k = mk
    base = saf.Chain(m, k, beta=0.01)
    scaled_m = saf.Chain(np.array(m) * mass_scale, k, beta=0.01)
    scaled_k = saf.Chain(m, np.array(k) * stiffness_scale, beta=0.01 / stiffness_scale)
    assert np.allclose(base.q, scaled_m.q, rtol=1e-9)
    assert np.allclose(base.q, scaled_k.q, rtol=1e-9)


def test_q_matrix_is_consistent_with_definition():
    ch = saf.Chain([1.0, 0.7, 0.2], [1.0, 0.5, 0.3], beta=0.01)
    w2, vecs = scipy.linalg.eigh(ch.K, ch.M)
    tip = np.abs(vecs[-1])
    w = np.sqrt(w2)
    for i in range(3):
        for j in range(3):
            assert ch.q_matrix[i, j] == pytest.approx((tip[j] * w[i] / (tip[i] * w[j])) ** 2, rel=1e-12)
    assert np.allclose(ch.q, ch.q_matrix[0, 1:])
    assert ch.q_tilde(0.05) == pytest.approx(tip**2 * 0.05 / (0.01 * w2), rel=1e-12)


def test_two_dof_frequencies_match_the_quadratic_formula():
    m1, m2, k1, k2 = 1.0, 0.05, 1.0, 0.79
    ch = saf.Chain([m1, m2], [k1, k2], beta=0.02)
    a = m1 * m2
    b = -(m1 * k2 + m2 * (k1 + k2))
    c = k1 * k2
    roots = np.sort(np.roots([a, b, c]))
    assert np.allclose(ch.omega**2, roots, rtol=1e-12)


def test_sdof_modal_data():
    ch = saf.Chain([4.0], [9.0], beta=0.02)
    assert ch.omega[0] == pytest.approx(1.5)
    assert ch.tip[0] == pytest.approx(0.5)
    assert ch.q.size == 0


def test_modal_round_trip():
    ch = saf.Chain([1.0, 0.7, 0.2], [1.0, 0.5, 0.3], beta=0.01)
    x, v = np.array([0.1, -0.2, 0.3]), np.array([0.0, 1.0, -1.0])
    y, yd = ch.to_modal(x, v)
    x2, v2 = ch.from_modal(y, yd)
    assert np.allclose(x, x2) and np.allclose(v, v2)


@pytest.mark.parametrize("kwargs, match", [
    (dict(masses=[1, -1], stiffnesses=[1, 1], beta=0.01), "`masses` must be positive and finite"),
    (dict(masses=[1, np.nan], stiffnesses=[1, 1], beta=0.01), "`masses` must be positive and finite"),
    (dict(masses=[[1, 2]], stiffnesses=[1, 1], beta=0.01), "`masses` must be a non-empty 1-D"),
    (dict(masses=[1, 2], stiffnesses=[1], beta=0.01), "`stiffnesses` must have 2 entries"),
    (dict(masses=[1, 2], stiffnesses=[1, np.inf], beta=0.01), "`stiffnesses` must be positive and finite"),
    (dict(masses=[1, 2], stiffnesses=[1, 1], beta=0.0), "`beta` must be positive and finite"),
    (dict(masses=[1, 2], stiffnesses=[1, 1], beta="x"), "`beta` must be a number"),
    (dict(masses=[], stiffnesses=[], beta=0.1), "`masses` must be a non-empty"),
])
def test_bad_chain_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        saf.Chain(**kwargs)


def test_nearly_repeated_frequencies_are_rejected():
    # a tiny tip mass on a tiny spring tuned to the first oscillator: gap ~ 1e-7
    with pytest.raises(ValueError, match="repeated natural frequencies"):
        saf.Chain([1.0, 1e-14], [1.0, 1e-14], beta=0.01)


def test_heavy_damping_warns():
    with pytest.warns(saf.AveragingValidityWarning, match="damping ratios"):
        saf.Chain([1.0, 0.1], [1.0, 1.0], beta=0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        saf.Chain([1.0, 0.1], [1.0, 1.0], beta=0.02)


def test_odd_harmonic_resonance_detection():
    ch = saf.Chain([1.0, 0.05], [1.0, 0.79], beta=0.02)
    ratio = ch.omega[1] / ch.omega[0]
    k = 2 * round((ratio - 1) / 2) + 1
    assert (ch.frequency_ratio_resonances(tol=abs(ratio / k - 1) * 1.01) == [(1, 2, k)])
    assert ch.frequency_ratio_resonances(tol=abs(ratio / k - 1) * 0.99) == []


def test_even_harmonics_are_flagged_only_when_asked():
    ch = saf.design_for_q_tilde([0.5, 1.5], eps=0.05, beta=0.02, resonance_tol=0.02)
    ratio = ch.omega[1] / ch.omega[0]
    k = int(round(ratio))
    tol = abs(ratio / k - 1) * 1.01
    assert ((1, 2, k) in ch.frequency_ratio_resonances(tol, harmonics="all"))
    assert ((1, 2, k) in ch.frequency_ratio_resonances(tol)) == (k % 2 == 1)
    with pytest.raises(ValueError, match="`harmonics` must be"):
        ch.frequency_ratio_resonances(0.02, harmonics="even")
