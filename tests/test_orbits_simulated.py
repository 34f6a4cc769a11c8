"""Exact stability statements confirmed by long runs of the exact simulator: both sides
of an exact threshold, and what happens beyond it (the torus question of issue #18)."""
import numpy as np

import saf_core as saf
from test_orbits import SIX_SWITCH  # tests/test_orbits.py

SIGN = saf.SignForcing(0.02)
#: design_for_q([2.0247], beta) (same chain for every beta): exact threshold beta* = 0.0200
AT_THRESHOLD = dict(masses=[1.0, 0.05685232], stiffnesses=[1.0, 0.28612391])
#: design_for_q([2.0297], beta=0.02): q* + 0.005 at beta = 0.02
BEYOND = dict(masses=[1.0, 0.056716384048753565], stiffnesses=[1.0, 0.2855300748814055])


def _section_deviation(orbit, periods, kick=1e-4, modes=(1,)):
    """Relative distance from the orbit's start at every return to its section, for a
    run started on the orbit with the modes ``modes`` (0-based) displaced by ``kick`` of
    their A*."""
    ch, f = orbit.chain, orbit.forcing
    y, yd = ch.to_modal(orbit.x0, orbit.v0)
    y = y.copy()
    for k in modes:
        y[k] += kick * saf.axial_amplitudes(ch, f)[k]
    x, v = ch.from_modal(y, yd)
    res = saf.simulate(ch, f, x, v, (0.0, periods * orbit.period))
    z0 = np.concatenate([orbit.x0, orbit.v0])
    # the returns: every N-th switch (N switches per period), the offset that passes
    # near z0 (not one of the orbit's other switch states)
    best = None
    N = orbit.n_switches
    for offset in range(N):
        X, V = res.state_at(res.t_switch[offset::N])
        d = np.linalg.norm(np.vstack([X, V]).T - z0, axis=1) / np.linalg.norm(z0)
        if best is None or np.median(d) < np.median(best):
            best = d
    return best, res


def _rate(d):
    """Growth rate per return of a geometric sequence (fit on its logarithm)."""
    k = np.arange(d.size)
    return np.polyfit(k, np.log(d), 1)[0]


def test_perturbed_runs_confirm_the_exact_threshold():
    """beta* = 0.0200 for this chain (q = 2.0247): at beta = 0.021 a perturbation of the
    mode-1 cycle decays, at 0.019 it grows, each at the rate log max|mu| per period."""
    for beta, stable in ((0.021, True), (0.019, False)):
        ch = saf.Chain(beta=beta, **AT_THRESHOLD)
        orbit = saf.periodic_orbit(ch, SIGN, 1)
        assert orbit.stable is stable
        d, _ = _section_deviation(orbit, 3000)
        rate = _rate(d[200:])          # past the transient of the strongly damped multiplier
        assert bool(rate < 0) == stable
        assert abs(rate / np.log(orbit.max_multiplier) - 1) < 0.05


def test_beyond_the_torus_threshold_the_run_leaves_for_mode_2():
    """At q* + 0.005 (beta = 0.02) the complex pair has crossed (|mu| = 1.00087).  A
    supercritical torus would hold the run at a small mixed-mode amplitude of order
    sqrt(q - q*); instead the deviation grows at the multipliers' rate through three
    decades without saturating and the run settles on the mode-2 cycle: the torus
    bifurcation is subcritical and no stable quasi-periodic motion is born (measured the
    same at q* + 0.0025, 0.01, 0.02, 0.04)."""
    ch = saf.Chain(beta=0.02, **BEYOND)
    orbit = saf.periodic_orbit(ch, SIGN, 1)
    assert not orbit.stable
    lead = orbit.multipliers[0]
    assert abs(lead.imag) > 0.1 and abs(orbit.max_multiplier - 1.00087) < 1e-5
    d, res = _section_deviation(orbit, 12000)
    grow = d[: np.argmax(d > 1e-2)]
    assert grow.size > 4000 and grow[-1] / grow[0] > 30
    assert abs(_rate(grow[500:]) / np.log(orbit.max_multiplier) - 1) < 0.05
    A = saf.modal_amplitudes((res.x[:, -1:], res.v[:, -1:]), ch)[:, 0]
    A_star = saf.axial_amplitudes(ch, SIGN)
    mode2 = saf.periodic_orbit(ch, SIGN, 2)
    assert mode2.stable
    assert abs(A[1] / A_star[1] - 1) < 0.02 and A[0] / A_star[0] < 0.02


#: the chain of cell (q1, q2) = (2.15, 0.65) of book/data/maps_sign.parquet
CELL = dict(masses=[1.0, 0.43882532977130567, 0.02702032998304609],
            stiffnesses=[1.0, 3.276062704585433, 0.2604014798738947])


def test_three_dof_cell_holds_a_mixed_mode_attractor():
    """In map cell (2.15, 0.65) the exact mode-1 cycle is unstable through a complex pair
    (|mu| = 1.268; omega2 + omega3 = 8.0 omega1, a combination resonance); a run started
    on it with 1e-3 of A* in modes 2 and 3 does not return and does not leave for another
    cycle: it settles within 20 slowest decay times on a steady mixed-mode motion with
    A2/A2* ~ 0.27, A3/A3* ~ 0.18 beside A1/A1* ~ 0.97, unchanged to 100 decay times."""
    ch = saf.Chain(beta=0.02, **CELL)
    orbit = saf.periodic_orbit(ch, SIGN, 1)
    assert orbit.max_multiplier > 1.2 and abs(orbit.multipliers[0].imag) > 0.5
    w = ch.omega
    assert abs((w[1] + w[2]) / w[0] - 8) < 0.01
    A_star = saf.axial_amplitudes(ch, SIGN)
    y, yd = ch.to_modal(orbit.x0, orbit.v0)
    y = y + np.array([0.0, 1e-3, 1e-3]) * A_star
    x, v = ch.from_modal(y, yd)
    td = 1 / ch.decay_rates.min()
    t = np.linspace(0.0, 100 * td, 2001)
    res = saf.simulate(ch, SIGN, x, v, (0.0, t[-1]), t_eval=t)
    A = saf.modal_amplitudes(res, ch) / A_star[:, None]
    windows = [A[:, i - 100:i].max(axis=1) for i in (400, 1200, 2000)]   # t = 20, 60, 100 td
    for peak in windows:
        assert 0.2 < peak[1] < 0.35 and 0.12 < peak[2] < 0.25 and 0.9 < peak[0] < 1.0
    assert np.ptp([p[1] for p in windows]) < 0.05


#: the chain of map cell (1.35, 0.95); scaling k3 by 1 + s detunes omega2 + omega3 from 6 omega1
TONGUE = dict(masses=[1.0, 0.5887963279978153, 0.04660710381044799],
              stiffnesses=[1.0, 1.6109380009741683, 0.22398648584347056])


def _detuned(s):
    k = np.array(TONGUE["stiffnesses"])
    k[2] *= 1 + s
    return saf.Chain(TONGUE["masses"], k, beta=0.02)


def test_combination_resonance_tongue_gives_birth_to_a_stable_torus():
    """Map cell (1.35, 0.95): Table 1 says SSS, but omega2 + omega3 = 6.000 omega1 and
    the mode-1 cycle is unstable (|mu| = 1.018); detuned by 2 % in k3 it is stable
    (|mu| = 0.9545).  Inside the tongue's edge s* (a complex pair crossing) a run from
    the cycle saturates on a steady mixed motion whose distance from the cycle grows like
    sqrt(s* - s) -- 0.019, 0.026, 0.049 at 5, 10, 40 % of s* (measured): a
    supercritical torus, unlike the 2-DOF threshold near q = 2."""
    from scipy import optimize

    assert abs(saf.periodic_orbit(_detuned(0.0), SIGN, 1).max_multiplier - 1.01794) < 1e-4
    assert saf.periodic_orbit(_detuned(0.05), SIGN, 1).stable
    s_star = optimize.brentq(
        lambda s: np.log(saf.periodic_orbit(_detuned(s), SIGN, 1).max_multiplier),
        0.0, 0.02, xtol=1e-9)
    assert 0.0186 < s_star < 0.0188
    sizes = []
    for frac in (0.05, 0.4):
        orbit = saf.periodic_orbit(_detuned(s_star * (1 - frac)), SIGN, 1)
        assert not orbit.stable and abs(orbit.multipliers[0].imag) > 0.5
        td = 1 / orbit.chain.decay_rates.min()
        d, _ = _section_deviation(orbit, int(1500 * td / orbit.period), modes=(1, 2))
        third, fourth = d[d.size // 2: 3 * d.size // 4].max(), d[3 * d.size // 4:].max()
        assert fourth < 0.1 and abs(third / fourth - 1) < 0.05     # saturated, not leaving
        sizes.append(fourth)      # the invariant circle's size on the section
    assert abs(sizes[1] / sizes[0] / np.sqrt(8) - 1) < 0.25         # the square-root law


def test_six_switch_relay_cycle_leaves_at_its_multipliers_rate():
    """The six-switch mode-1 cycle of tests/test_orbits.py (fifth harmonic on mode 2) is
    unstable (|mu| = 2.69): a run started on it with mode 2 displaced by 1e-9 of its
    A2* departs at the rate log max|mu| per period until the deviation is of order one."""
    orbit = saf.periodic_orbit(SIX_SWITCH, SIGN, 1)
    assert orbit.n_switches == 6 and not orbit.stable
    assert saf.exact_stability_code(SIX_SWITCH, SIGN)[0] == "U"
    d, _ = _section_deviation(orbit, 30, kick=1e-9)
    growing = d[: int(np.argmax(d > 1e-2))]
    assert growing.size >= 8 and d.max() > 0.1
    assert abs(_rate(growing[2:]) / np.log(orbit.max_multiplier) - 1) < 0.1
