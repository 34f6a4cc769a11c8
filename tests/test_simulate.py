"""Exact simulator against an independent tight solve_ivp integration and energy balance."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import integrate

import saf_core as saf
from saf_core import modal_amplitudes, simulate

CHAINS = {
    2: saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02),
    3: saf.Chain(masses=[1, 0.6, 0.3], stiffnesses=[1, 0.8, 0.5], beta=0.02),
    4: saf.Chain(masses=[1, 0.8, 0.6, 0.4], stiffnesses=[1, 0.9, 0.7, 0.5], beta=0.02),
}
FORCINGS = {"sign": saf.SignForcing(0.02), "heaviside": saf.HeavisideForcing(0.05, 0.03)}


def reference(ch, forcing, x0, v0, t_span):
    """DOP853 at rtol 1e-12 / atol 1e-14, restarted at every switch, event direction set.

    Steps are capped at 1/200 of the shortest period: solve_ivp only looks for sign
    changes at step ends, so a longer step can hide a brief excursion across the
    switching surface (two switches 0.07 apart were missed that way)."""
    n = ch.n
    max_step = 2 * np.pi / ch.omega.max() / 200
    minv = 1 / ch.masses
    sign = isinstance(forcing, saf.SignForcing)

    def rhs(region):
        def f(t, X):
            x, v = X[:n], X[n:]
            if sign:
                tip = forcing.eps if region else -forcing.eps
            else:
                tip = forcing.eps * v[-1] if region else 0.0
            a = -(ch.K @ x + ch.C @ v)
            a[-1] += tip
            return np.concatenate([v, minv * a])
        return f

    def g(t, X):
        return X[2 * n - 1] if sign else X[n - 1] + forcing.x0

    X = np.concatenate([x0, v0]).astype(float)
    t, t1 = t_span
    region = 1 if g(t, X) > 0 else 0
    switches = []
    while True:
        def event(t, X):
            return g(t, X)
        event.terminal = True
        event.direction = -1 if region == 1 else 1
        sol = integrate.solve_ivp(rhs(region), (t, t1), X, method="DOP853", rtol=1e-12,
                                  atol=1e-14, events=event, max_step=max_step)
        if sol.status != 1:
            return sol.y[:, -1], np.array(switches)
        t, X = sol.t_events[0][0], sol.y_events[0][0]
        region = 1 - region
        switches.append(t)


def energy(ch, x, v):
    return 0.5 * np.einsum("i...,ij,j...->...", v, ch.M, v) + \
        0.5 * np.einsum("i...,ij,j...->...", x, ch.K, x)


@pytest.mark.parametrize("n", [2, 3, 4])
@pytest.mark.parametrize("kind", ["sign", "heaviside"])
def test_final_state_matches_tight_solve_ivp(n, kind):
    ch, forcing = CHAINS[n], FORCINGS[kind]
    rng = np.random.default_rng(n)
    x0, v0 = 0.2 * rng.standard_normal(n), 0.2 * rng.standard_normal(n)
    res = simulate(ch, forcing, x0, v0, (0.0, 100.0))
    X_ref, switches = reference(ch, forcing, x0, v0, (0.0, 100.0))
    X = np.concatenate([res.x_final, res.v_final])
    assert res.status == "finished" and res.success
    assert res.n_switches == switches.size > 10
    assert np.max(np.abs(X - X_ref)) <= 1e-8 * np.max(np.abs(X_ref))
    np.testing.assert_allclose(res.t_switch, switches, rtol=0, atol=1e-8)
    # the default output: start, every switch, end
    np.testing.assert_array_equal(res.t[1:-1], res.t_switch)
    assert res.t[0] == 0.0 and res.t[-1] == 100.0


@pytest.mark.parametrize("kind", ["sign", "heaviside"])
def test_energy_balance_by_quadrature(kind):
    """Work of the tip force minus damping dissipation equals the energy change."""
    ch, forcing = CHAINS[3], FORCINGS[kind]
    x0, v0 = np.array([0.1, -0.05, 0.2]), np.array([0.0, 0.1, -0.1])
    T = 60.0
    res = simulate(ch, forcing, x0, v0, (0.0, T))

    def power(t):
        x, v = res.state_at([t])
        x, v = x[:, 0], v[:, 0]
        f_tip = float(forcing.force(x[-1], v[-1]))
        return f_tip * v[-1] - v @ ch.C @ v

    edges = np.concatenate([[0.0], res.t_switch, [T]])
    net = sum(integrate.quad(power, a, b, epsabs=1e-14, epsrel=1e-12, limit=200)[0]
              for a, b in zip(edges[:-1], edges[1:]))
    dE = energy(ch, res.x_final, res.v_final) - energy(ch, x0, v0)
    assert abs(net - dE) <= 1e-9 * max(abs(net), abs(dE), 1e-3)


def test_switches_sit_on_the_surface_and_dense_output_is_continuous():
    ch, forcing = CHAINS[3], FORCINGS["sign"]
    res = simulate(ch, forcing, [0.1, 0.0, 0.0], [0.0, 0.0, 0.1], (0.0, 50.0))
    x, v = res.state_at(res.t_switch)
    scale = np.max(np.abs(res.v))
    assert np.max(np.abs(v[-1])) <= 1e-13 * scale
    # tip velocity changes sign across every switch
    dt = 1e-6
    before = res.state_at(res.t_switch - dt)[1][-1]
    after = res.state_at(res.t_switch + dt)[1][-1]
    assert np.all(before * after < 0)


def test_t_eval_agrees_with_switch_output():
    ch, forcing = CHAINS[2], FORCINGS["heaviside"]
    full = simulate(ch, forcing, [0.1, 0.05], [0.0, 0.2], (0.0, 30.0))
    res = simulate(ch, forcing, [0.1, 0.05], [0.0, 0.2], (0.0, 30.0), t_eval=full.t)
    np.testing.assert_allclose(res.x, full.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.v, full.v, rtol=0, atol=1e-12)
    frame = res.to_frame()
    assert list(frame.columns) == ["t", "x1", "x2", "v1", "v2"]
    np.testing.assert_array_equal(frame["v2"], res.v[1])


def test_start_on_heaviside_surface_at_rest_goes_to_the_side_of_the_acceleration():
    ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.02)
    forcing = saf.HeavisideForcing(eps=0.03, x0=0.03)
    # on the surface x = -x0 with v = 0: the spring pulls towards the origin (inside)
    res = simulate(ch, forcing, [-0.03], [0.0], (0.0, 20.0))
    X_ref, switches = reference(ch, forcing, np.array([-0.03 + 1e-13]), np.array([0.0]),
                                (0.0, 20.0))
    assert res.n_switches == switches.size
    np.testing.assert_allclose(np.concatenate([res.x_final, res.v_final]), X_ref, atol=1e-9)


def test_start_at_sign_origin_leaves_the_repelling_surface():
    """At rest at the origin both relay sides push away from v_n = 0; the run leaves."""
    ch, forcing = CHAINS[2], FORCINGS["sign"]
    res = simulate(ch, forcing, [0.0, 0.0], [0.0, 0.0], (0.0, 200.0))
    assert res.status == "finished" and res.n_switches > 10
    A = modal_amplitudes(res, ch)
    assert A[:, -1].max() > 3 * A[:, 1].max() > 0   # grows towards the limit cycle


def test_start_inside_sign_sliding_band_picks_the_free_acceleration_side():
    ch, forcing = CHAINS[2], FORCINGS["sign"]
    # x chosen so the forcing-free tip acceleration is small and negative (inside the band)
    x0 = np.array([0.0, 0.01 * forcing.eps / ch.stiffnesses[1]])
    free_acc = -(ch.K @ x0)[-1] / ch.masses[-1]
    assert -forcing.eps / ch.masses[-1] < free_acc < 0
    res = simulate(ch, forcing, x0, [0.0, 0.0], (0.0, 1.0), t_eval=[1e-3])
    assert res.v[-1, 0] < 0
    ref, _ = reference(ch, forcing, x0, np.array([0.0, -1e-14]), (0.0, 1.0))
    np.testing.assert_allclose(np.concatenate([res.x_final, res.v_final]), ref, atol=1e-9)


def test_heaviside_beyond_q_tilde_two_diverges_without_overflow():
    ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.02)
    forcing = saf.HeavisideForcing(eps=0.02 * 2.5, x0=0.03)   # q~ = 2.5
    assert ch.q_tilde(forcing.eps)[0] == pytest.approx(2.5)
    res = simulate(ch, forcing, [0.05], [0.0], (0.0, 1e6))
    assert res.status == "diverged" and not res.success
    assert 0 < res.t_final < 1e6
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.v))
    assert np.max(np.abs(res.x_final)) > 1e3 * 0.05
    assert "divergence bound" in res.message


def test_heaviside_below_one_decays_and_between_one_and_two_settles():
    """Fig. 10 / Table 4: x0 > 0 gives a limit cycle at A*, x0 < 0 decays (q~ = 1.67)."""
    ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.02)
    eps = 1.67 * 0.02
    grow = simulate(ch, saf.HeavisideForcing(eps, 0.03), [0.001], [0.0], (0.0, 3000.0),
                    t_eval=np.linspace(2900, 3000, 500))
    decay = simulate(ch, saf.HeavisideForcing(eps, -0.03), [0.05], [0.0], (0.0, 3000.0),
                     t_eval=[3000.0])
    A_grow = modal_amplitudes(grow, ch)[0]
    A_star = saf.axial_amplitudes(ch, saf.HeavisideForcing(eps, 0.03))[0]
    assert abs(A_grow.mean() / A_star - 1) < 0.05
    assert modal_amplitudes(decay, ch)[0, -1] < 1e-6


def test_max_switches_stops_early():
    ch, forcing = CHAINS[2], FORCINGS["sign"]
    res = simulate(ch, forcing, [0.1, 0.0], [0.0, 0.1], (0.0, 100.0), max_switches=5)
    assert res.status == "max_switches" and res.n_switches == 5 and not res.success
    assert res.t_final == res.t_switch[-1] < 100.0
    full = simulate(ch, forcing, [0.1, 0.0], [0.0, 0.1], (0.0, 100.0))
    np.testing.assert_allclose(res.t_switch, full.t_switch[:5], rtol=1e-14)


def test_many_switches_use_several_record_buffers():
    ch, forcing = CHAINS[2], FORCINGS["sign"]
    res = simulate(ch, forcing, [0.1, 0.0], [0.0, 0.1], (0.0, 6000.0))
    assert res.n_switches > 4096
    assert np.all(np.diff(res.t_switch) > 0) and res.t.size == res.n_switches + 2


def test_modal_amplitudes_of_a_free_mode():
    ch = CHAINS[3]
    y = np.array([0.0, 0.3, 0.0])
    x, v = ch.from_modal(y, np.zeros(3))
    np.testing.assert_allclose(modal_amplitudes((x, v), ch), [0, 0.3, 0], atol=1e-14)
    x, v = ch.from_modal(np.zeros(3), np.array([0.0, 0.0, 0.5 * ch.omega[2]]))
    np.testing.assert_allclose(modal_amplitudes((x, v), ch), [0, 0, 0.5], atol=1e-14)


@pytest.mark.parametrize("kwargs, match", [
    (dict(x0=[0.1]), "`x0`"),
    (dict(v0=[0.0, np.nan]), "`v0`"),
    (dict(t_span=(1.0, 0.0)), "`t_span`"),
    (dict(t_span=(0.0,)), "`t_span`"),
    (dict(t_eval=[5.0, 1.0]), "`t_eval`"),
    (dict(t_eval=[20.0]), "`t_eval`"),
    (dict(max_switches=0), "`max_switches`"),
    (dict(max_switches=2.5), "`max_switches`"),
    (dict(forcing="sign"), "`forcing`"),
    (dict(chain="chain"), "`chain`"),
    (dict(divergence_bound=-1.0), "`divergence_bound`"),
])
def test_bad_input(kwargs, match):
    args = dict(chain=CHAINS[2], forcing=FORCINGS["sign"], x0=[0.1, 0.0], v0=[0.0, 0.0],
                t_span=(0.0, 10.0))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        simulate(**args)


def test_state_at_outside_the_run_is_an_error():
    res = simulate(CHAINS[2], FORCINGS["sign"], [0.1, 0.0], [0.0, 0.0], (0.0, 10.0))
    with pytest.raises(ValueError, match="`t`"):
        res.state_at([11.0])


def test_decay_outside_the_heaviside_region_is_the_damped_oscillator():
    """x0 < 0 and a small start: the state never reaches x = -x0, so the whole run is
    the free damped oscillator (closed form written out here), however long."""
    beta, w = 0.02, 1.0
    ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=beta)
    forcing = saf.HeavisideForcing(eps=0.03, x0=-0.03)
    zeta = beta * w / 2
    wd = w * np.sqrt(1 - zeta**2)
    x0, v0 = 0.01, 0.0
    for T in (50.0, 1e7):
        res = simulate(ch, forcing, [x0], [v0], (0.0, T), t_eval=[T])
        x = np.exp(-zeta * w * T) * (x0 * np.cos(wd * T) + (v0 + zeta * w * x0) / wd *
                                     np.sin(wd * T))
        assert res.n_switches == 0
        assert abs(res.x[0, 0] - x) <= 1e-12 * abs(x0)


def test_grazing_contact_changes_nothing():
    """eps = beta*omega^2 makes the Heaviside region undamped: x = (v0/w) sin(wt) stays
    inside and, for v0 = w*x0, touches x = -x0 tangentially once per period."""
    ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.02)
    forcing = saf.HeavisideForcing(eps=0.02, x0=0.03)
    T = 2 * np.pi * 10 + 1.0
    for v0 in (0.03 * (1 - 1e-9), 0.03, 0.03 * (1 + 1e-9)):
        res = simulate(ch, forcing, [0.0], [v0], (0.0, T))
        assert res.n_switches % 2 == 0
        assert abs(res.x_final[0] - v0 * np.sin(T)) < 1e-12
        assert abs(res.v_final[0] - v0 * np.cos(T)) < 1e-12
    assert simulate(ch, forcing, [0.0], [0.03 * (1 - 1e-9)], (0.0, T)).n_switches == 0


@pytest.mark.parametrize("kind", ["sign", "heaviside"])
def test_restart_on_the_surface_continues_the_same_trajectory(kind):
    """Restarting exactly at a switch (a start on the switching surface) reproduces the
    rest of the run: the side chosen on the surface is the one the flow crosses to."""
    ch, forcing = CHAINS[3], FORCINGS[kind]
    x0, v0 = np.array([0.1, -0.05, 0.2]), np.array([0.0, 0.1, -0.1])
    full = simulate(ch, forcing, x0, v0, (0.0, 80.0))
    k = full.n_switches // 2
    ts = full.t_switch[k]
    xs, vs = full.state_at([ts])
    if kind == "sign":
        vs[-1] = 0.0
    else:
        xs[-1] = -forcing.x0
    rest = simulate(ch, forcing, xs[:, 0], vs[:, 0], (ts, 80.0))
    np.testing.assert_allclose(rest.t_switch, full.t_switch[k + 1:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rest.x_final, full.x_final, atol=1e-10)
    np.testing.assert_allclose(rest.v_final, full.v_final, atol=1e-10)


def test_strong_heaviside_forcing_with_real_eigenvalues():
    """eps large enough that the energy-supplying region has real (non-oscillatory)
    eigenvalues: the closed form without conjugate pairs, still equal to solve_ivp."""
    ch = saf.Chain(masses=[1.0, 0.5], stiffnesses=[1.0, 0.8], beta=0.02)
    forcing = saf.HeavisideForcing(eps=1.5, x0=0.03)
    x0, v0 = np.array([-0.2, -0.3]), np.array([0.0, 0.1])
    res = simulate(ch, forcing, x0, v0, (0.0, 3.0))
    X_ref, switches = reference(ch, forcing, x0, v0, (0.0, 3.0))
    assert res.n_switches == switches.size == 1
    X = np.concatenate([res.x_final, res.v_final])
    assert np.max(np.abs(X - X_ref)) <= 1e-8 * np.max(np.abs(X_ref))


@pytest.mark.parametrize("q_tilde, bound", [(2.0, 0.3), (2.5, None)])
def test_heaviside_from_q_tilde_two_grows_until_the_bound(q_tilde, bound):
    """q~ = 2 grows linearly (eq. 18: dA/dt -> 2 beta omega^2 x0/pi), q~ > 2 exponentially;
    both end as "diverged" at the bound, with a finite state."""
    ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.02)
    forcing = saf.HeavisideForcing(eps=0.02 * q_tilde, x0=0.03)
    res = simulate(ch, forcing, [0.05], [0.0], (0.0, 1e5), divergence_bound=bound)
    assert res.status == "diverged" and res.t_final < 1e5
    assert np.all(np.isfinite(res.x_final)) and np.all(np.isfinite(res.v_final))


@pytest.mark.filterwarnings("ignore::saf_core.AveragingValidityWarning")
@pytest.mark.parametrize("kind", ["sign", "heaviside"])
def test_overdamped_mode_uses_real_eigenvalues(kind):
    ch = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.6)
    assert ch.damping_ratios[1] > 1
    x0, v0 = np.array([0.1, 0.05]), np.array([0.0, 0.2])
    res = simulate(ch, FORCINGS[kind], x0, v0, (0.0, 30.0))
    X_ref, switches = reference(ch, FORCINGS[kind], x0, v0, (0.0, 30.0))
    assert res.n_switches == switches.size
    X = np.concatenate([res.x_final, res.v_final])
    assert np.max(np.abs(X - X_ref)) <= 1e-8 * np.max(np.abs(X_ref))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 3), kind=st.sampled_from(["sign", "heaviside"]),
       seed=st.integers(0, 10_000))
def test_random_chains_agree_with_solve_ivp(n, kind, seed):
    rng = np.random.default_rng(seed)
    try:
        ch = saf.Chain(masses=rng.uniform(0.2, 2.0, n), stiffnesses=rng.uniform(0.2, 2.0, n),
                       beta=0.02)
    except ValueError:       # (nearly) repeated frequencies: not a valid chain
        return
    x0, v0 = 0.1 * rng.standard_normal(n), 0.1 * rng.standard_normal(n)
    res = simulate(ch, FORCINGS[kind], x0, v0, (0.0, 40.0))
    X_ref, switches = reference(ch, FORCINGS[kind], x0, v0, (0.0, 40.0))
    assert res.n_switches == switches.size
    X = np.concatenate([res.x_final, res.v_final])
    assert np.max(np.abs(X - X_ref)) <= 1e-8 * np.max(np.abs(X_ref))


def test_t_eval_output_is_streamed_over_many_chunks_and_matches_dense_output():
    # > 4 record chunks of 4096 switches: the streamed t_eval states must equal the
    # dense output of the run that keeps every segment, including times on a switch.
    ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.05)
    forcing = saf.SignForcing(0.01)
    full = simulate(ch, forcing, [0.0], [0.01], (0.0, 60000.0))
    assert full.n_switches > 4 * 4096
    t = np.sort(np.r_[np.linspace(0.0, 60000.0, 777), full.t_switch[[100, 5000, 12000, 4096, 4097]]])
    streamed = simulate(ch, forcing, [0.0], [0.01], (0.0, 60000.0), t_eval=t,
                        record_switches=False)
    x, v = full.state_at(t)
    np.testing.assert_array_equal(streamed.x, x)
    np.testing.assert_array_equal(streamed.v, v)
    assert streamed.t_switch.size == 0 and streamed.n_switches == full.n_switches
    kept = simulate(ch, forcing, [0.0], [0.01], (0.0, 60000.0), t_eval=t)
    np.testing.assert_array_equal(kept.t_switch, full.t_switch)
    with pytest.raises(ValueError, match="`t`: dense output"):
        streamed.state_at([1.0])
