"""Exact periodic orbits of the chain, their Floquet multipliers and stability codes.

Between switches the chain is linear, so a limit cycle is a closed chain of
matrix-exponential segments (:mod:`.flow`) and its stability is read off the
monodromy matrix built with saltation matrices (:mod:`.floquet`) -- no averaging, no
ODE tolerance, at any ``beta``.  The relay's symmetric two-switch cycles come in closed
form (:mod:`.relay`); everything else (the Heaviside cycles, relay cycles that switch
more than twice near an odd-harmonic resonance) by multiple shooting
(:mod:`.shooting`).  Every orbit returned has been proven admissible: each segment
stays on its side of the switching surface (:mod:`.events`).

The mode-``k`` cycle is the orbit continued from the single-mode cycle of averaging
(eqs. 6-7 for the sign forcing, eq. 18 for the Heaviside forcing): period near
``2 pi / omega_k``.  :func:`exact_stability_code` turns the multipliers into Table 1's
letters.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..model.checks import check_chain_forcing
from .._util.validation import as_int
from .._util.threads import single_threaded_blas
from ..averaging.axial import axial_amplitudes
from ..model.chain import Chain
from ..model.forcing import SignForcing
from . import events, floquet, relay, shooting
from .flow import Flow, on_surface

#: Letter of :func:`exact_stability_code` for a mode without an admissible cycle.
NO_CYCLE = "N"
#: A cycle whose grazing margin is below this is reported as grazing (flagged).
GRAZING_TOL = 1e-6
#: The mode-k relay window reaches this factor beyond pi/omega_k at the extreme modes.
EDGE_FACTOR = 1.5
#: Periods of the run that starts the shooting when the averaged start fails.
RUN_PERIODS = 200
#: Largest number of switches per period of a refined (multi-switch) relay cycle.
MAX_SWITCHES = 10
#: ``x0 < 0``: the continuation in ``eps`` that replaces a failed averaged start begins
#: at this ``q~_k`` (just above the existence threshold 2) and takes this many steps.
HOMOTOPY_Q_TILDE = 2.5
HOMOTOPY_STEPS = 12
#: A shooting result whose period is off 2 pi/omega_k by more than this is not mode k's.
PERIOD_RTOL = 0.35


class NoOrbitError(ValueError):
    """No admissible periodic orbit near the requested mode (the message says why)."""


@dataclass(frozen=True, eq=False)
class PeriodicOrbit:
    """An exact periodic orbit of the chain (returned by :func:`periodic_orbit`).

    Attributes
    ----------
    chain, forcing
        The system.
    mode : int
        The mode (1-based) whose averaged single-mode cycle this orbit continues.
    period : float
    x0, v0 : ndarray (n,)
        The start: the state on the switching surface (``v_n = 0``, or ``x_n = -x0``)
        where the orbit enters the region ``g > 0`` (``v_n > 0`` under the relay force
        ``+eps``, or ``x_n > -x0`` where the Heaviside force acts).
    switch_times : ndarray (N,)
        Times of the ``N`` switches in ``[0, period)``; the first is 0 (the start).
    multipliers : ndarray (2n-1,) complex
        Non-trivial Floquet multipliers (Poincare map on the surface), largest modulus
        first.
    trivial_multiplier : complex
        The eigenvalue of the monodromy matrix nearest 1 (exactly 1 in exact arithmetic).
    stable : bool
        All non-trivial multipliers inside the unit circle.
    n_switches : int
    grazing_margin : float
        Dimensionless distance from a grazing event (:mod:`saf_core.orbits.events`);
        below :data:`GRAZING_TOL` the orbit is flagged ``grazing``.
    monodromy : ndarray (2n, 2n)
    method : str
        ``"closed form"`` (relay two-switch cycle) or ``"shooting"``.

    Examples
    --------
    >>> import numpy as np, saf_core as saf
    >>> ch = saf.Chain([1, 0.05], [1, 0.79], beta=0.02)
    >>> orb = saf.periodic_orbit(ch, saf.SignForcing(0.02), mode=1)
    >>> orb.n_switches, orb.stable, round(float(orb.period * ch.omega[0] / (2 * np.pi)), 4)
    (2, True, 1.0002)
    """

    chain: Chain
    forcing: object
    mode: int
    period: float
    x0: np.ndarray
    v0: np.ndarray
    switch_times: np.ndarray
    multipliers: np.ndarray
    trivial_multiplier: complex
    stable: bool
    n_switches: int
    grazing_margin: float
    monodromy: np.ndarray = field(repr=False)
    method: str = "shooting"
    _states: np.ndarray = field(default=None, repr=False)
    _taus: np.ndarray = field(default=None, repr=False)
    _regions: tuple = field(default=(), repr=False)

    @property
    def grazing(self) -> bool:
        """The orbit is at (or within :data:`GRAZING_TOL` of) a grazing event."""
        return self.grazing_margin < GRAZING_TOL

    @property
    def max_multiplier(self) -> float:
        """``|mu|`` of the leading non-trivial multiplier."""
        return float(np.abs(self.multipliers[0]))

    @property
    def floquet_exponents(self) -> np.ndarray:
        """``log|mu| / T`` of the non-trivial multipliers (rates comparable with the slow
        flow's eigenvalues, eqs. 6-7 and 13-14)."""
        return np.log(np.abs(self.multipliers)) / self.period

    def trajectory(self, n: int = 200):
        """``(t, x, v)``: ``n`` equally spaced times over one period and the exact states
        there, ``x, v`` of shape ``(chain.n, n)``.

        Examples
        --------
        >>> import saf_core as saf
        >>> orb = saf.periodic_orbit(saf.Chain([1.0], [1.0], beta=0.05), saf.SignForcing(0.1))
        >>> t, x, v = orb.trajectory(5)
        >>> x.shape, bool(abs(v[0, 0]) < 1e-15)
        ((1, 5), True)
        """
        n = as_int(n, "n", minimum=1)
        t = np.linspace(0.0, self.period, n, endpoint=False)
        X = self._states_at(t)
        k = self.chain.n
        return t, X[:, :k].T.copy(), X[:, k:].T.copy()

    def _states_at(self, t):
        flow = Flow.of(self.chain, self.forcing)
        idx = np.clip(np.searchsorted(self.switch_times, t, side="right") - 1, 0,
                      self.n_switches - 1)
        out = np.empty((t.size, flow.dim))
        for i in np.unique(idx):
            sel = idx == i
            out[sel] = flow.propagate(self._regions[i], self._states[i],
                                      t[sel] - self.switch_times[i])
        return out

    @cached_property
    def amplitudes(self) -> np.ndarray:
        """Modal amplitudes: the largest ``|y_i(t)|`` over the period (``y = Phi^T M x``),
        from 256 samples per period of the fastest mode (relative error below 1e-4)."""
        samples = int(256 * self.period * self.chain.omega[-1] / (2 * np.pi)) + 256
        _, x, v = self.trajectory(samples)
        y, _ = self.chain.to_modal(x, v)
        return np.max(np.abs(y), axis=1)

    def to_frame(self):
        """The non-trivial multipliers: modulus, argument (rad), real and imaginary parts."""
        import pandas as pd

        mu = self.multipliers
        return pd.DataFrame({"modulus": np.abs(mu), "argument": np.angle(mu),
                             "real": mu.real, "imag": mu.imag},
                            index=pd.RangeIndex(1, mu.size + 1, name="multiplier"))


def check_mode(chain, mode) -> int:
    return as_int(mode, "mode", minimum=1, maximum=chain.n)


def _check_forcing_supported(forcing):
    if not isinstance(forcing, SignForcing) and forcing.x0 == 0:
        raise ValueError("`forcing` has x0 = 0: the Heaviside system is then homogeneous "
                         "and its cycles come in families (none is isolated)")


def _rotate_to_region1(states, taus, regions):
    k = regions.index(1)
    return states[k:] + states[:k], taus[k:] + taus[:k], regions[k:] + regions[:k]


def check_segments(flow, states, taus, regions):
    """Segment checks of a chain of segments (``events.check_segment`` on each)."""
    out = []
    for z, tau, r in zip(states, taus, regions):
        c, mu, geq = flow.switching_coefficients(r, z)
        out.append(events.check_segment(c, mu, geq, tau, 1 if r == 1 else -1))
    return out


def build_orbit(chain, forcing, flow, mode, states, taus, regions, checks, method):
    states, taus, regions = _rotate_to_region1(list(states), list(taus), list(regions))
    states = [on_surface(flow, z) for z in states]
    M = floquet.monodromy(flow, states, taus, regions)
    trivial, mu = floquet.split_multipliers(flow, M, states[0], regions[0])
    times = np.concatenate([[0.0], np.cumsum(taus)[:-1]])
    n = chain.n
    stable = bool(np.all(np.abs(mu) < 1))
    Z, tau = np.array(states), np.array(taus)
    x0, v0 = Z[0, :n].copy(), Z[0, n:].copy()
    for a in (Z, tau, times, mu, M, x0, v0):
        a.flags.writeable = False          # a frozen result: its arrays cannot change
    return PeriodicOrbit(
        chain=chain, forcing=forcing, mode=mode, period=float(np.sum(taus)),
        x0=x0, v0=v0, switch_times=times, multipliers=mu, trivial_multiplier=trivial,
        stable=stable, n_switches=len(taus), grazing_margin=events.grazing_margin(checks),
        monodromy=M, method=method, _states=Z, _taus=tau, _regions=tuple(regions))


def _window(chain, mode):
    w = chain.omega
    k = mode - 1
    hi = np.pi / np.sqrt(w[k - 1] * w[k]) if k > 0 else EDGE_FACTOR * np.pi / w[0]
    lo = np.pi / np.sqrt(w[k] * w[k + 1]) if k < chain.n - 1 else np.pi / (EDGE_FACTOR * w[-1])
    return lo, hi


def _repeats_shorter_cycle(Z) -> bool:
    """Whether the switch states close up after fewer switches (an even divisor of N)."""
    N = len(Z)
    scale = float(np.max(np.abs(Z)))
    return any(N % k == 0 and np.max(np.abs(Z[k] - Z[0])) <= 1e-8 * scale
               for k in range(2, N, 2))


def _refine_with_more_switches(flow, cand, checks):
    """Shooting from a candidate with extra crossings: the orbit's pieces, or why not."""
    if any(ch.undecided for ch in checks):
        return "grazing (undecided)"
    crossings = [list(ch.crossings) for ch in checks]
    if not any(crossings) or any(len(c) % 2 for c in crossings):
        return "no even number of crossings to start from"
    try:
        start = shooting.split_at_crossings(flow, *cand, crossings)
        Z, tau, _ = shooting.solve(flow, *start)
    except shooting.ShootingError as exc:
        return str(exc)
    regions = start[2]
    states = list(Z)
    if _repeats_shorter_cycle(Z):
        return "shooting converged to a shorter cycle run several times"
    new_checks = check_segments(flow, states, list(tau), regions)
    if all(ch.admissible for ch in new_checks):
        return states, list(tau), regions, new_checks
    return "the orbit with those switches is not admissible either"


def _relay_orbits(chain, forcing, flow, mode, every=False):
    """Admissible relay orbits in mode ``mode``'s window, and why candidates failed.

    Two-switch candidates come first; a candidate with extra crossings is refined into
    a cycle with more switches (at most :data:`MAX_SWITCHES`) when ``every`` is set or
    no two-switch cycle is admissible."""
    lo, hi = _window(chain, mode)
    brackets = relay.half_period_brackets(flow, lo, hi)
    target = np.pi / chain.omega[mode - 1]
    # nearest first: without `every` the first admissible root is the one returned
    brackets.sort(key=lambda ab: abs(np.log((ab[0] + ab[1]) / (2 * target))))
    found, reasons, rejected = [], [], []
    for a, b in brackets:
        h = relay.refine_half_period(flow, a, b)
        cand = relay.symmetric_candidate(flow, h)
        # the second half is the first with every sign flipped: one check serves both
        first = check_segments(flow, cand[0][:1], cand[1][:1], cand[2][:1])
        checks = first * 2
        if first[0].admissible:
            found.append(build_orbit(chain, forcing, flow, mode, *cand, checks, "closed form"))
            if not every:
                break
        else:
            rejected.append((h, cand, checks))
    for h, cand, checks in rejected:
        extra = sum(len(ch.crossings) for ch in checks)
        failure = ""
        if (every or not found) and not any(ch.undecided for ch in checks) \
                and 2 + extra <= MAX_SWITCHES:
            more = _refine_with_more_switches(flow, cand, checks)
            if not isinstance(more, str):
                found.append(build_orbit(chain, forcing, flow, mode, *more, "shooting"))
                continue
            failure = f" ({more})"
        if any(ch.undecided for ch in checks):
            why = "the tip velocity touches zero inside the half period (grazing)"
        elif min(min(ch.departure, ch.arrival) for ch in checks) <= 0:
            why = ("the switches are not transversal (the tip velocity leaves or reaches "
                   "v_n = 0 on the wrong side)")
        else:
            why = (f"the tip velocity changes sign {extra // 2} more times per half period"
                   + ("" if 2 + extra <= MAX_SWITCHES else
                      f" (more than {MAX_SWITCHES} switches: not refined)")
                   + ", and no cycle with those extra switches was found" + failure)
        reasons.append(f"h = {h:.6g}: {why}")
    if not brackets:
        reasons.append(f"v_n(z0(h)) has no root for the half period h in "
                       f"[{lo:.6g}, {hi:.6g}] (no symmetric two-switch candidate)")
    return found, reasons


def _continued_in_eps(chain, forcing, mode):
    """Mode ``mode``'s two-switch cycle for ``x0 < 0``, continued in ``eps``.

    It starts where the averaged cycle is a good start -- ``q~_k =``
    :data:`HOMOTOPY_Q_TILDE`, just above the existence threshold ``q~ = 2`` -- and
    steps ``eps`` geometrically (:data:`HOMOTOPY_STEPS` steps) up to ``forcing.eps``,
    each shooting started on the last.  Returns ``(states, durations)``; raises
    :class:`~saf_core.orbits.shooting.ShootingError` if a step fails."""
    k = mode - 1
    q = chain.q_tilde(forcing.eps)[k]
    eps_from = forcing.eps * HOMOTOPY_Q_TILDE / q
    if not eps_from < forcing.eps:
        raise shooting.ShootingError(f"q~_{mode} = {q:.6g} is not above {HOMOTOPY_Q_TILDE}")
    Z = tau = None
    for eps in np.geomspace(eps_from, forcing.eps, HOMOTOPY_STEPS + 1):
        step = type(forcing)(float(eps), forcing.x0)
        flow = Flow.of(chain, step)
        if Z is None:
            A = axial_amplitudes(chain, step)[k]
            Z, tau, _ = shooting.heaviside_start(flow, chain, step, mode, A)
        Z, tau, _ = shooting.solve(flow, list(Z), list(tau), [1, 0])
    return list(Z), list(tau)


def _heaviside_orbits(chain, forcing, flow, mode, start=None):
    k = mode - 1
    T_guess = 2 * np.pi / chain.omega[k]
    if start is None:
        A = axial_amplitudes(chain, forcing)[k]
        if not np.isfinite(A):
            q = chain.q_tilde(forcing.eps)[k]
            if forcing.x0 > 0:
                need = "1 < q~ < 2 for x0 > 0"
                hint = ": pass `start`"
            else:
                need = "q~ > 2 for x0 < 0"
                hint = ("; `start` cannot help: these cycles are unstable (eqs. 13-14), no "
                        "run settles on one")
            return [], [f"first-order averaging has no mode-{mode} cycle to start from "
                        f"(q~_{mode} = {q:.6g}; eq. 18 needs {need}){hint}"]
        cand = shooting.heaviside_start(flow, chain, forcing, mode, A)
    else:
        try:
            cand = shooting.start_from_run(flow, chain, forcing, start, T_guess)
        except shooting.ShootingError as exc:
            return [], [str(exc)]
    try:
        Z, tau, _ = shooting.solve(flow, *cand)
    except shooting.ShootingError as exc:
        if start is not None:
            return [], [f"shooting from the simulated run failed: {exc}"]
        if forcing.x0 < 0:
            # the averaged cycle is unstable (eqs. 13-14 with delta^ < 0): no run settles
            # on it, but it continues from a weaker forcing where averaging is closer
            try:
                Z, tau = _continued_in_eps(chain, forcing, mode)
            except shooting.ShootingError as exc2:
                return [], [f"shooting from the averaged cycle failed ({exc}), and along "
                            f"a continuation in eps from q~_{mode} = {HOMOTOPY_Q_TILDE} too "
                            f"({exc2})"]
            cand = (Z, tau, [1, 0])
        else:
            # the averaged cycle is too rough a start: let the exact flow settle from it
            try:
                cand = shooting.start_from_run(flow, chain, forcing, cand[0][0], T_guess,
                                               periods=RUN_PERIODS)
                Z, tau, _ = shooting.solve(flow, *cand)
            except shooting.ShootingError as exc2:
                return [], [f"shooting from the averaged cycle failed ({exc}), and from a "
                            f"run started on it too ({exc2})"]
    cand = (list(Z), list(tau), cand[2])
    period = float(np.sum(tau))
    if abs(period / T_guess - 1) > PERIOD_RTOL:
        return [], [f"shooting converged to an orbit of period {period:.6g}, not near "
                    f"2 pi/omega_{mode} = {T_guess:.6g}"]
    checks = check_segments(flow, *cand)
    if all(ch.admissible for ch in checks):
        return [build_orbit(chain, forcing, flow, mode, *cand, checks, "shooting")], []
    more = _refine_with_more_switches(flow, cand, checks)
    if not isinstance(more, str):
        return [build_orbit(chain, forcing, flow, mode, *more, "shooting")], []
    return [], ["the two-switch orbit crosses x_n = -x0 more often and no orbit with "
                f"those extra switches was found ({more})"]


def _nearest(orbits, chain, mode):
    target = 2 * np.pi / chain.omega[mode - 1]
    return min(orbits, key=lambda o: abs(np.log(o.period / target)))


@single_threaded_blas()
def periodic_orbit(chain: Chain, forcing, mode: int = 1, *, start=None) -> PeriodicOrbit:
    """The exact limit cycle of mode ``mode`` and its Floquet multipliers.

    Parameters
    ----------
    chain : Chain
    forcing : SignForcing or HeavisideForcing
    mode : int
        1-based mode whose single-mode cycle (eqs. 6-7, eq. 18) is continued.
    start : array_like (2n,), optional
        Heaviside forcing: a state ``(x, v)`` to simulate from; the last period of the
        run starts the shooting (instead of the averaged cycle).  Only a stable cycle
        can be found this way.

    Notes
    -----
    Heaviside forcing with ``x0 < 0`` (the force acts only for ``x_n > |x0|``): by
    eq. 18 a mode-``k`` cycle needs ``q~_k > 2`` and is then unstable (eqs. 13-14).
    Where the averaged cycle is too rough a start for Newton's method (strong forcing,
    ``q~_k`` well above 2) the cycle is continued in ``eps`` from ``q~_k =``
    :data:`HOMOTOPY_Q_TILDE`.

    Returns
    -------
    PeriodicOrbit
        Relay: among the admissible orbits with half period between the neighbouring
        modes' (:func:`periodic_orbits` lists them all) the one whose period is nearest
        ``2 pi / omega_k``.

    Raises
    ------
    NoOrbitError
        (a ``ValueError``) when no admissible orbit near mode ``mode`` exists or was
        found; the message names why (no root, extra crossings, grazing, no averaged
        start).

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain([1, 0.0575335834], [1, 0.2], beta=0.02)       # q = 2.31
    >>> orb = saf.periodic_orbit(ch, saf.SignForcing(0.02), mode=1)
    >>> orb.stable, round(orb.max_multiplier, 3)
    (False, 1.365)
    """
    check_chain_forcing(chain, forcing)
    mode = check_mode(chain, mode)
    _check_forcing_supported(forcing)
    flow = Flow.of(chain, forcing)
    if isinstance(forcing, SignForcing):
        if start is not None:
            raise ValueError("`start` is used for the Heaviside forcing only (the relay "
                             "cycles are found from their closed form)")
        found, reasons = _relay_orbits(chain, forcing, flow, mode)
    else:
        if start is not None:
            start = np.asarray(start, dtype=float)
            if start.shape != (2 * chain.n,) or not np.all(np.isfinite(start)):
                raise ValueError(f"`start` must be a finite state (x, v) of shape ({2 * chain.n},)")
        found, reasons = _heaviside_orbits(chain, forcing, flow, mode, start)
    if not found:
        raise NoOrbitError(f"no admissible periodic orbit near mode {mode}: "
                           + "; ".join(reasons))
    return _nearest(found, chain, mode)


@dataclass(frozen=True, eq=False)
class PeriodicOrbits:
    """Every admissible orbit found, per mode (:func:`periodic_orbits`).

    ``orbits``: all of them; ``reasons``: per mode without an orbit, why.
    """

    orbits: tuple
    reasons: dict

    def by_mode(self, mode: int) -> list:
        return [o for o in self.orbits if o.mode == mode]

    def to_frame(self):
        """One row per orbit: mode, period, switches, stability, leading multiplier."""
        import pandas as pd

        rows = [{"mode": o.mode, "period": o.period, "n_switches": o.n_switches,
                 "stable": o.stable, "max_multiplier": o.max_multiplier,
                 "multiplier_kind": floquet.crossing_kind(o.multipliers),
                 "grazing_margin": o.grazing_margin, "method": o.method}
                for o in self.orbits]
        return pd.DataFrame(rows, columns=["mode", "period", "n_switches", "stable",
                                           "max_multiplier", "multiplier_kind",
                                           "grazing_margin", "method"])


@single_threaded_blas()
def periodic_orbits(chain: Chain, forcing) -> PeriodicOrbits:
    """Every admissible orbit per mode: all admissible roots of the relay's half-period
    equation in each mode's window (and their multi-switch refinements), or the
    Heaviside cycle continued from each mode's averaged cycle.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain([1, 0.05], [1, 0.79], beta=0.02)
    >>> found = saf.periodic_orbits(ch, saf.SignForcing(0.02))
    >>> found.to_frame()["mode"].tolist()
    [1, 2]
    """
    check_chain_forcing(chain, forcing)
    _check_forcing_supported(forcing)
    flow = Flow.of(chain, forcing)
    orbits, reasons = [], {}
    for mode in range(1, chain.n + 1):
        if isinstance(forcing, SignForcing):
            found, why = _relay_orbits(chain, forcing, flow, mode, every=True)
        else:
            found, why = _heaviside_orbits(chain, forcing, flow, mode)
        found.sort(key=lambda o: o.period)
        orbits += found
        if not found:
            reasons[mode] = "; ".join(why)
    return PeriodicOrbits(tuple(orbits), reasons)


@single_threaded_blas()
def exact_stability_code(chain: Chain, forcing) -> str:
    """Table 1's letters from the exact multipliers: per mode ``S`` (its cycle is stable),
    ``U`` (unstable) or ``N`` (:data:`NO_CYCLE`: no admissible cycle near that mode was
    found -- :func:`periodic_orbit` says why).

    Examples
    --------
    The chain of ``design_for_q([1.067, 0.422], beta=0.02)``: Table 1 says ``SSU``, but
    with ``omega_3/omega_2 = 1.10`` the mode-3 cycle does not exist at this damping:

    >>> import saf_core as saf
    >>> ch = saf.Chain([1.0, 2.1209271638258964, 0.11968222857311243],
    ...                [1.0, 1.361685745523224, 0.29716585256607686], beta=0.02)
    >>> saf.exact_stability_code(ch, saf.SignForcing(0.02)), saf.stability_code(ch, saf.SignForcing(0.02))
    ('SSN', 'SSU')
    """
    check_chain_forcing(chain, forcing)
    letters = []
    for mode in range(1, chain.n + 1):
        try:
            letters.append("S" if periodic_orbit(chain, forcing, mode).stable else "U")
        except NoOrbitError:
            letters.append(NO_CYCLE)
    return "".join(letters)
