"""Exact periodic orbits (saf_core.orbits): checked against the exact simulator, finite
differences of its Poincare map, the averaged predictions as beta -> 0 (Tables 1, 3)."""
import numpy as np
import pytest
from scipy import integrate, optimize

import saf_core as saf
from saf_core.simulation.switched import switched_system
from saf_core.averaging.axial import heaviside_delta_hat
from saf_core.orbits import floquet, shooting
from saf_core.orbits.flow import Flow
from saf_core.orbits.floquet import poincare_jacobian

SIGN = saf.SignForcing(0.02)
#: q = 1.0081, omega2/omega1 = 4.19 (the Chain docstring's chain)
TWO = saf.Chain([1, 0.05], [1, 0.79], beta=0.02)
#: q = 1.105, omega2/omega1 = 3.22: mode 2 may destabilise mode 1 under Heaviside forcing
COUPLED = dict(masses=[1, 0.07], stiffnesses=[1, 0.625])
HEAVI = saf.HeavisideForcing(0.03, 0.03)       # q~ = 1.69, 1.71 on TWO
#: x0 < 0: the force acts only for x_n > 0.03; q~ = 2.82, 2.84 on TWO (unstable cycles)
HEAVI_NEG = saf.HeavisideForcing(0.05, -0.03)
#: omega2/omega1 = 5.01, q = 3.67, beta = 0.0005: the fifth harmonic of the mode-1 relay
#: cycle drives mode 2 so hard that the tip velocity changes sign six times per period
SIX_SWITCH = saf.Chain([1.0, 0.01], [1.0, 0.24585104836497518], beta=0.0005)


@pytest.fixture(scope="module")
def three():
    return saf.design_for_q([1.067, 0.422], beta=0.02, screen="off")


def _state(orbit):
    return np.concatenate([orbit.x0, orbit.v0])


def _return_error(orbit, periods=10):
    T = periods * orbit.period
    res = saf.simulate(orbit.chain, orbit.forcing, orbit.x0, orbit.v0, (0.0, T), t_eval=[T])
    z = np.concatenate([res.x[:, 0], res.v[:, 0]])
    return np.linalg.norm(z - _state(orbit)) / np.linalg.norm(_state(orbit)), res.n_switches


def test_sign_orbits_return_after_ten_periods(three):
    for mode in (1, 2):
        orbit = saf.periodic_orbit(three, SIGN, mode)
        err, switches = _return_error(orbit)
        assert err < 1e-8
        assert switches in (10 * orbit.n_switches - 1, 10 * orbit.n_switches)  # end on a switch
    ch = saf.Chain([1, 0.0575335834], [1, 0.2], beta=0.02)     # q = 2.2: mode 1 unstable
    orbit = saf.periodic_orbit(ch, SIGN, 1)
    assert not orbit.stable and _return_error(orbit)[0] < 1e-8


@pytest.mark.parametrize("forcing", [HEAVI, HEAVI_NEG], ids=["x0>0", "x0<0"])
def test_heaviside_orbits_return_after_ten_periods(forcing):
    for mode in (1, 2):
        orbit = saf.periodic_orbit(TWO, forcing, mode)
        assert orbit.method == "shooting" and orbit.n_switches == 2
        err, switches = _return_error(orbit)
        assert err < 1e-8 and switches in (19, 20)
        # on the surface x_n = -x0, entering the region where the force acts
        assert orbit.x0[-1] == -forcing.x0 and orbit.v0[-1] > 0
        # eqs. 13-14: stable for x0 > 0 (1 < q~ < 2, q~_j < 2), unstable for x0 < 0
        assert orbit.stable == (forcing.x0 > 0)


def test_heaviside_x0_negative_strong_forcing_is_continued_in_eps():
    """At q~_1 = 6.8 the averaged start is too rough for Newton's method; the cycle is
    continued in eps from q~_1 = 2.5 instead.  It is the cycle the public branch
    (continue_orbit from eps = 0.08) reaches, and the simulator returns to it."""
    forcing = saf.HeavisideForcing(0.12, -0.03)
    orbit = saf.periodic_orbit(TWO, forcing, 1)
    branch = saf.continue_orbit(TWO, saf.HeavisideForcing(0.08, -0.03), 1,
                                parameter="eps", to=0.12, n_points=10)
    end = branch.orbits[-1]
    assert branch.values[-1] == 0.12 and end.n_switches == orbit.n_switches == 2
    assert abs(end.period - orbit.period) < 1e-12 * orbit.period
    assert np.max(np.abs(end.multipliers - orbit.multipliers)) < 1e-9 * orbit.max_multiplier
    assert not orbit.stable and _return_error(orbit)[0] < 1e-8


def test_heaviside_x0_negative_without_cycle_says_why():
    """For x0 < 0 a cycle needs q~ > 2 (eq. 18); at q~ = 1.69 the rest position attracts."""
    forcing = saf.HeavisideForcing(0.03, -0.03)
    with pytest.raises(saf.NoOrbitError, match=r"needs q~ > 2 for x0 < 0.*`start` cannot help"):
        saf.periodic_orbit(TWO, forcing, 1)
    assert saf.exact_stability_code(TWO, forcing) == "NN"
    res = saf.simulate(TWO, forcing, [0.2, 0.3], [0.0, 0.0], (0.0, 2000.0), t_eval=[2000.0])
    assert np.max(np.abs(res.x)) < 1e-3


def _poincare(orbit, z):
    n = orbit.chain.n
    res = saf.simulate(orbit.chain, orbit.forcing, z[:n], z[n:], (0.0, 1.5 * orbit.period))
    x, v = res.state_at([res.t_switch[orbit.n_switches - 1]])
    return np.concatenate([x[:, 0], v[:, 0]])


@pytest.mark.parametrize("forcing", [SIGN, HEAVI, HEAVI_NEG],
                         ids=["sign", "heaviside", "heaviside x0<0"])
def test_multipliers_match_finite_differences_of_the_simulator(forcing):
    """The saltation-matrix monodromy against central differences of the simulator's
    return map to the switching surface (an independent computation: event location
    by the compiled kernel, no saltation matrices)."""
    for mode in (1, 2):
        orbit = saf.periodic_orbit(TWO, forcing, mode)
        flow = Flow.of(TWO, forcing)
        z0 = _state(orbit)
        keep = np.delete(np.arange(z0.size), flow.surface_index)
        h = 1e-6 * np.max(np.abs(z0))
        J = np.empty((keep.size, keep.size))
        for col, i in enumerate(keep):
            e = np.zeros_like(z0)
            e[i] = h
            J[:, col] = (_poincare(orbit, z0 + e) - _poincare(orbit, z0 - e))[keep] / (2 * h)
        exact = poincare_jacobian(flow, orbit.monodromy, z0, 1)
        assert np.max(np.abs(J - exact)) < 1e-6 * np.max(np.abs(exact))
        fd = np.linalg.eigvals(J)
        assert np.max(np.abs(np.sort_complex(fd) - np.sort_complex(orbit.multipliers))) < 1e-6
        assert abs(orbit.trivial_multiplier - 1) < 1e-9


def test_closed_form_agrees_with_shooting(three):
    orbit = saf.periodic_orbit(three, SIGN, 1)
    assert orbit.method == "closed form"
    flow = Flow.of(three, SIGN)
    z = orbit._states * (1 + 1e-3)
    Z, tau, _ = shooting.solve(flow, list(z), list(orbit._taus * (1 - 1e-3)), [1, 0])
    assert np.allclose(tau, orbit._taus, rtol=1e-12)
    assert np.allclose(Z[0], _state(orbit), rtol=0, atol=1e-12 * np.abs(Z).max())
    assert np.allclose(Z[1], -Z[0], atol=1e-12 * np.abs(Z).max())   # the symmetry


def test_shooting_with_more_switches_and_monodromy_composition():
    """The N-switch machinery on a known answer: the mode-1 cycle traversed twice is a
    4-switch solution of the shooting equations (found from a perturbed start) whose
    monodromy is the square of the 2-switch one."""
    orbit = saf.periodic_orbit(TWO, SIGN, 1)
    flow = Flow.of(TWO, SIGN)
    Z2, tau2 = orbit._states, orbit._taus
    start = [z * (1 + 1e-4 * k) for k, z in enumerate(list(Z2) * 2)]
    Z, tau, _ = shooting.solve(flow, start, list(tau2 * 1.001) * 2, [1, 0, 1, 0])
    assert np.allclose(tau, list(tau2) * 2, rtol=1e-12)
    M4 = floquet.monodromy(flow, list(Z), list(tau), [1, 0, 1, 0])
    assert np.allclose(M4, orbit.monodromy @ orbit.monodromy, atol=1e-10)


def _relay_switches_by_solve_ivp(chain, eps, z0, n_switches):
    """Integrate ``M x'' + beta K x' + K x = eps sign(v_n) e_n`` (built from the chain's
    M and K, not from the orbit code's flows) with scipy's DOP853 from ``z0`` on
    ``v_n = 0`` into ``v_n > 0``, one segment per relay sign, each ended by the located
    zero of ``v_n``; returns the switch times and states."""
    n = chain.n
    Minv = np.linalg.inv(chain.M)
    K = chain.K
    scale = np.max(np.abs(z0))

    def rhs(t, z, u):
        x, v = z[:n], z[n:]
        force = np.zeros(n)
        force[-1] = u
        return np.concatenate([v, Minv @ (force - chain.beta * K @ v - K @ x)])

    t, z, u = 0.0, np.array(z0, float), eps
    times, states = [], []
    for _ in range(n_switches):
        def tip_velocity(t, z, u):
            return z[-1]
        tip_velocity.terminal = True
        tip_velocity.direction = -1.0 if u > 0 else 1.0    # leaving the region of u
        sol = integrate.solve_ivp(rhs, (t, t + 100.0), z, method="DOP853", args=(u,),
                                  events=tip_velocity, rtol=1e-12, atol=1e-15 * scale)
        assert sol.status == 1, "no switch located"
        t, z = sol.t_events[0][0], sol.y_events[0][0].copy()
        z[-1] = 0.0
        times.append(t)
        states.append(z)
        u = -u
    return np.array(times), np.array(states)


def test_six_switch_relay_cycle_against_solve_ivp():
    """A relay cycle with more than two switches per period, found by periodic_orbit
    (the two-switch candidate's extra crossings refined by shooting), checked by a tight
    solve_ivp with located switches: same switch times, and back at the start after one
    period to 1e-8.  (None of the 900 designed chains of the committed sign map, nor
    150 random 3- and 4-DOF chains at beta = 0.02, has such a cycle: they need an odd
    harmonic of the cycle close to another mode with a large tip share.)"""
    orbit = saf.periodic_orbit(SIX_SWITCH, SIGN, 1)
    assert orbit.n_switches == 6 > 2 and orbit.method == "shooting"
    assert not orbit.grazing and orbit.grazing_margin > 0.05
    z0 = _state(orbit)
    times, states = _relay_switches_by_solve_ivp(SIX_SWITCH, SIGN.eps, z0, orbit.n_switches)
    assert abs(times[-1] - orbit.period) < 1e-8 * orbit.period
    assert np.max(np.abs(times[:-1] - orbit.switch_times[1:])) < 1e-8 * orbit.period
    assert np.linalg.norm(states[-1] - z0) < 1e-8 * np.linalg.norm(z0)
    # and the code's own switch states, one by one
    assert np.max(np.abs(states[:-1] - orbit._states[1:])) < 1e-8 * np.max(np.abs(z0))


@pytest.mark.xfail(strict=True, raises=saf.NoOrbitError,
                   reason="known miss: the six-switch cycle's durations are far from the "
                   "two-switch candidate's crossings, and shooting from them does not "
                   "converge at beta = 0.0007 (it does at 0.0005)")
def test_six_switch_cycle_found_from_scratch_where_the_branch_reaches_it():
    """Continued in beta from 0.0005, the six-switch cycle lives on to 0.0008 with a
    grazing margin near 0.1; periodic_orbit from scratch should find it at 0.0007."""
    branch = saf.continue_orbit(SIX_SWITCH, SIGN, 1, parameter="beta", to=0.0007, n_points=4)
    assert branch.values[-1] == 0.0007 and branch.orbits[-1].n_switches == 6
    at = saf.Chain(SIX_SWITCH.masses, SIX_SWITCH.stiffnesses, beta=0.0007)
    assert saf.periodic_orbit(at, SIGN, 1).n_switches == 6


def test_relay_homogeneity():
    """x -> eps x removes eps: periods and multipliers do not depend on it."""
    a = saf.periodic_orbit(TWO, saf.SignForcing(0.02), 1)
    b = saf.periodic_orbit(TWO, saf.SignForcing(0.7), 1)
    assert b.period == pytest.approx(a.period, rel=1e-12)
    assert np.allclose(b.multipliers, a.multipliers, atol=1e-10)
    assert np.allclose(_state(b), _state(a) * 35, rtol=1e-10, atol=1e-13)


def test_heaviside_offset_sets_only_the_scale():
    """The Heaviside system is linear with the surface x_n = -x0: x -> x x0 removes x0
    (x0 > 0), so the period and multipliers do not depend on it and the start scales."""
    a = saf.periodic_orbit(TWO, saf.HeavisideForcing(0.03, 0.03), 1)
    b = saf.periodic_orbit(TWO, saf.HeavisideForcing(0.03, 0.3), 1)
    assert b.period == pytest.approx(a.period, rel=1e-11)
    assert np.allclose(b.multipliers, a.multipliers, atol=1e-9)
    assert np.allclose(_state(b), 10 * _state(a), rtol=1e-9, atol=1e-12)
    branch = saf.continue_orbit(TWO, saf.HeavisideForcing(0.03, 0.03), 1, parameter="x0",
                                to=0.3, n_points=4)
    assert np.allclose([o.period for o in branch.orbits], a.period, rtol=1e-11)


def test_relay_cannot_stick():
    """Attracting sliding on v_n = 0 needs both fields to point at the surface,
    g.f+ < 0 < g.f-; but g.f+ - g.f- = 2 eps/m_n > 0 at every state of the surface."""
    rng = np.random.default_rng(1)
    for ch in (TWO, saf.Chain([1, 2, 0.3], [1, 0.5, 2], beta=0.03)):
        sys = switched_system(ch, SIGN)
        z = rng.normal(size=(200, 2 * ch.n)) * 10
        z[:, -1] = 0.0
        up = (z @ sys.A[1].T + sys.b[1]) @ sys.gvec
        down = (z @ sys.A[0].T + sys.b[0]) @ sys.gvec
        assert np.allclose(up - down, 2 * SIGN.eps / ch.masses[-1], rtol=1e-12)
        assert not np.any((up < 0) & (down > 0))
        # started inside the repelling band (|free acceleration| < eps/m_n) a run leaves
        x = np.zeros(ch.n)
        res = saf.simulate(ch, SIGN, x, np.zeros(ch.n), (0.0, 0.1), t_eval=[0.05, 0.1])
        assert res.n_switches == 0 and np.all(res.v[-1] > 0)


def test_negative_eps_is_refused():
    with pytest.raises(ValueError, match="eps"):
        saf.SignForcing(-0.02)


def test_sign_thresholds_tend_to_table_1():
    """Mode 1 loses stability at q* -> 2 as beta -> 0 (a complex pair: a torus), and
    q* - 2 shrinks like beta**2.  Through the designer at beta = 0.02: q* = 2.0247 (the
    issue's prototype); the same curve read the other way for chains designed at
    q = 2.0015 and 2.0061: they lose stability as beta falls below 0.005 and 0.01."""
    design = {"screen": "off"}          # the default designer gives the same 2-DOF chains
    ch = saf.design_for_q([2.0], beta=0.02, **design)
    change = saf.exact_threshold(ch, SIGN, 1, parameter="q", tol=1e-6,
                                 bracket=(2.0, 2.05), design=design)
    assert change.kind == "complex pair" and change.stable_below
    assert round(change.value, 4) == 2.0247
    q_star, betas = [change.value], [0.02]
    for q in (2.0061, 2.0015):
        ch = saf.design_for_q([q], beta=0.02, **design)
        at = saf.exact_threshold(ch, SIGN, 1, parameter="beta", bracket=(0.002, 0.02))
        assert at.kind == "complex pair" and not at.stable_below   # stable at larger beta
        q_star.append(q)
        betas.append(at.value)
    # q rounded to 4 digits moves beta* by sqrt: 0.00996 and 0.00494
    assert betas[1] == pytest.approx(0.01, rel=0.02) and betas[2] == pytest.approx(0.005, rel=0.02)
    slope = np.polyfit(np.log(betas), np.log(np.array(q_star) - 2), 1)[0]
    assert abs(slope - 2) < 0.02
    # the lower threshold 0.5 of mode 2 (Table 1): q* = 0.500686 at beta = 0.02
    ch = saf.design_for_q([0.5007], beta=0.02, **design)
    low = saf.exact_threshold(ch, SIGN, 2, parameter="beta", bracket=(0.005, 0.03))
    assert low.value == pytest.approx(0.02, rel=0.02) and low.stable_below


def test_floquet_exponents_tend_to_slow_flow_eigenvalues():
    """log|mu|/T -> eigenvalues of SlowFlow's Jacobian at the axial point; the relative
    error falls like beta**2 (measured slopes 1.8-2.0 over beta = 0.0025..0.04)."""
    errors = []
    betas = [0.0025, 0.005, 0.01]
    for beta in betas:
        ch = saf.Chain(TWO.masses, TWO.stiffnesses, beta=beta)
        orbit = saf.periodic_orbit(ch, SIGN, 1)
        A = np.array([saf.axial_amplitudes(ch, SIGN)[0], 0.0])
        lam = np.linalg.eigvals(saf.SlowFlow(ch, SIGN).jacobian(A)).real
        mu = orbit.multipliers
        real = np.argmin(np.abs(mu.imag))
        pair = [i for i in range(mu.size) if i != real]
        assert abs(mu[pair[0]].imag) > 0.1                     # the passive mode: a pair
        exact = orbit.floquet_exponents
        along = min(lam, key=lambda v: abs(v - exact[real]))
        across = max(lam, key=lambda v: abs(v - exact[real]))
        errors.append([abs(exact[real] / along - 1), abs(exact[pair[0]] / across - 1)])
    errors = np.array(errors)
    assert np.all(errors[0] < 1e-3)
    slopes = np.polyfit(np.log(betas), np.log(errors), 1)[0]
    assert np.all((slopes > 1.6) & (slopes < 2.3))


def test_heaviside_thresholds_tend_to_table_3():
    """The Heaviside mode-1 cycle loses stability to mode 2 where eq. 13 (generalised,
    q~_2 arccos(-delta^_1)/pi = 1) says, as beta -> 0 with q~ fixed; relative error of
    the threshold in eps measured 7.1e-4, 2.8e-3, 1.1e-2 at beta = 0.005, 0.01, 0.02."""
    x0 = 0.03
    errors = []
    betas = [0.005, 0.01, 0.02]
    for beta in betas:
        ch = saf.Chain(beta=beta, **COUPLED)
        c = ch.q_tilde(1.0)
        eq13 = optimize.brentq(lambda e: c[1] * e * np.arccos(-heaviside_delta_hat(c[0] * e, x0))
                               / np.pi - 1, 1.4 / c[0], 1.8 / c[0])
        change = saf.exact_threshold(ch, saf.HeavisideForcing(0.9 * eq13, x0), 1,
                                     parameter="eps", bracket=(0.9 * eq13, 1.1 * eq13),
                                     tol=1e-10)
        assert change.kind == "complex pair" and change.stable_below
        errors.append(abs(change.value / eq13 - 1))
    assert errors[0] < 1.5e-3
    slope = np.polyfit(np.log(betas), np.log(errors), 1)[0]
    assert 1.8 < slope < 2.2


def test_exact_stability_code(three):
    assert saf.exact_stability_code(TWO, SIGN) == "SS"
    # Table 1 says SSU; mode 3 (omega3/omega2 = 1.10) has no symmetric two-switch cycle
    # at beta = 0.02: v_n(z0(h)) stays below zero near h = pi/omega3
    assert saf.exact_stability_code(three, SIGN) == "SSN"
    with pytest.raises(saf.NoOrbitError, match="no root"):
        saf.periodic_orbit(three, SIGN, 3)
    small = saf.Chain(three.masses, three.stiffnesses, beta=0.002)
    assert saf.exact_stability_code(small, SIGN) == "SSU"


def test_bad_input():
    with pytest.raises(TypeError, match="chain"):
        saf.periodic_orbit("chain", SIGN)
    with pytest.raises(TypeError, match="forcing"):
        saf.periodic_orbit(TWO, 0.02)
    with pytest.raises(ValueError, match="mode"):
        saf.periodic_orbit(TWO, SIGN, mode=3)
    with pytest.raises(TypeError, match="mode"):
        saf.periodic_orbit(TWO, SIGN, mode=1.0)
    with pytest.raises(ValueError, match="x0 = 0"):
        saf.periodic_orbit(TWO, saf.HeavisideForcing(0.03, 0.0))
    with pytest.raises(ValueError, match="start"):
        saf.periodic_orbit(TWO, HEAVI, start=[0.0, 1.0])
    with pytest.raises(ValueError, match="start"):
        saf.periodic_orbit(TWO, SIGN, start=np.zeros(4))
    with pytest.raises(saf.NoOrbitError, match="q~_1"):
        saf.periodic_orbit(TWO, saf.HeavisideForcing(0.01, 0.03), 1)
    with pytest.raises(ValueError, match="parameter"):
        saf.exact_threshold(TWO, SIGN, 1, parameter="gamma", bracket=(0.01, 0.02))
    with pytest.raises(ValueError, match="parameter.*design_for_q"):
        saf.exact_threshold(TWO, SIGN, 1, parameter="q", bracket=(1.9, 2.1))
    with pytest.raises(ValueError, match="bracket.*stable at both"):
        saf.exact_threshold(TWO, SIGN, 1, parameter="beta", bracket=(0.01, 0.02))
    with pytest.raises(ValueError, match="exactly one"):
        saf.exact_threshold(TWO, SIGN, 1, parameter="beta")
    with pytest.raises(ValueError, match="to"):
        saf.continue_orbit(TWO, SIGN, 1, parameter="beta", to=0.02)
    with pytest.raises(ValueError, match="x0"):
        saf.continue_orbit(TWO, SIGN, 1, parameter="x0", to=0.02)
    orbit = saf.periodic_orbit(TWO, SIGN)
    with pytest.raises(TypeError, match="n"):
        orbit.trajectory(2.5)
