"""Attractor labels and basin fractions against the paper's stability codes."""
from __future__ import annotations

import dataclasses
import functools
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import saf_core as saf
from saf_core.simulation.mixed_modes import MIXED
from saf_core.studies.map_reasons import stable_modes
from saf_core import InitialConditions
from saf_core.simulation.labellers import forced_levels

BETA = 0.02
EPS = 0.02


@functools.lru_cache(maxsize=None)
def chain_for_q(q):
    """The default design for (q1, q2): the widest margin from integer frequency ratios
    that admits a chain no mode pair of which is inside its locking width (averaging over
    independent phases needs both)."""
    return saf.design_for_q(q, beta=BETA)


@functools.lru_cache(maxsize=None)
def chain_for_q_tilde(q2, q4, eps=0.05):
    return saf.design_for_q_tilde([None, q2, None, q4], eps=eps, beta=BETA)


def near_axis(ch, forcing, k, n=6, seed=0, other=0.05):
    """States near the mode-k single-mode cycle: A_k within 5% of A_k*, the other modes
    at 5% of their own scale, random phases."""
    rng = np.random.default_rng(seed)
    A_star = saf.axial_amplitudes(ch, forcing)
    scale = np.where(np.isfinite(A_star), A_star, np.nanmax(A_star))
    A = other * scale * rng.random((n, ch.n))
    A[:, k] = A_star[k] * (1 + 0.1 * (rng.random(n) - 0.5))
    theta = rng.uniform(0, 2 * np.pi, (n, ch.n))
    x, v = ch.from_modal((A * np.cos(theta)).T, (-A * ch.omega * np.sin(theta)).T)
    return InitialConditions(x.T.copy(), v.T.copy(), A, theta, 0.0, "near-axis")


def reached(bf):
    return {k for k, c in bf.counts.items() if c}


# -- initial conditions ------------------------------------------------------------
def test_paper_scheme_halves_and_determinism():
    ch = chain_for_q((0.1, 0.1))
    F = saf.SignForcing(EPS)
    ics = saf.sample_initial_conditions(ch, F, n=200, seed=3)
    again = saf.sample_initial_conditions(ch, F, n=200, seed=3)
    other = saf.sample_initial_conditions(ch, F, n=200, seed=4)
    np.testing.assert_array_equal(ics.x, again.x)
    assert not np.allclose(ics.x, other.x)
    R = 2 * saf.amplitude_bounds(ch, F)[0]
    assert ics.radius == pytest.approx(R)
    rho = np.linalg.norm(ics.amplitudes, axis=1)
    assert np.all(rho[:100] <= 0.05 * R) and np.all((rho[100:] >= 0.9 * R) & (rho[100:] <= R))
    # the physical states carry exactly the sampled modal amplitudes
    np.testing.assert_allclose(saf.modal_amplitudes((ics.x.T, ics.v.T), ch).T, ics.amplitudes,
                               rtol=1e-12, atol=1e-14)
    assert np.all(ics.amplitudes >= 0) and ics.to_frame().shape == (200, 4 * ch.n)


def test_uniform_scheme_fills_the_ball():
    ch = chain_for_q((0.1, 0.1))
    ics = saf.sample_initial_conditions(ch, saf.SignForcing(EPS), n=4000, seed=0,
                                        scheme="uniform")
    rho = np.linalg.norm(ics.amplitudes, axis=1) / ics.radius
    # uniform in a 3-ball: P(rho < 1/2) = 1/8
    assert abs(np.mean(rho < 0.5) - 1 / 8) < 4 * np.sqrt(1 / 8 * 7 / 8 / 4000)
    assert rho.max() <= 1


@pytest.mark.parametrize("kwargs, match", [
    (dict(n=0), "`n`"), (dict(scheme="grid"), "`scheme`"), (dict(seed=1.5), "`seed`"),
    (dict(radius=-1.0), "`radius`"), (dict(forcing=None), "`forcing`"),
])
def test_sample_bad_input(kwargs, match):
    args = dict(chain=chain_for_q((0.1, 0.1)), forcing=saf.SignForcing(EPS))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        saf.sample_initial_conditions(**args)


# -- labels on hand-made states ----------------------------------------------------
def test_label_attractor_criteria():
    ch = chain_for_q((1.14, 1.19))
    F = saf.SignForcing(EPS)
    A_star = saf.axial_amplitudes(ch, F)
    U = forced_levels(ch, F, A_star)
    states = []
    for A, w in [((0, A_star[1], 0), ch.omega[1]),              # clean mode 2
                 ((0, 1.3 * A_star[1], 0), ch.omega[1]),        # amplitude off by 30%
                 ((0, A_star[1], 0), 1.05 * ch.omega[1]),       # frequency off by 5%
                 ((0.5 * A_star[0], A_star[1], 0), ch.omega[1]),  # mixed
                 ((U[2, 0], 0, A_star[2]), ch.omega[2])]:       # mode 3 with forced mode 1
        x, v = ch.from_modal(np.array(A, float), np.zeros(3))
        states.append((x, v, w))
    x = np.array([s[0] for s in states])
    v = np.array([s[1] for s in states])
    f = np.array([s[2] for s in states])
    # the single-mode criteria alone (these states leave out the passive modes' forced
    # response, which the mixed label counts as a free oscillation: tests/test_mixed_modes.py)
    single = dict(mixed_share=None)
    np.testing.assert_array_equal(saf.label_attractor(ch, F, x, v, f, **single), [2, 0, 0, 0, 3])
    assert saf.label_attractor(ch, F, x[0], v[0], f[0], **single) == 2
    assert saf.label_attractor(ch, F, x[0], v[0], **single) == 0        # frequency unknown
    # mode 1 at half its amplitude beside mode 2's cycle, at mode 2's frequency: mixed
    assert saf.label_attractor(ch, F, x[3], v[3], f[3]) == MIXED


def test_label_attractor_bad_input():
    ch = chain_for_q((0.1, 0.1))
    with pytest.raises(ValueError, match="`v`"):
        saf.label_attractor(ch, saf.SignForcing(EPS), np.zeros(3))
    with pytest.raises(ValueError, match="`amp_rtol`"):
        saf.label_attractor(ch, saf.SignForcing(EPS), np.zeros(3), np.zeros(3), amp_rtol=0)
    with pytest.raises(ValueError, match="`x`"):
        saf.label_attractor(ch, saf.SignForcing(EPS), np.zeros(2), np.zeros(2))


def test_label_of_a_diverged_run():
    ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.02)
    F = saf.HeavisideForcing(eps=0.05, x0=0.03)     # q~ = 2.5
    res = saf.simulate(ch, F, [0.05], [0.0], (0.0, 1e5))
    assert saf.label_attractor(ch, F, res) == -1


# -- basin studies: Fig. 6 and Appendix B ----------------------------------------------
CODES = {(0.1, 0.1): "SUU", (1.067, 0.422): "SSU", (1.14, 1.19): "SSS",
         (2.678, 0.744): "USU", (0.1, 1.389): "SUS", (0.422, 3.0): "UUS", (1.711, 3.0): "USS"}


@pytest.mark.parametrize("q", list(CODES))
def test_basins_match_stability_code(q):
    """Sampled as in the paper, trajectories only reach the modes the code calls stable,
    reach each of them, never anything else; and a state started next to each
    single-mode cycle stays there exactly when the code says S."""
    ch = chain_for_q(q)
    F = saf.SignForcing(EPS)
    code = CODES[q]
    assert saf.stability_code(ch, F) == code          # the chain realises the point
    stable = {k + 1 for k, c in enumerate(code) if c == "S"}
    bf = saf.basin_fractions(ch, F, settings=saf.BasinSettings(n_ics=120, seed=1), progress=False)
    assert reached(bf) == stable
    assert bf.counts[0] == bf.counts[-1] == 0
    for k in range(3):
        near = saf.basin_fractions(ch, F, ics=near_axis(ch, F, k), progress=False)
        if k + 1 in stable:
            assert near.fractions[k + 1] == 1.0
        else:
            assert near.counts[k + 1] == 0 and near.counts[0] == 0


def test_suu_all_mode_one_and_result_table():
    ch = chain_for_q((0.1, 0.1))
    bf = saf.basin_fractions(ch, saf.SignForcing(EPS), settings=saf.BasinSettings(n_ics=60),
                             progress=False)
    assert bf.fractions[1] == 1.0 and bf.stderr[1] == 0.0 and bf.modes_reached == (1,)
    frame = bf.to_frame()
    assert list(frame.columns) == ["label", "count", "fraction", "stderr", "locked"]
    assert not frame["locked"].any() and bf.locked_cycles == ()  # no pair near 1:1
    assert frame["count"].sum() == 60 and set(frame["label"]) == {MIXED, -1, 0, 1, 2, 3}
    # amplitudes at the end sit on the mode-1 cycle, frequency near omega_1
    A_star = saf.axial_amplitudes(ch, saf.SignForcing(EPS))
    assert np.all(np.abs(bf.amplitudes[:, 0] / A_star[0] - 1) < 0.1)
    np.testing.assert_allclose(bf.frequency, ch.omega[0], rtol=0.01)
    assert bf.per_ic_frame().shape[0] == 60


def test_sss_reaches_all_three_with_standard_errors():
    ch = chain_for_q((1.14, 1.19))
    bf = saf.basin_fractions(ch, saf.SignForcing(EPS), settings=saf.BasinSettings(n_ics=100, seed=2),
                             progress=False)
    assert reached(bf) == {1, 2, 3} and bf.counts[0] == 0
    rng = np.random.default_rng(0)
    for k in (1, 2, 3):
        # brute-force count over the per-IC labels
        assert bf.counts[k] == sum(1 for label in bf.labels.tolist() if label == k)
        assert bf.fractions[k] == bf.counts[k] / len(bf.labels)
        # the standard error is the spread of the fraction over repeated studies: draw
        # 20000 studies of 100 ICs with this basin's probability and measure it
        spread = np.std(rng.binomial(100, bf.fractions[k], size=20_000) / 100)
        assert bf.stderr[k] == pytest.approx(spread, rel=0.03)


class FinalAmplitudeLabeller:
    """A user labeller: the mode with the largest final modal amplitude, whatever it does."""

    def __init__(self, ch):
        self.ch = ch

    def label_states(self, x, v, frequency):
        A = saf.modal_amplitudes((np.asarray(x).T, np.asarray(v).T), self.ch).T
        return np.argmax(A, axis=1) + 1


def test_a_user_labeller_replaces_the_limit_cycle_test():
    ch = chain_for_q((0.1, 0.1))
    F = saf.SignForcing(EPS)
    settings = saf.BasinSettings(n_ics=12, seed=1, t_max=2.0, window=1.0, settle=False)
    bf = saf.basin_fractions(ch, F, settings=settings, labeller=FinalAmplitudeLabeller(ch),
                             progress=False)
    expected = np.argmax(bf.amplitudes, axis=1) + 1    # the labeller's rule, from the result
    np.testing.assert_array_equal(bf.labels, expected)
    assert np.all(bf.t_final == pytest.approx(2.0 * bf.decay_time)) and bf.t_max == 2.0
    # the default labeller is the LimitCycleLabeller with the same tolerances
    default = saf.LimitCycleLabeller(ch, F)
    x, v = ch.from_modal(np.array([saf.axial_amplitudes(ch, F)[0], 0, 0]), np.zeros(3))
    assert default.label_states(x[None], v[None], [ch.omega[0]]).tolist() == [1]


@pytest.mark.parametrize("kwargs, match", [
    (dict(settings={"n_ics": 4, "t_max": 3.0}), "`settings`"),
    (dict(settings=saf.BasinSettings(n_ics=4), labeller=object()), "`labeller`"),
])
def test_settings_and_labeller_must_be_the_objects(kwargs, match):
    with pytest.raises(ValueError, match=match):
        saf.basin_fractions(chain_for_q((0.1, 0.1)), saf.SignForcing(EPS), progress=False,
                            **kwargs)


def test_process_pool_and_threads_agree_and_settling_only_saves_time():
    ch = chain_for_q((1.067, 0.422))
    F = saf.SignForcing(EPS)
    settings = saf.BasinSettings(n_ics=24, seed=5)
    base = saf.basin_fractions(ch, F, settings=settings, progress=False, n_workers=1)
    with ProcessPoolExecutor(max_workers=2) as pool:
        pooled = saf.basin_fractions(ch, F, settings=settings, progress=False, executor=pool)
    np.testing.assert_array_equal(base.labels, pooled.labels)
    np.testing.assert_array_equal(base.amplitudes, pooled.amplitudes)
    full = saf.basin_fractions(ch, F, settings=saf.BasinSettings(n_ics=24, seed=5, settle=False),
                               progress=False)
    np.testing.assert_array_equal(base.labels, full.labels)
    assert np.all(full.t_final == pytest.approx(40 * full.decay_time))
    assert np.all(base.t_final < full.t_final) and base.settled.all()


# A 4-DOF chain of chapter 7 (design_for_q for its random targets, screen off), UUSS
# by averaging and by its exact cycles: runs linger on the slowly unstable mode-1 cycle.
LINGERING = saf.Chain([1.0, 3.8390768812910134, 1.3735572741900808, 0.030344938790450894],
                      [1.0, 1.5968268787034579, 2.315399785135123, 0.0901722390996996],
                      beta=0.02)


def test_early_stop_on_exact_stable_modes_keeps_the_full_length_labels():
    """The plain early stop counts some runs on the unstable mode-1 cycle that they leave
    later; stopping early only on the modes whose exact cycle is stable gives every run
    the label it has at the time limit, and stops the runs on those modes early."""
    F = saf.SignForcing(EPS)
    exact = saf.exact_stability_code(LINGERING, F)
    stable = sorted(stable_modes(exact))
    assert exact[0] == "U" and stable
    run = dict(n_ics=40, seed=4)
    full = saf.basin_fractions(LINGERING, F, saf.BasinSettings(**run, settle=False),
                               progress=False, n_workers=1)
    plain = saf.basin_fractions(LINGERING, F, saf.BasinSettings(**run), progress=False,
                                n_workers=1)
    gated = saf.basin_fractions(LINGERING, F, saf.BasinSettings(**run, settle_modes=stable),
                                progress=False, n_workers=1)
    moved = plain.labels != full.labels
    assert moved.any() and set(plain.labels[moved]) == {1}
    np.testing.assert_array_equal(gated.labels, full.labels)
    assert np.all(np.isin(gated.labels[gated.settled], stable))
    assert gated.settled.any() and np.all(gated.t_final[~gated.settled] == full.t_final[0])
    # no early stop at all when no mode may stop
    none = saf.basin_fractions(LINGERING, F, saf.BasinSettings(**run, settle_modes=[]),
                               progress=False, n_workers=1)
    assert not none.settled.any()


@pytest.mark.parametrize("value", ["12", 2])
def test_settle_modes_must_be_a_sequence(value):
    with pytest.raises(TypeError, match="`settle_modes`"):
        saf.BasinSettings(settle_modes=value)


# -- Heaviside: Fig. 8(a)-(c) and Fig. 10 ---------------------------------------------
@pytest.mark.parametrize("q2, q4", [(1.66, 1.23), (1.55, 1.55), (1.23, 1.77)])
def test_heaviside_four_dof_lands_only_in_modes_two_and_four(q2, q4):
    eps = 0.05
    ch = chain_for_q_tilde(q2, q4, eps)
    qt = ch.q_tilde(eps)
    assert qt[0] < 1 and qt[2] < 1
    bf = saf.basin_fractions(ch, saf.HeavisideForcing(eps, 0.03), settings=saf.BasinSettings(n_ics=60),
                             progress=False)
    assert reached(bf) <= {2, 4} and reached(bf)
    assert bf.counts[0] == bf.counts[-1] == 0


def test_heaviside_sdof_grows_or_decays_with_the_sign_of_x0():
    ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.02)
    eps = 1.67 * 0.02
    up = saf.basin_fractions(ch, saf.HeavisideForcing(eps, 0.03), settings=saf.BasinSettings(n_ics=20),
                             progress=False)
    assert up.fractions[1] == 1.0
    down = saf.basin_fractions(ch, saf.HeavisideForcing(eps, -0.03), ics=up.initial,
                               progress=False)
    assert down.counts[0] == 20 and np.all(down.amplitudes < 1e-8)


def test_heaviside_beyond_two_is_labelled_diverged():
    ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.02)
    F = saf.HeavisideForcing(0.05, 0.03)          # q~ = 2.5: no limit cycle, growth
    ics = saf.sample_initial_conditions(ch, F, n=10, radius=0.1)
    bf = saf.basin_fractions(ch, F, ics=ics, progress=False)
    assert bf.fractions[-1] == 1.0 and np.all(bf.t_final < 40 * bf.decay_time)


# -- first-order accuracy of the averaged amplitudes -----------------------------------
def _steady_deviation(ch, forcing, k, A0, decay_times):
    """max |A_k(t)/A_k* - 1| over the last 20 periods of a run started on mode k."""
    A_star = saf.axial_amplitudes(ch, forcing)[k]
    T = decay_times / ch.decay_rates.min()
    Tk = 2 * np.pi / ch.omega[k]
    y = np.zeros(ch.n)
    y[k] = A0
    x, v = ch.from_modal(y, np.zeros(ch.n))
    res = saf.simulate(ch, forcing, x, v, (0.0, T), t_eval=np.linspace(T - 20 * Tk, T, 4001))
    return np.max(np.abs(saf.modal_amplitudes(res, ch)[k] / A_star - 1))


def test_steady_amplitude_error_shrinks_linearly_with_the_small_parameter():
    """Averaging is first order: halving eps (with q or q~ fixed, i.e. beta ~ eps) halves
    the deviation of the simulated amplitude from A_k*."""
    sign, heav = [], []
    for eps in (0.04, 0.02, 0.01):
        ch = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=eps)
        sign.append(_steady_deviation(ch, saf.SignForcing(eps), 1, 0.01, 30))
        sdof = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=eps / 1.67)
        heav.append(_steady_deviation(sdof, saf.HeavisideForcing(eps, 0.03), 0, 0.05, 100))
    for errs in (sign, heav):
        ratios = np.array(errs[1:]) / np.array(errs[:-1])
        assert np.all((0.35 < ratios) & (ratios < 0.65)), errs
        assert errs[-1] < 0.05


RUN_KEYS = {f.name for f in dataclasses.fields(saf.BasinSettings)}


@pytest.mark.parametrize("kwargs, match", [
    (dict(n_ics=0), "`n_ics`"), (dict(t_max=-1), "`t_max`"), (dict(window=0), "`window`"),
    (dict(window=50.0), "`window`"), (dict(settle_checks=0), "`settle_checks`"),
    (dict(executor="pool"), "`executor`"), (dict(ics=np.zeros((3, 3))), "`ics`"),
    (dict(n_workers=0), "`n_workers`"), (dict(forcing=None), "`forcing`"),
    (dict(settle_modes=[0]), "`settle_modes`"), (dict(settle_modes=[2, 2]), "`settle_modes`"),
    (dict(settle_modes=[1, 4]), "`settle_modes`"), (dict(settle_modes=[1.5]), "`settle_modes`"),
])
def test_basin_bad_input(kwargs, match):
    args = dict(chain=chain_for_q((0.1, 0.1)), forcing=saf.SignForcing(EPS), progress=False)
    run = {"n_ics": 4, **{k: kwargs.pop(k) for k in list(kwargs) if k in RUN_KEYS}}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        saf.basin_fractions(**args, settings=saf.BasinSettings(**run))
