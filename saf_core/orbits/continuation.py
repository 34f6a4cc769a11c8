"""Continuation of exact cycles in a parameter, and where they lose stability.

A branch follows one mode's cycle as ``beta``, ``eps``, ``x0`` or a designed ratio
(``q1, q2, ...`` through :func:`saf_core.design_for_q`, ``q_tilde1, ...`` through
:func:`saf_core.design_for_q_tilde`) moves.  Each step is a natural-parameter step:
the orbit at the new value is found by Newton's method on the shooting equations
(:mod:`.shooting`) from the previous orbit -- the switch sequence is kept, so the
branch is smooth.  Step control halves the step when Newton fails or the leading
multiplier moves by more than :data:`MAX_MULTIPLIER_JUMP`, and lengthens it by 1.5
after an easy step.

*Stability changes.*  Where the leading multiplier modulus crosses 1 between two
accepted points, the crossing is located by Brent's method on ``log max|mu|(p)`` to
``tol`` (1e-8 by default) in the parameter, every evaluation warm-started from the
nearest computed orbit; its kind (``+1``, ``-1`` or a complex pair) is read off the
critical multiplier there (:func:`saf_core.orbits.floquet.crossing_kind`).

*Non-smooth events.*  With the switch sequence fixed, Newton's method converges also
beyond a grazing point, to a chain of segments that crosses the surface where it
should not.  Every accepted orbit is therefore checked for admissibility
(:mod:`.events`); when a step lands on an inadmissible one, the grazing point is
located by bisection and reported (an ``event``), and the branch is restarted there
from scratch -- the orbit found then may switch a different number of times, which is
reported too.  Nothing is stepped across silently.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from ..model.checks import check_chain_forcing
from .._util.validation import as_finite_scalar, as_int, as_positive_scalar
from .._util.threads import single_threaded_blas
from ..model.chain import Chain
from ..model.forcing import HeavisideForcing, SignForcing
from . import floquet, relay, shooting
from .flow import Flow
from .orbit import NoOrbitError, PeriodicOrbit, build_orbit, check_mode, check_segments, periodic_orbit

#: Largest change of the leading ``|mu|`` accepted in one continuation step.
MAX_MULTIPLIER_JUMP = 0.05
#: Default tolerance (absolute, in the parameter) of located stability changes.
THRESHOLD_TOL = 1e-8
DEFAULT_POINTS = 50
#: Relative window around the previous half period searched for the next closed-form root.
WARM_WINDOW = 0.05


class _Inadmissible(Exception):
    """The warm-started orbit crosses the surface where it should not (grazing passed)."""


@dataclass(frozen=True)
class StabilityChange:
    """A located change of stability on a branch.

    Attributes
    ----------
    parameter : str
    value : float
        Where the leading multiplier modulus is 1 (to ``tol``).
    kind : str
        ``"+1"``, ``"-1"`` or ``"complex pair"`` (torus / Neimark-Sacker).
    angle : float
        Argument of the critical multiplier (rad); ``theta/(2 pi)`` is the rotation
        number a torus born there starts with.
    stable_below : bool
        The cycle is stable for parameter values below ``value``.
    multipliers : ndarray
        Non-trivial multipliers at ``value``.
    """

    parameter: str
    value: float
    kind: str
    angle: float
    stable_below: bool
    multipliers: np.ndarray


@dataclass(frozen=True, eq=False)
class OrbitBranch:
    """A continued branch of one mode's cycle (:func:`continue_orbit`).

    ``values``/``orbits``: the accepted points; ``changes``: located stability changes;
    ``events``: grazing points and changes of the number of switches, as text with the
    parameter value; ``stopped``: why the branch ended before ``to`` (``""`` if it
    reached it).
    """

    parameter: str
    mode: int
    values: np.ndarray
    orbits: tuple
    changes: tuple
    events: tuple
    stopped: str

    @property
    def max_multiplier(self) -> np.ndarray:
        return np.array([o.max_multiplier for o in self.orbits])

    def to_frame(self):
        """One row per point: parameter, period, switches, stable, leading ``|mu|``, kind."""
        import pandas as pd

        return pd.DataFrame({
            self.parameter: self.values,
            "period": [o.period for o in self.orbits],
            "n_switches": [o.n_switches for o in self.orbits],
            "stable": [o.stable for o in self.orbits],
            "max_multiplier": self.max_multiplier,
            "leading_kind": [floquet.crossing_kind(o.multipliers) for o in self.orbits],
            "grazing_margin": [o.grazing_margin for o in self.orbits]})


def _designed(chain, kind, parameter):
    design = chain._design
    if design is None or design[0] != kind:
        maker = "design_for_q" if kind == "q" else "design_for_q_tilde"
        raise ValueError(f"`parameter` {parameter!r} needs a chain made by saf_core.{maker} "
                         "(this chain has no such design record)")
    return design


def family(chain: Chain, forcing, parameter: str, design: dict | None = None):
    """``(p0, build)``: the parameter's value at ``(chain, forcing)`` and
    ``build(p) -> (chain, forcing)`` with the parameter set to ``p``."""
    from ..design.targets import design_for_q, design_for_q_tilde

    if not isinstance(parameter, str):
        raise TypeError(f"`parameter` must be a string, got {type(parameter).__name__}")
    design = dict(design or {})
    relay = isinstance(forcing, SignForcing)
    if parameter == "beta":
        return chain.beta, lambda p: (Chain(chain.masses, chain.stiffnesses, beta=p), forcing)
    if parameter == "eps":
        if relay:
            return forcing.eps, lambda p: (chain, SignForcing(p))
        return forcing.eps, lambda p: (chain, HeavisideForcing(p, forcing.x0))
    if parameter == "x0":
        if relay:
            raise ValueError("`parameter` 'x0' applies to the Heaviside forcing only")
        return forcing.x0, lambda p: (chain, HeavisideForcing(forcing.eps, p))
    names_q = {f"q{j}": j for j in range(1, chain.n)}
    if chain.n == 2:
        names_q["q"] = 1
    if parameter in names_q:
        targets = np.array(_designed(chain, "q", parameter)[1], dtype=float)
        j = names_q[parameter] - 1

        def build_q(p):
            t = targets.copy()
            t[j] = p
            return design_for_q(t.tolist(), beta=chain.beta, **design), forcing
        return float(targets[j]), build_q
    names_qt = {f"q_tilde{j}": j for j in range(1, chain.n + 1)}
    if parameter in names_qt:
        if relay:
            raise ValueError(f"`parameter` {parameter!r} applies to the Heaviside forcing only")
        rec = _designed(chain, "q_tilde", parameter)
        if rec[2] != forcing.eps:
            raise ValueError(f"`parameter` {parameter!r}: the chain was designed at eps = "
                             f"{rec[2]}, the forcing has eps = {forcing.eps}")
        targets = np.array(rec[1], dtype=float)
        j = names_qt[parameter] - 1
        if not np.isfinite(targets[j]):
            raise ValueError(f"`parameter` {parameter!r} is a free entry of the design")

        def build_qt(p):
            t = [None if not np.isfinite(v) else float(v) for v in targets]
            t[j] = p
            return design_for_q_tilde(t, eps=forcing.eps, beta=chain.beta, **design), forcing
        return float(targets[j]), build_qt
    known = ["beta", "eps"] + ([] if relay else ["x0"]) + list(names_q) + \
        ([] if relay else list(names_qt))
    raise ValueError(f"`parameter` must be one of {known}, got {parameter!r}")


def _warm(chain, forcing, mode, prev: PeriodicOrbit) -> PeriodicOrbit:
    """The orbit at ``(chain, forcing)`` by Newton from ``prev``'s switch sequence."""
    flow = Flow.of(chain, forcing)
    if prev.method == "closed form":
        h = prev._taus[0]
        near = relay.half_period_brackets(flow, h * (1 - WARM_WINDOW), h * (1 + WARM_WINDOW))
        if near:
            a, b = min(near, key=lambda ab: abs(ab[0] + ab[1] - 2 * h))
            cand = relay.symmetric_candidate(flow, relay.refine_half_period(flow, a, b))
            first = check_segments(flow, cand[0][:1], cand[1][:1], cand[2][:1])
            if not first[0].admissible:
                raise _Inadmissible()
            return build_orbit(chain, forcing, flow, mode, *cand, first * 2, "closed form")
    states = np.array(prev._states)
    if isinstance(forcing, SignForcing) and prev.forcing.eps != forcing.eps:
        states = states * (forcing.eps / prev.forcing.eps)       # relay homogeneity
    if isinstance(forcing, HeavisideForcing) and prev.forcing.x0 != forcing.x0:
        states = states * (forcing.x0 / prev.forcing.x0)         # x0 sets the scale
    regions = list(prev._regions)
    Z, tau, _ = shooting.solve(flow, list(states), list(prev._taus), regions)
    checks = check_segments(flow, list(Z), list(tau), regions)
    if not all(ch.admissible for ch in checks):
        raise _Inadmissible()
    return build_orbit(chain, forcing, flow, mode, list(Z), list(tau), regions, checks,
                  prev.method if prev.n_switches == 2 else "shooting")


def _rho(orbit) -> float:
    return math.log(orbit.max_multiplier)


class _Solver:
    """Orbits along a family, warm-started from the nearest orbit computed so far."""

    def __init__(self, build, mode):
        self.build, self.mode = build, mode
        self.known: list[tuple[float, PeriodicOrbit]] = []

    def add(self, p, orbit):
        self.known.append((p, orbit))

    def __call__(self, p, fresh=False) -> PeriodicOrbit:
        for q, orbit in self.known:
            if q == p:
                return orbit
        chain, forcing = self.build(p)
        if fresh or not self.known:
            orbit = periodic_orbit(chain, forcing, self.mode)
        else:
            _, near = min(self.known, key=lambda item: abs(item[0] - p))
            orbit = _warm(chain, forcing, self.mode, near)
        self.add(p, orbit)
        return orbit


def _locate(solver, parameter, a, b, tol) -> StabilityChange:
    """Brent's method on ``log max|mu|`` between the orbits at ``a`` and ``b``."""
    value = optimize.brentq(lambda p: _rho(solver(p)), a, b, xtol=tol / 4, rtol=4 * np.finfo(float).eps,
                            maxiter=100)
    orbit = solver(value)
    lead = orbit.multipliers[0]
    below = solver(min(a, b))
    return StabilityChange(parameter=parameter, value=float(value),
                           kind=floquet.crossing_kind(orbit.multipliers),
                           angle=float(abs(np.angle(lead))), stable_below=bool(below.stable),
                           multipliers=orbit.multipliers.copy())


def _locate_grazing(solver, a, b, tol):
    """Bisection between an admissible orbit at ``a`` and an inadmissible one at ``b``."""
    for _ in range(200):
        if abs(b - a) <= tol:
            break
        mid = 0.5 * (a + b)
        try:
            solver(mid)
            a = mid
        except (_Inadmissible, shooting.ShootingError):
            b = mid
    return a, b


@single_threaded_blas()
def continue_orbit(chain: Chain, forcing, mode: int = 1, *, parameter: str, to: float,
                   n_points: int = DEFAULT_POINTS, max_step: float | None = None,
                   tol: float = THRESHOLD_TOL, design: dict | None = None) -> OrbitBranch:
    """Follow mode ``mode``'s exact cycle from the parameter's present value to ``to``.

    Parameters
    ----------
    chain, forcing, mode
        The start (see :func:`saf_core.periodic_orbit`).
    parameter : str
        ``"beta"``, ``"eps"``, ``"x0"`` (Heaviside), ``"q1"``, ``"q2"``... (``"q"`` for
        2 DOF; the chain must come from :func:`saf_core.design_for_q`) or
        ``"q_tilde1"``... (a chain from :func:`saf_core.design_for_q_tilde`).
    to : float
        Where the branch should end.
    n_points : int
        The first step is ``(to - p0)/n_points``; steps adapt from there.
    max_step : float, optional
        Largest step (default ``2 |to - p0| / n_points``).
    tol : float
        Absolute tolerance of located stability changes and grazing points.
    design : dict, optional
        Keyword arguments of the designer for ``q``/``q_tilde`` parameters.

    Returns
    -------
    OrbitBranch

    Examples
    --------
    The 2-DOF chain designed for ``q = 2.0247`` loses its mode-1 cycle as the damping
    falls below 0.02:

    >>> import saf_core as saf
    >>> ch = saf.Chain([1.0, 0.05685232], [1.0, 0.28612391], beta=0.03)
    >>> br = saf.continue_orbit(ch, saf.SignForcing(0.02), 1, parameter="beta", to=0.01,
    ...                         n_points=10)
    >>> [(round(c.value, 5), c.kind, c.stable_below) for c in br.changes]
    [(0.02, 'complex pair', False)]
    """
    check_chain_forcing(chain, forcing)
    mode = check_mode(chain, mode)
    p0, build = family(chain, forcing, parameter, design)
    to = as_finite_scalar(to, "to")
    n_points = as_int(n_points, "n_points", minimum=1, maximum=1_000_000)
    tol = as_positive_scalar(tol, "tol")
    if to == p0:
        raise ValueError(f"`to` must differ from the present {parameter} = {p0}")
    span = to - p0
    direction = 1.0 if span > 0 else -1.0
    max_step = abs(2 * span / n_points) if max_step is None else as_positive_scalar(max_step, "max_step")
    min_step = max(abs(span) * 1e-9, tol)
    solver = _Solver(build, mode)
    orbit = periodic_orbit(chain, forcing, mode)
    solver.add(p0, orbit)
    values, orbits, changes, events = [p0], [orbit], [], []
    p, step, stopped = p0, abs(span) / n_points, ""
    while direction * (to - p) > 0:
        p_try = p + direction * min(step, abs(to - p))
        try:
            new = _warm(*build(p_try), mode, orbit)
        except _Inadmissible:
            if step > min_step * 4:
                step /= 2
                continue
            a, b = _locate_grazing(solver, p, p_try, tol)
            events.append(f"grazing at {parameter} = {a:.10g} (switches per period "
                          f"{orbit.n_switches} before it)")
            try:
                new = solver(b, fresh=True)
            except (NoOrbitError, shooting.ShootingError) as exc:
                stopped = f"no orbit beyond the grazing point {parameter} = {b:.10g}: {exc}"
                break
            if new.n_switches != orbit.n_switches:
                events.append(f"switches per period {orbit.n_switches} -> {new.n_switches} "
                              f"at {parameter} = {b:.10g}")
            p_try = b
        except (shooting.ShootingError, NoOrbitError, ValueError) as exc:
            if step > min_step:
                step /= 2
                continue
            stopped = f"no orbit beyond {parameter} = {p:.10g}: {exc}"
            break
        if abs(new.max_multiplier - orbit.max_multiplier) > MAX_MULTIPLIER_JUMP and step > min_step:
            step /= 2
            continue
        solver.add(p_try, new)
        if new.stable != orbit.stable:
            changes.append(_locate(solver, parameter, min(p, p_try), max(p, p_try), tol))
        values.append(p_try)
        orbits.append(new)
        p, orbit = p_try, new
        step = min(step * 1.5, max_step)
    return OrbitBranch(parameter=parameter, mode=mode, values=np.array(values),
                       orbits=tuple(orbits), changes=tuple(changes), events=tuple(events),
                       stopped=stopped)


@single_threaded_blas()
def exact_threshold(chain: Chain, forcing, mode: int = 1, *, parameter: str,
                    bracket=None, to: float | None = None, tol: float = THRESHOLD_TOL,
                    design: dict | None = None) -> StabilityChange:
    """Where mode ``mode``'s exact cycle changes stability as ``parameter`` moves.

    Give either ``bracket=(a, b)`` -- two parameter values at which the cycle's
    stability differs -- or ``to``: then the branch is continued from the present
    value (:func:`continue_orbit`) and its first stability change is returned.

    Returns
    -------
    StabilityChange
        ``.value`` is located to ``tol`` (absolute) by Brent's method on
        ``log max|mu|``.

    Raises
    ------
    ValueError
        When the stability at the two ends of ``bracket`` is the same, or the branch
        to ``to`` has no stability change (the message says what was found).

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain([1.0, 0.05685232], [1.0, 0.28612391], beta=0.02)   # q = 2.0247
    >>> at = saf.exact_threshold(ch, saf.SignForcing(0.02), 1, parameter="beta",
    ...                          bracket=(0.01, 0.03))
    >>> round(at.value, 5), at.kind, at.stable_below
    (0.02, 'complex pair', False)

    Through the designer (``parameter="q"``; each evaluation designs a chain)::

        ch = saf.design_for_q([2.0], beta=0.02)
        saf.exact_threshold(ch, saf.SignForcing(0.02), 1, parameter="q",
                            bracket=(2.0, 2.05)).value        # 2.0247
    """
    check_chain_forcing(chain, forcing)
    mode = check_mode(chain, mode)
    tol = as_positive_scalar(tol, "tol")
    if (bracket is None) == (to is None):
        raise ValueError("give exactly one of `bracket` and `to`")
    if to is not None:
        branch = continue_orbit(chain, forcing, mode, parameter=parameter, to=to, tol=tol,
                                design=design)
        if not branch.changes:
            raise ValueError(f"`to`: mode {mode}'s cycle keeps its stability "
                             f"({'stable' if branch.orbits[0].stable else 'unstable'}) from "
                             f"{parameter} = {branch.values[0]:.10g} to {branch.values[-1]:.10g}"
                             + (f" ({branch.stopped})" if branch.stopped else ""))
        return branch.changes[0]
    try:
        a, b = (as_finite_scalar(v, "bracket") for v in bracket)
    except TypeError:
        raise TypeError("`bracket` must be a pair of numbers (a, b)") from None
    if a == b:
        raise ValueError("`bracket` must hold two different values")
    a, b = min(a, b), max(a, b)
    _, build = family(chain, forcing, parameter, design)
    solver = _Solver(build, mode)
    try:
        lo, hi = solver(a, fresh=True), solver(b, fresh=True)
    except NoOrbitError as exc:
        raise ValueError(f"`bracket`: {exc}") from None
    if lo.stable == hi.stable:
        raise ValueError(f"`bracket`: mode {mode}'s cycle is {'stable' if lo.stable else 'unstable'}"
                         f" at both {parameter} = {a:.10g} (max|mu| = {lo.max_multiplier:.6g}) "
                         f"and {b:.10g} (max|mu| = {hi.max_multiplier:.6g})")
    return _locate(solver, parameter, a, b, tol)
