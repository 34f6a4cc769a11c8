"""Inverse design (saf_core.design): every returned chain is re-analysed here by an
independent route -- matrices built in this file, scipy.linalg.eigh, own resonance
and bound checks -- and compared with the targets."""
from __future__ import annotations

import functools
import json
import math
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

import saf_core as saf
from saf_core.design import search as design_search
from saf_core.design import targets as design_targets
from saf_core.design.kernel import modal_log_derivatives as _modal_log_derivatives
from saf_core.resonance.screen import locking_screen

BETA = 0.02
EPS = 0.05
RTOL = 1e-10
RESONANCE_TOL = 0.02
RATIO_BOUND = 1e3

# Parameter points of the paper: Fig. 2 (2-DOF), Figs. 6 and 9 (3-DOF), Fig. 8 (4-DOF).
FIG2_Q = [0.39, 0.75, 3.4]
FIG6_9_Q = [(0.1, 0.1), (1.067, 0.422), (1.14, 1.19), (1.14, 1.191),
            (2.678, 0.744), (0.1, 1.389), (0.422, 3.0), (1.711, 3.0)]
FIG8_Q_TILDE = [(1.66, 1.23), (1.55, 1.55), (1.23, 1.77)]


# -- independent re-analysis ---------------------------------------------------------
def modal_data(masses, stiffnesses):
    """Natural frequencies and |tip entries| of mass-normalised modes, built from scratch."""
    m = np.asarray(masses, float)
    k = np.asarray(stiffnesses, float)
    k_next = np.append(k[1:], 0.0)
    K = np.diag(k + k_next) - np.diag(k[1:], 1) - np.diag(k[1:], -1)
    lam, phi = scipy.linalg.eigh(K, np.diag(m))
    return np.sqrt(lam), np.abs(phi[-1])


def q_of(ch):
    w, tip = modal_data(ch.masses, ch.stiffnesses)
    r = (tip / w) ** 2
    return r[1:] / r[0]


def q_tilde_of(ch, eps, *, masses=None, stiffnesses=None):
    w, tip = modal_data(ch.masses if masses is None else masses,
                        ch.stiffnesses if stiffnesses is None else stiffnesses)
    return (tip / w) ** 2 * eps / ch.beta


def distance_to_odd(ratio):
    """Relative distance of a frequency ratio >= 1 to the nearest odd integer."""
    odd = np.arange(1, 2 * math.ceil(ratio) + 3, 2)
    return float(np.min(np.abs(ratio / odd - 1)))


def assert_admissible(ch, forcing=None, *, beta=BETA, bound=RATIO_BOUND, tol=RESONANCE_TOL,
                      screened=True):
    """Bounds, light damping, (``tol``) a margin from odd integers and (``screened``) the
    locking-width screen: the paper's points pass the screen with the 2 % margin of the
    designer without it."""
    w, _ = modal_data(ch.masses, ch.stiffnesses)
    for name, values in (("mass", ch.masses), ("stiffness", ch.stiffnesses)):
        ratios = values / values[0]
        assert np.all(ratios >= 1 / bound) and np.all(ratios <= bound), (name, ratios)
    for i in range(w.size):
        for j in range(i + 1, w.size):
            assert distance_to_odd(w[j] / w[i]) >= tol, (i + 1, j + 1, w[j] / w[i])
    assert np.all(beta * w / 2 <= 0.1), beta * w / 2
    if not screened:
        return
    verdict = locking_screen(ch, saf.SignForcing(EPS) if forcing is None else forcing)
    assert verdict.clear, verdict.summary()


def designed(fn, *args, **kwargs):
    """Call a design function with every warning promoted to an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return fn(*args, **kwargs)


def screened_design(fn, targets, **kwargs):
    """A default design (``screen="prefer"``) checked against the screen's contract: either the
    chain is admissible (bounds, light damping, no pair inside its locking width; no margin
    is promised) or the design warned that no clear chain exists and returned the chain of
    the designer without the screen."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ch = fn(targets, **kwargs)
    locked = [w for w in caught if issubclass(w.category, saf.AveragingValidityWarning)
              and "clear of locking" in str(w.message)]
    assert len(locked) == len(caught), [str(w.message) for w in caught]
    forcing = (saf.HeavisideForcing(kwargs["eps"], 0.03) if "eps" in kwargs
               else saf.SignForcing(EPS))
    if locked:
        old = fn(targets, screen="off", **kwargs)
        np.testing.assert_array_equal(ch.masses, old.masses)
        assert not locking_screen(ch, forcing).clear
    else:
        assert_admissible(ch, forcing, tol=0.0)
    return ch


@functools.cache
def q_design(q):
    return designed(saf.design_for_q, list(q), beta=BETA)


@functools.cache
def fig8_design(q2, q4):
    return designed(saf.design_for_q_tilde, [None, q2, None, q4], eps=EPS, beta=BETA)


def log_skew(ch):
    return float(np.linalg.norm(np.log(np.concatenate([ch.masses[1:] / ch.masses[0],
                                                       ch.stiffnesses[1:] / ch.stiffnesses[0]]))))


# -- the paper's parameter points ---------------------------------------------------------
@pytest.mark.parametrize("q", [(q,) for q in FIG2_Q] + FIG6_9_Q)
def test_paper_q_points_are_reached(q):
    ch = q_design(q)
    assert ch.n == len(q) + 1
    np.testing.assert_allclose(q_of(ch), q, rtol=RTOL, atol=0)
    assert_admissible(ch)
    assert ch.beta == BETA and ch.masses[0] == 1.0 and ch.stiffnesses[0] == 1.0


@pytest.mark.parametrize("q2, q4", FIG8_Q_TILDE)
def test_paper_q_tilde_points_are_reached(q2, q4):
    ch = fig8_design(q2, q4)
    qt = q_tilde_of(ch, EPS)
    assert ch.n == 4
    np.testing.assert_allclose(qt[[1, 3]], [q2, q4], rtol=RTOL, atol=0)
    # Modes 1 and 3 must not self-excite (trivial solution stable in them, Table 3).
    assert qt[0] <= design_targets.DEFAULT_FREE_MAX and qt[2] <= design_targets.DEFAULT_FREE_MAX
    assert_admissible(ch, saf.HeavisideForcing(EPS, 0.03))


def test_constructors_delegate_to_the_design_functions():
    ch = saf.design_for_q([0.75], beta=BETA)
    np.testing.assert_array_equal(ch.masses, q_design((0.75,)).masses)
    ch = saf.design_for_q_tilde([None, 1.55, None, 1.55], eps=EPS, beta=BETA)
    np.testing.assert_array_equal(ch.stiffnesses, fig8_design(1.55, 1.55).stiffnesses)


# -- least skew: compare with a brute-force scan of the 2-DOF solution curve -------------------
@pytest.mark.parametrize("target", FIG2_Q)
def test_two_dof_design_is_the_least_skewed_admissible_chain(target):
    """For n = 2 (m1 = k1 = 1) the solutions form a curve in (log m2, log k2); scan it."""
    log_m = np.linspace(-np.log(RATIO_BOUND), np.log(RATIO_BOUND), 801)
    log_k = np.linspace(-np.log(RATIO_BOUND), np.log(RATIO_BOUND), 801)
    LM, LK = np.meshgrid(log_m, log_k, indexing="ij")
    m2, k2 = np.exp(LM), np.exp(LK)
    # Symmetric form M^-1/2 K M^-1/2 of the 2x2 pencil, batched.
    A = np.empty(LM.shape + (2, 2))
    A[..., 0, 0] = 1 + k2
    A[..., 0, 1] = A[..., 1, 0] = -k2 / np.sqrt(m2)
    A[..., 1, 1] = k2 / m2
    lam, psi = np.linalg.eigh(A)
    tip2 = psi[..., 1, :] ** 2 / m2[..., None]
    g = np.log(tip2[..., 1] * lam[..., 0] / (tip2[..., 0] * lam[..., 1]) / target)
    ratio = np.sqrt(lam[..., 1] / lam[..., 0])
    # Solution points by linear interpolation of sign changes along log k2.
    cross = np.sign(g[:, 1:]) != np.sign(g[:, :-1])
    i, j = np.nonzero(cross)
    t = g[i, j] / (g[i, j] - g[i, j + 1])
    pts_k = log_k[j] + t * (log_k[j + 1] - log_k[j])
    pts_m = log_m[i]
    pts_ratio = ratio[i, j] + t * (ratio[i, j + 1] - ratio[i, j])
    ok = np.array([distance_to_odd(r) >= RESONANCE_TOL + 1e-3 for r in pts_ratio])
    best = np.min(np.hypot(pts_m[ok], pts_k[ok]))
    # least skewed among chains meeting the *required* rule (2 % from odd integers);
    # the default design may trade skew for a wider margin
    skew = log_skew(designed(saf.design_for_q, [target], beta=BETA,
                             resonance_tol=RESONANCE_TOL, harmonics="odd"))
    # Grid resolution in log parameters is 0.017; the design must be at least as good.
    assert skew <= best + 1e-3
    assert skew >= best - 0.01        # and the scan finds nothing clearly better


# -- properties on random targets ----------------------------------------------------------
log_uniform = lambda lo, hi: st.floats(math.log(lo), math.log(hi)).map(math.exp)  # noqa: E731


@settings(max_examples=8, deadline=None)
@given(q=st.one_of(st.lists(log_uniform(0.05, 5.0), min_size=1, max_size=1),
                   st.lists(log_uniform(0.1, 3.0), min_size=2, max_size=2)))
def test_random_q_targets_are_matched(q):
    ch = designed(saf.design_for_q, q, beta=BETA, screen="off")   # no screen: 2 % margin
    np.testing.assert_allclose(q_of(ch), q, rtol=RTOL, atol=0)
    assert_admissible(ch, screened=False)
    ch = screened_design(saf.design_for_q, q, beta=BETA)
    np.testing.assert_allclose(q_of(ch), q, rtol=RTOL, atol=0)


@settings(max_examples=8, deadline=None)
@given(q_tilde=st.lists(st.floats(0.2, 1.9), min_size=1, max_size=4),
       scale=log_uniform(0.1, 10.0))
def test_random_q_tilde_targets_are_matched_and_mass_scale_is_free(q_tilde, scale):
    off = designed(saf.design_for_q_tilde, q_tilde, eps=EPS, beta=BETA, screen="off")
    np.testing.assert_allclose(q_tilde_of(off, EPS), q_tilde, rtol=RTOL, atol=0)
    assert_admissible(off, screened=False)
    ch = screened_design(saf.design_for_q_tilde, q_tilde, eps=EPS, beta=BETA)
    np.testing.assert_allclose(q_tilde_of(ch, EPS), q_tilde, rtol=RTOL, atol=0)
    # q~ is invariant under scaling all masses (not stiffnesses: q~ ~ 1/k).
    np.testing.assert_allclose(q_tilde_of(ch, EPS, masses=scale * ch.masses), q_tilde, rtol=1e-9)
    np.testing.assert_allclose(q_tilde_of(ch, EPS, stiffnesses=scale * ch.stiffnesses),
                               np.asarray(q_tilde) / scale, rtol=1e-9)


@pytest.mark.parametrize("q", [(0.75,), (1.067, 0.422)])
def test_scale_options_keep_the_shape_and_the_targets(q):
    base = q_design(q)
    scaled = designed(saf.design_for_q, q, beta=BETA, mass_scale=3.0, stiffness_scale=0.5)
    # same shape up to the optimiser's tolerance (light damping is a constraint here)
    np.testing.assert_allclose(scaled.masses, 3.0 * base.masses, rtol=1e-6)
    np.testing.assert_allclose(scaled.stiffnesses, 0.5 * base.stiffnesses, rtol=1e-6)
    np.testing.assert_allclose(q_of(scaled), q, rtol=RTOL)
    tuned = designed(saf.design_for_q, q, beta=BETA, omega1=2.5)
    w, _ = modal_data(tuned.masses, tuned.stiffnesses)
    assert w[0] == pytest.approx(2.5, rel=1e-12)
    np.testing.assert_allclose(q_of(tuned), q, rtol=RTOL)
    np.testing.assert_allclose(tuned.stiffnesses / tuned.stiffnesses[0],
                               base.stiffnesses / base.stiffnesses[0], rtol=1e-6)


def test_design_is_deterministic_and_the_caches_serve_what_a_fresh_process_computes():
    # A second process with the disk cache off computes the design from scratch; the chain
    # this process gets (from its memo or disk cache) must be bitwise the same, and its
    # q, re-derived here by an independent eigen-solve, must hit the targets.
    q = [1.14, 1.19]
    a = saf.design_for_q(q, beta=BETA)
    np.testing.assert_allclose(q_of(a), q, rtol=RTOL)
    script = ("import json, saf_core as saf; ch = saf.design_for_q(%r, beta=%r); "
              "print(json.dumps([ch.masses.tolist(), ch.stiffnesses.tolist()]))" % (q, BETA))
    env = {**os.environ, "SAF_CACHE_DIR": "off"}
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                         text=True, check=True, timeout=600).stdout
    masses, stiffnesses = json.loads(out.splitlines()[-1])
    assert a.masses.tolist() == masses and a.stiffnesses.tolist() == stiffnesses


def test_free_entries_respect_free_max():
    ch = designed(saf.design_for_q_tilde, [None, 1.55, None, 1.55], eps=EPS, beta=BETA,
                  free_max=0.5)
    qt = q_tilde_of(ch, EPS)
    np.testing.assert_allclose(qt[[1, 3]], 1.55, rtol=RTOL)
    assert qt[0] <= 0.5 and qt[2] <= 0.5


def test_heavy_damping_is_avoided_by_scaling_the_masses():
    """At beta = 0.2 and m1 = 1 no chain has both modes lightly damped; scaling the masses
    (which leaves q~ alone) is the default remedy, a fixed `mass_scale` is honoured."""
    ch = designed(saf.design_for_q_tilde, [1.5, 1.5], eps=EPS, beta=0.2)
    np.testing.assert_allclose(q_tilde_of(ch, EPS), [1.5, 1.5], rtol=RTOL)
    assert_admissible(ch, beta=0.2)
    assert ch.masses[0] > 1
    with pytest.raises(saf.DesignError, match=r"`q_tilde` = \[1\.5, 1\.5\] is not reachable"):
        saf.design_for_q_tilde([1.5, 1.5], eps=EPS, beta=0.2, mass_scale=1.0)


def test_tighter_ratio_bound_is_honoured():
    ch = designed(saf.design_for_q, [0.75], beta=BETA, ratio_bound=8.0)
    np.testing.assert_allclose(q_of(ch), [0.75], rtol=RTOL)
    assert_admissible(ch, bound=8.0)


def test_eigen_derivatives_match_finite_differences():
    rng = np.random.default_rng(3)
    p = rng.normal(scale=0.7, size=8)
    _, _, D = _modal_log_derivatives(p)

    def state(x):
        w, tip = modal_data(np.exp(x[:4]), np.exp(x[4:]))
        return np.concatenate([2 * np.log(w), np.log(tip)])

    h = 1e-6
    fd = np.column_stack([(state(p + h * e) - state(p - h * e)) / (2 * h) for e in np.eye(8)])
    np.testing.assert_allclose(D, fd, atol=1e-7)


@pytest.mark.parametrize("n", [2, 3, 5, 8])
def test_compiled_modal_data_match_scipy_eigh(n):
    rng = np.random.default_rng(n)
    for _ in range(5):
        p = rng.normal(scale=0.7, size=2 * n)
        lam, tip, _ = _modal_log_derivatives(p)
        w, ref_tip = modal_data(np.exp(p[:n]), np.exp(p[n:]))
        np.testing.assert_allclose(lam, w ** 2, rtol=1e-12)
        np.testing.assert_allclose(tip, ref_tip, rtol=1e-10)
    with pytest.raises(ValueError, match="zero or infinite"):
        _modal_log_derivatives(np.r_[800.0, np.zeros(2 * n - 1)])


def passes_margin(omegas, tol, harmonics):
    """Own reading of the rule: every ratio at least ``tol`` (relative) from its nearest
    resonant integer (odd ones only, or all)."""
    step = 2 if harmonics == "odd" else 1
    for i in range(len(omegas)):
        for j in range(i + 1, len(omegas)):
            r = omegas[j] / omegas[i]
            k = step * round((r - 1) / step) + 1
            if abs(r / k - 1) < tol * (1 - 1e-9):   # the witness may sit on a band's edge
                return False
    return True


@pytest.mark.parametrize("n, tol, harmonics", [(2, 0.2, "all"), (3, 0.2, "all"),
                                               (4, 0.15, "all"), (4, 0.2, "odd"),
                                               (5, 0.1, "all")])
def test_margin_witness_is_a_chain_that_keeps_the_margin(n, tol, harmonics):
    x = design_search._margin_witness(n, tol, harmonics)
    assert x is not None and np.all(np.isfinite(x)) and x[0] == 0
    assert np.all(np.diff(x) > 0) and passes_margin(np.exp(x), tol, harmonics)


@pytest.mark.parametrize("n, tol, harmonics", [(4, 0.2, "all"), (5, 0.15, "all"),
                                               (6, 0.2, "odd")])
def test_no_margin_witness_and_no_random_chain_keeps_the_margin(n, tol, harmonics):
    assert design_search._margin_witness(n, tol, harmonics) is None
    rng = np.random.default_rng(0)
    # adjacent ratios over [1, 2.6]: beyond that every ratio is already too close to an integer
    steps = rng.uniform(0.0, math.log(2.6), size=(20000, n - 1))
    omegas = np.exp(np.hstack([np.zeros((20000, 1)), np.cumsum(steps, axis=1)]))
    assert not any(passes_margin(w, tol, harmonics) for w in omegas)


def test_a_skipped_margin_is_one_the_full_search_also_fails(monkeypatch):
    """The 20 % margin from every integer admits no 4-mode chain: the design skips it,
    and the search it skips (forced here) finds nothing either."""
    targets = [None, 1.6, None, 1.6]
    options = dict(eps=EPS, beta=BETA, resonance_tol=0.2, harmonics="all")
    with pytest.raises(saf.DesignError, match="frequency ratio that far"):
        design_targets.design_for_q_tilde.__wrapped__(targets, **options)
    monkeypatch.setattr(design_search, "_margin_witness", lambda n, tol, harmonics: np.full(n, np.nan))
    with pytest.raises(saf.DesignError) as searched:
        design_targets.design_for_q_tilde.__wrapped__(targets, **options)
    assert "frequency ratio that far" not in str(searched.value)


# -- bad input and unreachable targets -------------------------------------------------------
@pytest.mark.parametrize("q, message", [
    ([], r"`q` must be a non-empty 1-D"),
    ([[0.5, 0.5]], r"`q` must be a non-empty 1-D"),
    ([0.5, -1.0], r"`q` must be positive and finite"),
    ([0.0], r"`q` must be positive and finite"),
    ([np.nan], r"`q` must be positive and finite"),
    ([np.inf], r"`q` must be positive and finite"),
    ([None], r"`q` must be positive and finite"),
    (["a"], r"`q` must be a sequence of numbers"),
])
def test_bad_q_is_rejected(q, message):
    with pytest.raises(ValueError, match=message):
        saf.design_for_q(q, beta=BETA)


@pytest.mark.parametrize("q_tilde, message", [
    ([], r"`q_tilde` must be a non-empty 1-D"),
    ([1.5, np.inf], r"`q_tilde` must be positive and finite"),
    ([1.5, -0.5], r"`q_tilde` must be positive and finite"),
    ([None, None], r"`q_tilde` must prescribe at least one value"),
])
def test_bad_q_tilde_is_rejected(q_tilde, message):
    with pytest.raises(ValueError, match=message):
        saf.design_for_q_tilde(q_tilde, eps=EPS, beta=BETA)


@pytest.mark.parametrize("kwargs, message", [
    (dict(beta=-1.0), r"`beta` must be positive"),
    (dict(beta=BETA, mass_scale=0.0), r"`mass_scale` must be positive"),
    (dict(beta=BETA, stiffness_scale=np.nan), r"`stiffness_scale` must be positive"),
    (dict(beta=BETA, omega1=-2.0), r"`omega1` must be positive"),
    (dict(beta=BETA, omega1=2.0, stiffness_scale=3.0), r"`omega1` and `stiffness_scale`"),
    (dict(beta=BETA, ratio_bound=1.0), r"`ratio_bound` must exceed 1"),
    (dict(beta=BETA, resonance_tol=0.5), r"`resonance_tol` must lie in"),
    (dict(beta=BETA, n_starts=0), r"`n_starts` must be a positive integer"),
    (dict(beta=BETA, seed=1.5), r"`seed` must be an integer"),
    (dict(beta=BETA, screen="yes"), r"`screen` must be one of \('prefer', 'require', 'off'\)"),
    (dict(beta=BETA, screen=False), r"`screen` must be one of"),
])
def test_bad_options_are_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        saf.design_for_q([0.75], **kwargs)


@pytest.mark.parametrize("kwargs, message", [
    (dict(eps=0.0, beta=BETA), r"`eps` must be positive"),
    (dict(eps=EPS, beta=np.inf), r"`beta` must be positive"),
    (dict(eps=EPS, beta=BETA, free_max=-1), r"`free_max` must be positive"),
    (dict(eps=EPS, beta=BETA, x0=np.nan), r"`x0` must be finite"),
    (dict(eps=EPS, beta=BETA, x0="0.03"), r"`x0` must be a number"),
    (dict(eps=EPS, beta=BETA, screen=1), r"`screen` must be one of"),
])
def test_bad_q_tilde_options_are_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        saf.design_for_q_tilde([1.5], **kwargs)


def test_unreachable_q_raises_design_error():
    # q grows without bound only as the chain becomes arbitrarily skewed.
    with pytest.raises(saf.DesignError, match=r"`q` = \[10000\] is not reachable") as info:
        saf.design_for_q([1e4], beta=BETA)
    assert isinstance(info.value, ValueError)
    with pytest.raises(saf.DesignError, match=r"`q` = \[3\.4\] is not reachable.*\[0\.5, 2\]"):
        saf.design_for_q([3.4], beta=BETA, ratio_bound=2.0)


def integer_margin(chain, step):
    """Smallest relative distance of any omega_j/omega_i from a resonant integer."""
    w, _ = modal_data(chain.masses, chain.stiffnesses)
    margin = np.inf
    for i in range(w.size):
        for j in range(i + 1, w.size):
            r = w[j] / w[i]
            ks = np.arange(1, int(r) + 3, step)
            margin = min(margin, np.min(np.abs(r / ks - 1)))
    return margin


@pytest.mark.parametrize("q", [(0.1, 0.1), (1.067, 0.422), (1.711, 3), (2.678, 0.744)])
def test_default_design_keeps_a_wider_berth_from_integer_ratios(q):
    tight = saf.design_for_q(q, beta=BETA, resonance_tol=0.02)
    default = saf.design_for_q(q, beta=BETA)
    assert integer_margin(default, 2) >= max(0.05, integer_margin(tight, 2) - 1e-6)
    assert integer_margin(default, 1) >= 0.02  # no even-integer ratio either
    assert np.allclose(default.q, q, rtol=1e-10)


@pytest.mark.parametrize("free", [(1.66, 1.23), (1.55, 1.55), (1.23, 1.77)])
def test_heaviside_designs_avoid_even_harmonics_too(free):
    ch = saf.design_for_q_tilde([None, free[0], None, free[1]], eps=0.05, beta=BETA)
    assert integer_margin(ch, 1) >= 0.02
    assert ch.frequency_ratio_resonances(0.02, harmonics="all") == []


def test_repeated_designs_are_cached_but_never_shared():
    first = saf.design_for_q([0.6, 0.3], beta=BETA)
    with pytest.raises(ValueError, match="read-only"):
        first.masses[:] = 99.0  # a frozen chain keeps its modal data valid
    second = saf.design_for_q((0.6, 0.3), beta=BETA)
    assert second is not first and not np.shares_memory(first.masses, second.masses)
    assert np.allclose(q_of(second), [0.6, 0.3], rtol=1e-10)


# -- the locking-width screen ---------------------------------------------------------------
# Chapter 7's first 4-DOF chain: before the screen the designer returned a chain with
# omega_4/omega_3 = 1.05 (5 % from 1, the widest margin that admitted a chain), where
# modes 3 and 4 lock and mode 3's cycle is unstable although eq. 7 calls it stable.
LOCKED_Q = (0.694, 1.328, 1.708)


@functools.cache
def unscreened(q, **options):
    return designed(saf.design_for_q, list(q), beta=BETA, screen="off", **options)


def test_a_chain_inside_its_locking_width_is_refused():
    old = unscreened(LOCKED_Q)
    w, _ = modal_data(old.masses, old.stiffnesses)
    assert abs(w[3] / w[2] - 1.05) < 1e-4
    verdict = locking_screen(old, saf.SignForcing(EPS))
    assert not verdict.clear and [r.modes for r in verdict.inside] == [(3, 4)]
    assert verdict.inside[0].independent == "SS" and verdict.inside[0].resonant == "US"
    new = q_design(LOCKED_Q)
    np.testing.assert_allclose(q_of(new), LOCKED_Q, rtol=RTOL)
    assert locking_screen(new, saf.SignForcing(EPS)).clear
    assert not np.array_equal(new.masses, old.masses)


def test_a_design_whose_every_candidate_is_locked_says_so():
    # one start, 5 % from every integer: the only candidate is the locked chain above
    with pytest.raises(saf.DesignError, match=r"no mode pair inside its locking width under "
                       r"sign forcing.*inside a locking width \(modes 3-4 at 1:1"):
        saf.design_for_q(list(LOCKED_Q), beta=BETA, resonance_tol=0.05, harmonics="all",
                         n_starts=1, screen="require")
    assert unscreened(LOCKED_Q, resonance_tol=0.05, harmonics="all", n_starts=1).n == 4


def test_a_near_integer_chain_outside_its_width_is_kept_when_the_margin_is_relaxed():
    # Without a margin the least skewed chain for Fig. 9's (0.1, 0.1) has omega_2/omega_1
    # within 1 % of 3, which the old hard rule (2 % from odd integers) refused.  The 3:1
    # pair's resonant flow at that detuning gives the paper's letters, so the screen
    # admits it; the default still prefers the chain with a wide margin.
    ch = designed(saf.design_for_q, [0.1, 0.1], beta=BETA, resonance_tol=0.0,
                  screen="prefer")
    w, _ = modal_data(ch.masses, ch.stiffnesses)
    assert abs(w[1] / w[0] / 3 - 1) < 0.01
    assert (1, 2, 3) in ch.frequency_ratio_resonances(0.02)
    verdict = locking_screen(ch, saf.SignForcing(EPS))
    assert verdict.clear
    (row,) = [r for r in verdict.examined if r.modes == (1, 2)]
    assert row.ratio == (3, 1) and row.detuning_in_decay_rates < 1 and row.prediction_holds
    np.testing.assert_allclose(q_of(ch), [0.1, 0.1], rtol=RTOL)
    preferred = q_design((0.1, 0.1))
    w, _ = modal_data(preferred.masses, preferred.stiffnesses)
    assert distance_to_odd(w[1] / w[0]) >= 0.05


@pytest.mark.parametrize("q", [(q,) for q in FIG2_Q] + FIG6_9_Q)
def test_the_screen_leaves_the_paper_points_as_they_were(q):
    """Every paper point passes the screen with the chain designed without it."""
    np.testing.assert_array_equal(q_design(q).masses, unscreened(q).masses)
    np.testing.assert_array_equal(q_design(q).stiffnesses, unscreened(q).stiffnesses)


@pytest.mark.parametrize("q2, q4", FIG8_Q_TILDE)
def test_the_screen_leaves_the_paper_q_tilde_points_as_they_were(q2, q4):
    old = designed(saf.design_for_q_tilde, [None, q2, None, q4], eps=EPS, beta=BETA,
                   screen="off")
    new = designed(saf.design_for_q_tilde, [None, q2, None, q4], eps=EPS, beta=BETA,
                   screen="prefer")
    np.testing.assert_array_equal(new.masses, old.masses)
    np.testing.assert_array_equal(new.stiffnesses, old.stiffnesses)


def test_the_sign_screen_does_not_depend_on_eps_and_the_heaviside_one_on_the_size_of_x0():
    ch = saf.two_dof_chain(1.05, 1.95, beta=BETA)
    verdicts = [locking_screen(ch, saf.SignForcing(eps)) for eps in (0.02, 1.0)]
    assert [v.clear for v in verdicts] == [False, False]
    assert verdicts[0].summary() == verdicts[1].summary()
    ch = fig8_design(1.55, 1.55)
    summaries = {locking_screen(ch, saf.HeavisideForcing(EPS, x0)).summary() for x0 in (0.03, 1.0)}
    assert len(summaries) == 1


def test_a_target_no_clear_chain_reaches_is_designed_with_a_warning_unless_required():
    # chapter 4's (2.05, 1.2), just past the line q1 = 2 of Table 2: every candidate has
    # omega_3/omega_2 within a few decay rates of 1, where mode 3 locks to mode 2
    q = [2.05, 1.2]
    with pytest.raises(saf.DesignError, match=r"inside a locking width \(modes 2-3 at 1:1"):
        saf.design_for_q(q, beta=BETA, screen="require")
    with pytest.warns(saf.AveragingValidityWarning, match=r"no candidate chain is clear of "
                      r"locking.*modes 2-3 at 1:1.*letters SS -> SU"):
        ch = saf.design_for_q(q, beta=BETA, screen="prefer")
    old = unscreened(tuple(q))
    np.testing.assert_array_equal(ch.masses, old.masses)
    np.testing.assert_array_equal(ch.stiffnesses, old.stiffnesses)
    # the warning is part of the (cached) result: a second call issues it again
    with pytest.warns(saf.AveragingValidityWarning, match="clear of locking"):
        saf.design_for_q(q, beta=BETA, screen="prefer")


@pytest.mark.parametrize("fn, targets, kwargs", [
    (saf.design_for_q, LOCKED_Q, dict(beta=BETA)),         # the screen moves off 1.05
    (saf.design_for_q, (2.05, 1.2), dict(beta=BETA)),      # no clear chain: a warning
    (saf.design_for_q, (1.14, 1.19), dict(beta=BETA)),     # clear: the unscreened chain
    (saf.design_for_q_tilde, (None, 1.66, None, 1.23), dict(eps=EPS, beta=BETA)),
])
def test_the_default_is_the_screened_designer(fn, targets, kwargs):
    """A design that names no ``screen`` is the ``"prefer"`` design, bitwise and with the
    same warnings; where the screen moves the chain it is not the one of ``"off"``."""
    results = []
    for options in ({}, {"screen": "prefer"}):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ch = fn(list(targets), **options, **kwargs)
        results.append((ch, [str(w.message) for w in caught]))
    (default, said), (prefer, said_prefer) = results
    for name in ("masses", "stiffnesses"):
        np.testing.assert_array_equal(getattr(default, name), getattr(prefer, name))
    assert default.beta == prefer.beta and said == said_prefer
    assert bool(said) == (targets == (2.05, 1.2))
    off = designed(fn, list(targets), screen="off", **kwargs)
    assert np.array_equal(default.masses, off.masses) == (targets != LOCKED_Q)
