"""Critical points: closed forms (eqs. 6-10, 13-14, 18, Tables 1-4) against numerics."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import optimize, special

import saf_core as saf
from saf_core import (heaviside_delta_hat, planar_saddle_eigenvalue_ratio, stability_code_from_q,
                      stability_code_from_q_tilde)

SIGN = saf.SignForcing(eps=0.02)
BETA = 0.02


def fd_eigenvalues(sf, A):
    return np.sort(np.real(np.linalg.eigvals(sf.jacobian(A))))


@settings(max_examples=20, deadline=None)
@given(st.integers(2, 6), st.integers(0, 10**6))
def test_axial_points_are_zeros_with_closed_form_eigenvalues(n, seed):
    rng = np.random.default_rng(seed)
    ch = saf.Chain(rng.uniform(0.3, 2, n), rng.uniform(0.3, 2, n), beta=0.01)
    sf = saf.SlowFlow(ch, SIGN)
    for point in saf.axial_points(ch, SIGN):
        scale = SIGN.eps * ch.tip / ch.omega  # size of the forcing term
        assert np.all(np.abs(sf.rhs(point.amplitudes)) < 1e-9 * scale.max())
        assert np.allclose(np.sort(point.eigenvalues), fd_eigenvalues(sf, point.amplitudes),
                           rtol=1e-5, atol=1e-7 * ch.decay_rates.max())


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 6), st.integers(0, 10**6))
def test_some_axial_cycle_is_always_stable_under_sign_forcing(n, seed):
    rng = np.random.default_rng(seed)
    ch = saf.Chain(rng.uniform(0.1, 3, n), rng.uniform(0.1, 3, n), beta=0.01)
    assert "S" in saf.stability_code(ch, SIGN)


@pytest.mark.parametrize("q, both_stable", [(0.49, False), (0.51, True), (1.99, True), (2.01, False)])
def test_eq_8_bistability_window_on_both_sides(q, both_stable):
    ch = saf.design_for_q([q], beta=BETA)
    sf = saf.SlowFlow(ch, SIGN)
    stable = [np.all(fd_eigenvalues(sf, p.amplitudes) < 0) for p in saf.axial_points(ch, SIGN)]
    assert all(stable) == both_stable
    assert (saf.stability_code(ch, SIGN) == "SS") == both_stable
    assert bool(saf.mixed_points(ch, SIGN)) == both_stable  # Table 2 / Fig. 3(a)


TABLE_1 = [  # (q1, q2), code; each boundary of Table 1 crossed at +-0.01
    ((1.99, 0.3), "SSU"), ((2.01, 0.3), "USU"), ((0.3, 1.99), "SUS"), ((0.3, 2.01), "UUS"),
    ((0.49, 0.2), "SUU"), ((0.51, 0.2), "SSU"), ((0.8, 1.59), "SSS"), ((0.8, 1.61), "SUS"),
    ((1.0, 0.49), "SSU"), ((1.0, 0.51), "SSS"), ((1.5, 0.74), "SSU"), ((1.5, 0.76), "SSS"),
]


@pytest.mark.parametrize("q, code", TABLE_1)
def test_table_1_boundaries_on_designed_chains(q, code):
    ch = saf.design_for_q(q, beta=BETA)
    assert saf.stability_code(ch, SIGN) == code
    assert stability_code_from_q(q) == code
    sf = saf.SlowFlow(ch, SIGN)
    numeric = "".join("S" if np.all(fd_eigenvalues(sf, p.amplitudes) < 0) else "U"
                      for p in saf.axial_points(ch, SIGN))
    assert numeric == code


@pytest.mark.parametrize("q", [0.51, 0.75, 0.99, 1.0, 1.01, 1.5, 1.99])
def test_mixed_point_solves_eq_5_and_is_a_planar_saddle(q):
    ch = saf.design_for_q([q], beta=BETA)
    sf = saf.SlowFlow(ch, SIGN, method="quadrature")
    (point,) = saf.mixed_points(ch, SIGN)
    scale = SIGN.eps * ch.tip / ch.omega
    assert np.all(np.abs(sf.rhs(point.amplitudes)) < 1e-9 * scale.max())
    eig = fd_eigenvalues(sf, point.amplitudes)
    assert eig[0] < 0 < eig[1] and point.kind == "saddle"
    # eq. 5 in the paper's form with delta = Phi_22 omega_2 A_2 / (Phi_21 omega_1 A_1)
    b = point.amplitudes * ch.tip * ch.omega
    d = b[1] / b[0]
    if d < 1:
        F = (d**2 / q - 1) * special.ellipe(d**2) + (1 - d**2) * special.ellipk(d**2)
    else:
        F = (1 - q / d**2) * special.ellipe(d**-2) - (1 - d**-2) * special.ellipk(d**-2)
    assert abs(F) < 1e-9 or (q == 1.0 and d == pytest.approx(1.0))


def test_root_locus_leaves_mode_2_axis_at_half_and_reaches_mode_1_axis_at_two():
    ratios = [saf.mixed_mode_ratio(q) for q in (0.5 + 1e-6, 2 - 1e-6)]
    assert ratios[0] > 50 and ratios[1] < 0.02  # delta -> inf (mode 2 axis), delta -> 0 (mode 1 axis)
    qs = np.linspace(0.51, 1.99, 40)
    deltas = np.array([saf.mixed_mode_ratio(q) for q in qs])
    assert np.all(np.diff(deltas) < 0)  # one saddle that migrates monotonically


@pytest.mark.parametrize("q", [(1.14, 1.19), (1.067, 0.422), (0.8, 1.3)])
def test_out_of_plane_eigenvalue_eq_9_matches_numerical_jacobian(q):
    ch = saf.design_for_q(q, beta=BETA)
    sf = saf.SlowFlow(ch, SIGN)
    for pair in [(1, 2), (1, 3), (2, 3)]:
        for point in saf.mixed_points(ch, SIGN, modes=pair):
            out_mode = ({1, 2, 3} - set(pair)).pop()
            J = sf.jacobian(point.amplitudes)
            lam = point.out_of_plane_eigenvalues[0]
            assert lam == pytest.approx(J[out_mode - 1, out_mode - 1], rel=1e-5)
            growth = planar_saddle_eigenvalue_ratio(ch.q_matrix, pair, out_mode)
            assert lam == pytest.approx(growth * ch.decay_rates[out_mode - 1], rel=1e-10)
            assert point.label[-1] == ("-" if lam < 0 else "+")


def test_eq_10_limits_of_the_out_of_plane_sign():
    # plane (1,2) saddle born at q1 -> 0.5 (delta -> inf): sign(q2/q1 - 2); at q1 -> 2: sign(q2 - 2)
    for q2 in (0.3, 0.99, 1.01, 1.8):
        qm = saf.q_matrix_from_q([0.5 + 1e-9, q2])
        assert np.sign(planar_saddle_eigenvalue_ratio(qm, (1, 2), 3)) == np.sign(q2 / 0.5 - 2)
        qm = saf.q_matrix_from_q([2 - 1e-9, q2])
        assert np.sign(planar_saddle_eigenvalue_ratio(qm, (1, 2), 3)) == np.sign(q2 - 2)


def test_amplitude_bounds_reduce_to_eq_11():
    ch = saf.design_for_q([1.14, 1.19], beta=BETA)
    q1, q2 = ch.q
    w, phi = ch.omega, ch.tip
    c = 2 * SIGN.eps * phi[0] / (np.pi * BETA * w[0])
    L = saf.amplitude_bounds(ch, SIGN)
    assert L[0] == pytest.approx(c / w[0] ** 2 * (1 + np.sqrt(1 + q1 + q2)), rel=1e-12)
    assert L[1] == pytest.approx(c / w[1] ** 2 * (np.sqrt(q1) + np.sqrt(1 + q1 + q2)), rel=1e-12)
    assert L[2] == pytest.approx(c / w[2] ** 2 * (np.sqrt(q2) + np.sqrt(1 + q1 + q2)), rel=1e-12)
    assert np.all(L[1:] < 2 * L[0])


def test_search_recovers_closed_form_points_and_finds_only_unstable_interior_ones():
    ch = saf.design_for_q([1.14, 1.19], beta=BETA)  # SSS: three nodes and three planar saddles
    sf = saf.SlowFlow(ch, SIGN)
    found = saf.find_critical_points(sf, n_starts=12, seed=1)
    L = saf.amplitude_bounds(ch, SIGN)
    assert all(np.all(p.amplitudes <= L) for p in found)
    expected = saf.axial_points(ch, SIGN) + [p for pair in [(1, 2), (1, 3), (2, 3)]
                                             for p in saf.mixed_points(ch, SIGN, modes=pair)]
    for e in expected:
        match = [p for p in found if p.modes == e.modes]
        assert len(match) == 1 and np.allclose(match[0].amplitudes, e.amplitudes, rtol=1e-7)
    interior = [p for p in found if len(p.modes) == 3]
    assert len(found) == len(expected) + len(interior)
    # fully mixed points (quasi-periodic solutions) exist here, but none is stable
    for p in interior:
        assert np.all(np.abs(sf.rhs(p.amplitudes)) < 1e-12) and not p.stable and p.kind == "saddle"


# --- Heaviside forcing ----------------------------------------------------------------

@pytest.mark.parametrize("q_tilde, exists", [(0.99, False), (1.01, True), (1.99, True), (2.01, False)])
def test_table_4_sdof_existence_on_both_sides(q_tilde, exists):
    x0, beta = 0.03, 0.02
    ch = saf.Chain([1.0], [1.0], beta=beta)
    forcing = saf.HeavisideForcing(eps=q_tilde * beta, x0=x0)
    points = saf.axial_points(ch, forcing)
    assert bool(points) == exists
    # independent scan of eq. 18 for a sign change at A > x0
    A = np.geomspace(x0 * 1.0001, 1e4 * x0, 4000)
    d = x0 / A
    f = -1 + q_tilde / np.pi * (np.pi - np.arccos(d) + d * np.sqrt(1 - d * d))
    assert bool(np.any(np.diff(np.sign(f)) != 0)) == exists
    if exists:
        sf = saf.SlowFlow(ch, forcing)
        (p,) = points
        assert abs(sf.rhs(p.amplitudes)[0]) < 1e-14
        assert p.stable and fd_eigenvalues(sf, p.amplitudes)[0] == pytest.approx(p.eigenvalues[0], rel=1e-5)
    assert saf.trivial_point(ch, forcing).stable == (q_tilde < 1)


def test_heaviside_negative_offset_decays():
    ch = saf.Chain([1.0], [1.0], beta=0.02)
    forcing = saf.HeavisideForcing(eps=1.67 * 0.02, x0=-0.03)  # Fig. 10(c)-(d)
    assert len(saf.axial_points(ch, forcing)) == 0 and saf.trivial_point(ch, forcing).stable


def test_eqs_13_14_thresholds_on_both_sides():
    q2 = 1.55
    d2 = heaviside_delta_hat(q2, 1.0)
    q4_edge = np.pi / np.arccos(-d2)  # eq. 13 with equality
    for q4, stable in [(q4_edge - 0.01, True), (q4_edge + 0.01, False)]:
        assert stability_code_from_q_tilde([0.5, q2, 0.5, q4])[1] == ("S" if stable else "U")


@pytest.mark.parametrize("q_tilde", [[0.5, 1.66, 0.5, 1.23], [0.5, 1.55, 0.5, 1.55], [0.5, 1.23, 0.5, 1.77]])
def test_heaviside_4dof_axial_eigenvalues_match_numerical_jacobian(q_tilde):
    eps = 0.05
    # the averaged flow only: the designer's locking-width screen has nothing to decide
    ch = saf.design_for_q_tilde(q_tilde, eps=eps, beta=BETA, screen="off")
    forcing = saf.HeavisideForcing(eps=eps, x0=0.03)
    sf = saf.SlowFlow(ch, forcing)
    points = saf.axial_points(ch, forcing)
    assert [p.modes for p in points] == [(2,), (4,)]  # Table 3: q~1, q~3 < 1
    for p in points:
        assert np.all(np.abs(sf.rhs(p.amplitudes)) < 1e-10 * eps * ch.tip.max() ** 2)
        assert np.allclose(np.sort(p.eigenvalues), fd_eigenvalues(sf, p.amplitudes),
                           rtol=1e-5, atol=1e-7 * ch.decay_rates.max())
    assert saf.stability_code(ch, forcing) == stability_code_from_q_tilde(q_tilde)


def test_bad_arguments():
    ch = saf.Chain([1.0, 0.5], [1.0, 0.5], beta=0.02)
    with pytest.raises(ValueError, match="`modes` must be two distinct modes"):
        saf.mixed_points(ch, SIGN, modes=(1, 3))
    with pytest.raises(ValueError, match="`forcing`: the bounds of eq. 11"):
        saf.amplitude_bounds(ch, saf.HeavisideForcing(0.05, 0.03))
    with pytest.raises(ValueError, match="`chain` must be"):
        saf.axial_points("chain", SIGN)
    with pytest.raises(ValueError, match="`n_starts` must be a positive integer"):
        saf.find_critical_points(saf.SlowFlow(ch, SIGN), n_starts=0)


@pytest.mark.parametrize("q", [0.39, 0.6, 0.75, 1.3, 1.9, 3.4])
def test_eq_5_root_is_the_mixed_mode_ratio(q):
    delta = np.concatenate([np.linspace(0.01, 0.999, 400), np.linspace(1.001, 30, 400)])
    F = saf.saddle_function(delta, q)
    change = np.flatnonzero(np.diff(np.sign(F)) != 0)
    change = change[np.abs(delta[change] - 1) > 0.01]  # ignore the jump at delta = 1
    root = saf.mixed_mode_ratio(q)
    if 0.5 < q < 2:
        assert change.size == 1 and abs(saf.saddle_function(root, q)) < 1e-12
        assert delta[change[0]] <= root <= delta[change[0] + 1]
    else:
        assert change.size == 0 and np.isnan(root)
    assert np.isnan(saf.saddle_function(1.0, q))


@pytest.mark.parametrize("q_tilde, stable", [([0.5, 0.99, 0.4, 0.6], True), ([0.5, 1.01, 0.4, 0.6], False),
                                             ([0.98, 0.5, 0.99, 0.3], True), ([0.5, 0.5, 0.4, 1.02], False)])
def test_trivial_solution_stable_iff_every_q_tilde_below_one(q_tilde, stable):
    eps, x0 = 0.05, 0.03
    ch = saf.design_for_q_tilde(q_tilde, eps=eps, beta=BETA, screen="off")   # averaged flow only
    forcing = saf.HeavisideForcing(eps, x0)
    sf = saf.SlowFlow(ch, forcing)
    # near the origin the whole orbit lies in the active region: linear growth rates
    A = np.full(ch.n, 1e-4 * x0) / ch.tip
    J = sf.jacobian(A)
    assert np.allclose(np.diag(J), saf.trivial_point(ch, forcing).eigenvalues, rtol=1e-6)
    assert np.all(np.linalg.eigvals(J).real < 0) == stable == saf.trivial_point(ch, forcing).stable


def test_points_are_frozen_and_tabulate_as_a_collection():
    import dataclasses

    ch = saf.design_for_q([1.14, 1.19], beta=BETA)
    points = saf.axial_points(ch, SIGN) + saf.mixed_points(ch, SIGN, modes=(1, 2))
    assert isinstance(points, saf.CriticalPoints) and len(points) == 4
    with pytest.raises(dataclasses.FrozenInstanceError):
        points[-1].label = "changed"
    frame = points.to_frame()
    assert frame["modes"].tolist() == [(1,), (2,), (3,), (1, 2)]
    assert frame["label"].iloc[-1] == points[-1].label and points[-1].label[:5] == "alpha"
    assert saf.CriticalPoints(list(points)[:2]).to_frame().shape[0] == 2
    assert ([] + points)[0] is points[0]
    with pytest.raises(TypeError, match="`points`"):
        saf.CriticalPoints([1, 2])


def test_planar_saddle_at_equal_contributions_has_limit_eigenvalues():
    """At q_13 = 1 (delta = 1) the Jacobian is infinite (K(1)); the finite in-plane
    eigenvalue must be the limit of the eigenvalues at nearby unequal amplitudes,
    extrapolated here in 1/lambda_big from direct Jacobians (convergence is ~1/log h)."""
    sign = saf.SignForcing(eps=0.02)
    # a chain with q = (0.4, 1.0) whose mode-1/mode-3 point has exactly equal tip
    # contributions in floating point (the designer's chain of commit 36087f6; a design
    # an ulp away has finite, merely large, Jacobian entries)
    ch = saf.Chain([1.0, 1.0484576649389281, 0.08414373084893402],
                   [1.0, 1.1148070087396997, 0.2857306988174656], beta=0.02)
    np.testing.assert_allclose(ch.q, [0.4, 1.0], rtol=1e-14)
    (point,) = saf.mixed_points(ch, sign, modes=(1, 3))
    assert point.kind == "saddle" and not point.stable
    finite = point.eigenvalues[np.isfinite(point.eigenvalues)]
    assert finite.size == 1 and np.isposinf(point.out_of_plane_eigenvalues).all()
    flow = saf.SlowFlow(ch, sign)
    small, big = [], []
    for h in (1e-6, 1e-8, 1e-10, 1e-12):
        shifted = point.amplitudes.copy()
        shifted[2] *= 1 - h
        eig = np.sort(np.linalg.eigvals(flow.jacobian(shifted)[np.ix_([0, 2], [0, 2])]).real)
        small.append(eig[0])
        big.append(eig[1])
    limit = np.polyfit(1 / np.array(big), small, 2)[-1]
    assert abs(small[-1] / finite[0] - 1) > 1e-3          # the direct values are still off
    assert finite[0] == pytest.approx(limit, rel=1e-4)


def test_tangent_contributions_of_three_modes_raise_a_clear_error():
    from saf_core.averaging.critical import _tangent_pair_eigenvalues
    sign = saf.SignForcing(eps=0.02)
    ch = saf.design_for_q([0.4, 1.0], beta=0.02)
    flow = saf.SlowFlow(ch, sign)
    A = np.array([1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="not differentiable"):
        _tangent_pair_eigenvalues(flow, A, np.full((3, 3), np.inf))


def test_heaviside_planar_search_survives_a_root_finder_step_to_nan():
    # chapter 5's slider frame q~2 = 1.05, q~4 = 1.95: from one start of the grid the
    # root finder steps to NaN amplitudes; that start is dropped, not an error
    forcing = saf.HeavisideForcing(eps=0.05, x0=0.03)
    ch = saf.design_for_q_tilde([None, 1.05, None, 1.95], eps=0.05, beta=BETA)
    points = saf.mixed_points(ch, forcing, modes=(2, 4))
    assert all(np.isfinite(p.amplitudes).all() and p.amplitudes[[1, 3]].min() > 0 for p in points)
