"""Inverse design: a physical chain for prescribed ``q`` or ``q~`` values.

The stability results of the paper are stated in the modal ratios ``q_j`` (defined
after eq. 5, generalised to ``q_ij`` in eqs. 6-7 and Table 1) for sign forcing and
``q~_i`` (Table 3) for Heaviside forcing, not in masses and stiffnesses.  To simulate
a point of Figs. 2, 6, 8 or 9 one needs a chain that realises it.  Such a chain is
far from unique: ``q`` does not change when all masses or all stiffnesses are
scaled, and ``n - 1`` targets leave ``n - 1`` further directions free.  This module
picks, among the chains that hit the targets, the *least skewed* admissible one.

Admissible means

* every ratio ``m_i/m_1`` and ``k_i/k_1`` lies in ``[1/ratio_bound, ratio_bound]``;
* the frequency ratios keep the margin ``resonance_tol`` from the integers of
  ``harmonics`` (odd: the square-wave sign forcing has odd harmonics; all: the offset
  ``x0`` gives the Heaviside force even ones).  By default the widest margin of
  ``PREFERRED_RESONANCE_MARGINS`` that admits a chain is used (20 % from every
  integer down to 2 %, then 2 % from odd integers);
* with ``screen="prefer"`` (the default) or ``"require"``, also no mode pair inside
  its locking width (the *screen*,
  :func:`saf_core.resonant.locking_screen`): near a ratio ``r omega_j ~ p omega_i``
  (1:1, 2:1, 3:1, 3:2) two modes can phase-lock, and the stability letters of the
  paper's independent-phase averaging (eqs. 6-8, Table 1; Tables 3-4) then no longer
  hold.  The screen solves the resonant slow flow of every pair near such a ratio at
  the candidate's own detuning, under the design's forcing, and admits the candidate
  when it gives the paper's letters for every pair and no three modes lock as a group.
  Sign forcing is screened at ``eps = SCREEN_SIGN_EPS``: the resonant flow scales with
  ``eps`` (amplitudes proportional to it, rates unchanged), so the verdict holds for
  every ``eps``.  Heaviside forcing is screened at the design's ``eps`` and a positive
  offset ``x0`` (only its sign matters: ``x0`` and the amplitudes scale together), or at
  the ``x0`` given.  With the screen on, the margin becomes a *preference* layered over
  it: after the preferred margins, a last tier with no margin at all
  (``SCREENED_LAST_MARGIN``) leaves the decision to the screen.  When even that finds
  no clear chain, ``"prefer"`` returns the chain of ``"off"`` and warns
  (``AveragingValidityWarning``); ``"require"`` raises :class:`DesignError`;
* every mode lightly damped, ``beta*omega_i/2 <= LIGHT_DAMPING_LIMIT`` (the
  assumption behind the averaging of eq. 2), so :class:`~saf_core.chain.Chain`
  issues no warning.  Scaling all masses lowers every frequency and changes neither
  ``q`` nor ``q~``, so by default ``m_1 = 1`` is raised when this needs it; with an
  explicit ``mass_scale`` (or ``omega1``) it becomes a constraint on the design;
* for :func:`design_for_q_tilde`, every entry left free stays at most ``free_max``.

*Least skewed* means the smallest Euclidean norm of the log ratios
``log(m_i/m_1)``, ``log(k_i/k_1)`` (``i >= 2``) -- the uniform chain scores 0.
The optimum often lies on a constraint, typically a frequency ratio exactly
``resonance_tol`` away from a resonant integer.  With the screen on, a candidate
that keeps the margin is the one ``"off"`` returns; the screen only rejects it when a
pair lies inside its locking width, so every ``"off"`` design that passes is kept
bitwise.

``screen="off"`` is the designer before the screen, bitwise (the margin is the only
resonance rule, down to 2 % from odd integers); the book keeps it where a chapter
studies what that designer returned (chapter 7's longer chains, on which the
independent-phase criterion is put to the test) and where only the averaged flow is
drawn, which depends on the chain only through ``q`` or ``q~`` (the slider frames).

Method: targets and constraints are expressed in log parameters, where ``q`` and
``q~`` depend smoothly on the parameters through the eigenvalues and the tip
entries of the modes (analytic eigen-derivatives).  A deterministic multi-start
bounded least-squares search finds points of the solution manifold; each is then
polished by SLSQP, minimising the skew along the manifold while keeping every
frequency ratio inside the resonance-free band it started in; a final minimum-norm
Newton step brings the targets to machine precision.  The least skewed candidate
that passes an explicit check on the finished :class:`Chain` is returned.  The
screen costs one locked-state search per examined pair (measured 2026-12-17, kernels
compiled: 0.16-0.33 s of CPU per screened 3-DOF chain under sign forcing and 0.5-0.6 s
per 4-DOF chain under Heaviside forcing, about half a design), so it runs last, on the
least skewed candidates first, and stops at the first clear one.
"""
from __future__ import annotations

import collections
import functools
import heapq
import inspect
import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from . import (_bessel_average, _design_kernel, _disk_cache, _modal, _phase_average,
               _resonant_kernel, _validation, axial, chain as _chain_module,
               forcing as _forcing_module, resonant, slowflow)
from ._validation import (as_choice, as_finite_scalar, as_int, as_positive_scalar,
                          as_positive_vector, as_scalar_in, as_seed)
from ._modal import stiffness_matrix
from .chain import LIGHT_DAMPING_LIMIT, AveragingValidityWarning, Chain
from .forcing import HeavisideForcing, SignForcing

#: Default bound on every mass ratio ``m_i/m_1`` and stiffness ratio ``k_i/k_1``.
DEFAULT_RATIO_BOUND = 1e3
#: Default relative distance a frequency ratio must keep from every odd integer.
DEFAULT_RESONANCE_TOL = 0.02
#: ``(margin, harmonics)`` tried in turn when ``resonance_tol`` is left at ``None``: the
#: first that admits a chain wins.  Wide margins come first because a chain far from
#: every integer ratio needs no help from the screen; the last entry (2 % from odd
#: integers) was the hard minimum before the locking-width screen replaced it as the
#: admissibility rule.  With the screen on, ``SCREENED_LAST_MARGIN`` follows.
PREFERRED_RESONANCE_MARGINS = ((0.2, "all"), (0.15, "all"), (0.1, "all"), (0.05, "all"),
                               (DEFAULT_RESONANCE_TOL, "all"), (DEFAULT_RESONANCE_TOL, "odd"))
#: Margin of the tier that follows ``PREFERRED_RESONANCE_MARGINS`` when the locking-width
#: screen is on: none, so that the screen alone decides.
SCREENED_LAST_MARGIN = 0.0
#: ``eps`` of the sign forcing under which :func:`design_for_q` screens a candidate.  The
#: verdict is the same for every ``eps`` (the resonant flow scales with it, see
#: :func:`saf_core.resonant.locking_screen`), so the design needs none.
SCREEN_SIGN_EPS = 1.0
#: Offset ``x0`` of the Heaviside screen when :func:`design_for_q_tilde` is given none:
#: positive, the paper's case (Appendix C); only its sign changes the verdict.
SCREEN_X0 = 1.0
#: Default cap on the ``q~`` entries left free in :func:`design_for_q_tilde`; a clear
#: margin below 1, where the trivial solution of that mode turns unstable (Table 3).
DEFAULT_FREE_MAX = 0.9
#: Relative accuracy to which the returned chain reproduces the targets.
TARGET_RTOL = 1e-10

# The disk cache of designs is keyed by the code that computes them (and the numerics below it).
_DESIGN_FINGERPRINT = _disk_cache.source_fingerprint(
    __file__, _design_kernel.__file__, _chain_module.__file__, _modal.__file__,
    _validation.__file__,
    *(module.__file__ for module in (resonant, _resonant_kernel, slowflow, _phase_average,
                                     _bessel_average, axial, _forcing_module)),
    np.__version__, scipy.__version__)

# Interior margin (in log units) kept from inequality boundaries during the polish,
# so that the final Newton correction and rounding cannot push a design across one.
_LOG_MARGIN = 1e-5


class DesignError(ValueError):
    """No admissible chain realises the requested ``q`` / ``q~`` targets."""


# ----------------------------------------------------------------------------
# modal data and its derivatives with respect to log parameters
# ----------------------------------------------------------------------------
#: Eigenvalues, tip entries and the Jacobian of their logs with respect to
#: ``[log m, log k]`` (compiled: the search evaluates it thousands of times per design).
_modal_log_derivatives = _design_kernel.modal_log_derivatives


# ----------------------------------------------------------------------------
# the generic constrained design problem
# ----------------------------------------------------------------------------
@dataclass
class _Problem:
    """Targets and constraints in the free log parameters ``u``.

    ``log_params = transform @ u`` gives ``[log m; log k]`` of a chain with unit
    scales; ``outputs = out_matrix @ [log lam; log tip] + out_offset`` are the log
    ``q`` (or log ``q~``) values; entries ``eq_idx`` must equal ``log_target`` and
    entries ``cap_idx`` must stay below ``log_cap``.  ``ratio_idx`` are the entries
    of ``u`` that are log mass/stiffness ratios (bounded, and penalised as skew).
    ``damping_row @ log lam + damping_offset`` is ``log omega_n`` of the final chain,
    kept below ``log_omega_max`` (infinite when the masses are scaled afterwards to
    make every mode lightly damped).
    """

    n: int
    transform: np.ndarray
    out_matrix: np.ndarray
    out_offset: np.ndarray
    eq_idx: np.ndarray
    log_target: np.ndarray
    cap_idx: np.ndarray
    log_cap: float
    ratio_idx: np.ndarray
    log_ratio_bound: float
    resonance_tol: float
    damping_row: np.ndarray
    damping_offset: float
    log_omega_max: float
    #: which frequency ratios count as resonant: odd integers (sign forcing, a square
    #: wave) or every integer (Heaviside forcing, whose offset makes the force asymmetric)
    harmonics: str = "odd"

    def __post_init__(self):
        self._cache_key = None
        self._ratios = None
        self._pairs = np.array([(i, j) for i in range(self.n) for j in range(i + 1, self.n)],
                               dtype=int).reshape(-1, 2)

    @property
    def dim(self) -> int:
        return self.transform.shape[1]

    def evaluate(self, u: np.ndarray):
        """``(log lam, outputs, d log lam/du, d outputs/du)``, cached for the last ``u``."""
        key = u.tobytes()
        if key != self._cache_key:
            lam, tip, D = _modal_log_derivatives(self.transform @ u)
            state = np.concatenate([np.log(lam), np.log(tip)])
            dstate = D @ self.transform
            outputs = self.out_matrix @ state + self.out_offset
            self._cached = (state[: self.n], outputs, dstate[: self.n], self.out_matrix @ dstate)
            self._cache_key = key
            self._ratios = None
        return self._cached

    # -- residuals ------------------------------------------------------------
    def target_residual(self, u):
        _, y, _, dy = self.evaluate(u)
        return y[self.eq_idx] - self.log_target, dy[self.eq_idx]

    def search_residual(self, u):
        """Target residual plus a hinge that pushes capped outputs below their cap."""
        r, J = self.target_residual(u)
        if self.cap_idx.size:
            _, y, _, dy = self.evaluate(u)
            excess = y[self.cap_idx] - (self.log_cap - 0.05)
            active = excess > 0
            r = np.concatenate([r, np.where(active, excess, 0.0)])
            J = np.vstack([J, dy[self.cap_idx] * active[:, None]])
        return r, J

    # -- admissibility bands for the frequency ratios -----------------------------
    def resonance_bands(self, u) -> np.ndarray:
        """Resonance-free band ``[lo, hi]`` (log ratio) holding, or nearest to, each pair."""
        loglam = self.evaluate(u)[0]
        tol = self.resonance_tol
        bands = np.empty((len(self._pairs), 2))
        for row, (i, j) in enumerate(self._pairs):
            ratio = math.exp(0.5 * (loglam[j] - loglam[i]))
            # Resonant integer just below: the nearest resonance-free band is the one
            # above it, even when the ratio sits inside the exclusion zone of either end.
            step = 2 if self.harmonics == "odd" else 1
            below = step * math.floor((ratio - 1) / step) + 1
            bands[row] = (math.log(below * (1 + tol)), math.log((below + step) * (1 - tol)))
        return bands

    def log_ratios(self, u):
        """Log frequency ratios of every mode pair and their derivatives, cached with
        :meth:`evaluate` (the polish asks for both several times per point)."""
        self.evaluate(u)
        if self._ratios is None:
            loglam, _, dloglam, _ = self._cached
            i, j = self._pairs.T
            self._ratios = 0.5 * (loglam[j] - loglam[i]), 0.5 * (dloglam[j] - dloglam[i])
        return self._ratios

    def margin_admits_some_chain(self) -> bool:
        """False when no ``n``-mode chain at all passes the resonance margin (then the
        search and polish of this margin can be skipped: they would find nothing)."""
        return _margin_witness(self.n, self.resonance_tol, self.harmonics) is not None


def _allowed_ratio_intervals(tol: float, harmonics: str, max_intervals: int = 8):
    """Closed intervals of log frequency ratio that keep the margin ``tol`` from the nearest
    resonant integer, the rule of :meth:`Chain.frequency_ratio_resonances`; None when there
    are more than ``max_intervals`` (or they never end)."""
    step = 2 if harmonics == "odd" else 1
    out = []
    for k in range(1, 10 ** 6, step):
        # ratios whose nearest resonant integer is k, and the part of them far enough from it
        lo, hi = (1.0 if k == 1 else k - step / 2), k + step / 2
        if tol * k >= step / 2:     # the exclusion zone covers the whole range, and all after
            break
        for a, b in ((lo, k * (1 - tol)), (k * (1 + tol), hi)):
            if a < b and b > 1.0:
                a, b = math.log(max(a, 1.0)), math.log(b)
                if out and out[-1][1] >= a:     # touching the previous one: merge
                    a = out.pop()[0]
                out.append((a, b))
        if len(out) > max_intervals:
            return None
    return out


@functools.lru_cache(maxsize=64)
def _margin_witness(n: int, tol: float, harmonics: str, max_modes: int = 6):
    """Log frequencies ``x`` (``x_1 = 0``) of a chain of ``n`` modes whose every ratio keeps
    the margin, in the closure of the admissible set; None when there is none; NaNs when
    this is not decided (see below).

    Each pair ``(i, j)`` must have ``x_j - x_i`` in one of a few intervals; for each choice
    of intervals these are difference constraints, feasible exactly when the constraint
    graph has no negative cycle (Floyd-Warshall).  With many intervals (small margins)
    or ``n > max_modes`` the search would be long and the answer is "not decided": the
    design then tries the margin, so the check only ever skips margins certain to fail.
    """
    if n < 2 or tol <= 0:
        return np.zeros(max(n, 1))
    intervals = _allowed_ratio_intervals(tol, harmonics)
    if intervals is None or n > max_modes:
        return np.full(n, np.nan)
    if not intervals:
        return None
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]

    def feasible(dist):
        d = dist.copy()
        for m in range(n):
            d = np.minimum(d, d[:, m:m + 1] + d[m:m + 1, :])
        return None if np.any(np.diag(d) < -1e-12) else d

    def search(depth, dist):
        if depth == len(pairs):
            return -dist[:, 0] + dist[0, 0]   # x_j = -shortest path j -> 0, with x_1 = 0
        i, j = pairs[depth]
        for lo, hi in intervals:
            d = dist.copy()
            d[i, j] = min(d[i, j], hi)        # x_j - x_i <= hi
            d[j, i] = min(d[j, i], -lo)       # x_i - x_j <= -lo
            d = feasible(d)
            if d is not None:
                found = search(depth + 1, d)
                if found is not None:
                    return found
        return None

    dist = np.full((n, n), np.inf)
    np.fill_diagonal(dist, 0.0)
    return search(0, dist)


def _newton_refine(problem: _Problem, u: np.ndarray, max_iter: int = 20) -> np.ndarray:
    """Minimum-norm Gauss-Newton on the targets alone: ``u <- u - pinv(J) r``."""
    for _ in range(max_iter):
        r, J = problem.target_residual(u)
        if np.max(np.abs(r), initial=0.0) < 1e-14:
            break
        u = u - np.linalg.lstsq(J, r, rcond=None)[0]
    return u


def _search(problem: _Problem, u0: np.ndarray) -> np.ndarray | None:
    """Bounded least squares from ``u0``; a point of the solution manifold or None."""
    lo = np.full(problem.dim, -np.inf)
    hi = np.full(problem.dim, np.inf)
    lo[problem.ratio_idx] = -problem.log_ratio_bound
    hi[problem.ratio_idx] = problem.log_ratio_bound
    u0 = np.clip(u0, lo + 1e-9, hi - 1e-9)
    try:
        with warnings.catch_warnings():
            # A wild trial step (the overall stiffness of q~ designs is unbounded) may
            # overflow; such a start simply fails.
            warnings.simplefilter("ignore", RuntimeWarning)
            res = scipy.optimize.least_squares(
                lambda u: problem.search_residual(u)[0], u0,
                jac=lambda u: problem.search_residual(u)[1], bounds=(lo, hi), method="trf",
                xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=100)
    except (ValueError, np.linalg.LinAlgError):
        return None
    if not np.all(np.isfinite(res.x)) or np.max(np.abs(res.fun), initial=0.0) > 1e-6:
        return None
    return res.x


def _polish(problem: _Problem, u: np.ndarray) -> np.ndarray:
    """Least skewed point of the manifold near ``u`` (SLSQP), staying resonance-free."""
    ridx = problem.ratio_idx
    bands = problem.resonance_bands(u)
    margin = _LOG_MARGIN
    cons = [{"type": "eq",
             "fun": lambda v: problem.target_residual(v)[0],
             "jac": lambda v: problem.target_residual(v)[1]}]
    if len(bands):
        cons.append({"type": "ineq",
                     "fun": lambda v: np.concatenate([problem.log_ratios(v)[0] - bands[:, 0],
                                                      bands[:, 1] - problem.log_ratios(v)[0]])
                     - margin,
                     "jac": lambda v: np.vstack([problem.log_ratios(v)[1],
                                                 -problem.log_ratios(v)[1]])})
    if np.isfinite(problem.log_omega_max):
        cons.append({"type": "ineq",
                     "fun": lambda v: np.atleast_1d(problem.log_omega_max - margin
                                                    - problem.damping_row @ problem.evaluate(v)[0]
                                                    - problem.damping_offset),
                     "jac": lambda v: -(problem.damping_row @ problem.evaluate(v)[2])[None, :]})
    if problem.cap_idx.size:
        cons.append({"type": "ineq",
                     "fun": lambda v: (problem.log_cap - margin
                                       - problem.evaluate(v)[1][problem.cap_idx]),
                     "jac": lambda v: -problem.evaluate(v)[3][problem.cap_idx]})
    bounds = [(-np.inf, np.inf)] * problem.dim
    for i in ridx:
        bounds[i] = (-problem.log_ratio_bound + margin, problem.log_ratio_bound - margin)

    def skew(v):
        return 0.5 * float(v[ridx] @ v[ridx])

    def skew_grad(v):
        g = np.zeros_like(v)
        g[ridx] = v[ridx]
        return g

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # SLSQP may probe extreme points; we check the result
        try:
            res = scipy.optimize.minimize(skew, u, jac=skew_grad, method="SLSQP",
                                          constraints=cons, bounds=bounds,
                                          options={"maxiter": 100, "ftol": 1e-10})
        except (ValueError, np.linalg.LinAlgError):  # a probe left the finite parameter range
            return u
    return res.x if np.all(np.isfinite(res.x)) else u


@dataclass
class _Candidate:
    skew: float
    chain: Chain | None
    reason: str | None


def _finish(problem: _Problem, u: np.ndarray, build, check_outputs) -> _Candidate:
    """Refine ``u``, build the chain and check every admissibility rule on it."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            u = _newton_refine(problem, u)
    except (ValueError, np.linalg.LinAlgError):
        u = np.full_like(u, np.nan)
    ratios = u[problem.ratio_idx]
    skew = float(np.linalg.norm(ratios))
    if not np.all(np.isfinite(u)):
        return _Candidate(np.inf, None, "search diverged")
    if np.max(np.abs(ratios), initial=0.0) > problem.log_ratio_bound + 1e-9:
        return _Candidate(skew, None, "mass/stiffness ratios out of bounds")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", AveragingValidityWarning)
            chain = build(u)
    except AveragingValidityWarning:
        return _Candidate(skew, None, "a mode is not lightly damped")
    except ValueError:
        return _Candidate(skew, None, "repeated natural frequencies")
    if chain.frequency_ratio_resonances(problem.resonance_tol, harmonics=problem.harmonics):
        return _Candidate(skew, None, "internal resonance")
    reason = check_outputs(chain)
    return _Candidate(skew, chain if reason is None else None, reason)


def _starts(problem: _Problem, n_starts: int, seed: int):
    """Deterministic start points: the uniform chain, then random log ratios of growing spread."""
    rng = np.random.default_rng(seed)
    yield np.zeros(problem.dim)
    spreads = (0.15, 0.3, 0.5)
    for s in range(n_starts - 1):
        u = np.zeros(problem.dim)
        u[problem.ratio_idx] = rng.uniform(-1, 1, problem.ratio_idx.size) \
            * spreads[s % len(spreads)] * problem.log_ratio_bound
        yield u


#: Points found by :func:`_search`, by the search problem and the start.  The search
#: ignores the resonance margin, and the default design retries the same starts under
#: each margin of ``PREFERRED_RESONANCE_MARGINS`` in turn: remembering them makes those
#: retries cost only the polish, with bitwise the same result.
_SEARCH_MEMO: collections.OrderedDict = collections.OrderedDict()
_SEARCH_MEMO_SIZE = 1024


def _search_signature(problem: _Problem) -> tuple:
    """Everything :func:`_search` reads from ``problem`` (not the margin or harmonics)."""
    arrays = (problem.transform, problem.out_matrix, problem.out_offset, problem.eq_idx,
              problem.log_target, problem.cap_idx, problem.ratio_idx)
    return (problem.n, problem.dim, problem.log_cap, problem.log_ratio_bound,
            *((a.dtype.str, a.shape, a.tobytes()) for a in arrays))


def _remembered(memo: collections.OrderedDict, size: int, key, compute):
    """``compute()``, remembered in ``memo`` under ``key``, keeping the last ``size``."""
    if key in memo:
        memo.move_to_end(key)
        return memo[key]
    value = memo[key] = compute()
    if len(memo) > size:
        memo.popitem(last=False)
    return value


def _search_once(problem: _Problem, u0: np.ndarray) -> np.ndarray | None:
    found = _search(problem, u0)
    if found is not None:
        found.setflags(write=False)   # shared by every later call with the same start
    return found


def _remembered_search(problem: _Problem, u0: np.ndarray) -> np.ndarray | None:
    return _remembered(_SEARCH_MEMO, _SEARCH_MEMO_SIZE,
                       (_search_signature(problem), u0.tobytes()),
                       lambda: _search_once(problem, u0))


#: Verdicts of the locking-width screen by chain and forcing: the default design meets
#: the same candidate again under several margins of ``PREFERRED_RESONANCE_MARGINS``.
_SCREEN_MEMO: collections.OrderedDict = collections.OrderedDict()
_SCREEN_MEMO_SIZE = 512


def _marked(chain: Chain, kind: str, targets, eps=None) -> Chain:
    """A copy of a candidate that reports its design targets, as the returned chain will
    (so that a target on a threshold of the paper is judged on it, not by rounding)."""
    return Chain(chain.masses, chain.stiffnesses, chain.beta)._designed_for(kind, targets, eps)


def _screened(chain: Chain, forcing):
    """:func:`saf_core.resonant.locking_screen` of ``chain`` under ``forcing``, remembered."""
    def compute():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return resonant.locking_screen(chain, forcing)

    key = (chain.masses.tobytes(), chain.stiffnesses.tobytes(), chain.beta, repr(forcing))
    return _remembered(_SCREEN_MEMO, _SCREEN_MEMO_SIZE, key, compute)


def _solve(problem: _Problem, build, check_outputs, *, n_starts, seed, prepare=None,
           screen=None):
    """Multi-start search + polish; the least skewed admissible chain, or the failure reasons.

    ``screen(chain)`` (optional) returns a :class:`~saf_core.resonant.LockingScreen`.  It is
    the costly rule, so it is applied last and lazily: to the candidates that pass every
    other rule, least skewed first, until one is clear.  When the least skewed candidate is
    clear the result is the one found without the screen.
    """
    if not problem.margin_admits_some_chain():
        return None, [_Candidate(np.inf, None, f"no {problem.n}-mode chain has every "
                                 "frequency ratio that far from the integers")]
    candidates: list[_Candidate] = []
    fallbacks: dict[int, np.ndarray] = {}   # candidate index -> unpolished point of its start
    seen: list[np.ndarray] = []
    for u0 in _starts(problem, n_starts, seed):
        if prepare is not None:
            u0 = prepare(u0)
        found = _remembered_search(problem, u0)
        if found is None:
            candidates.append(_Candidate(np.inf, None, "no start reached the targets in bounds"))
            continue
        u = _polish(problem, found)
        if any(np.max(np.abs(u - v)) < 1e-6 for v in seen):
            continue
        seen.append(u)
        candidate = _finish(problem, u, build, check_outputs)
        if candidate.chain is None:
            # SLSQP can stop at an infeasible point; the unpolished one may still do.
            candidate = _finish(problem, found, build, check_outputs)
        elif screen is not None:
            fallbacks[len(candidates)] = found
        candidates.append(candidate)
    queue = [(c.skew, k, c) for k, c in enumerate(candidates) if c.chain is not None]
    heapq.heapify(queue)
    while queue:
        _, k, candidate = heapq.heappop(queue)
        if screen is None:
            return candidate.chain, candidates
        verdict = screen(candidate.chain)
        if verdict.clear:
            return candidate.chain, candidates
        candidate.chain = None
        candidate.reason = f"inside a locking width ({verdict.summary()})"
        if k in fallbacks:
            # the polish may have pushed a ratio into a width the unpolished point is clear of
            fallback = _finish(problem, fallbacks.pop(k), build, check_outputs)
            if fallback.chain is not None:
                candidates.append(fallback)
                heapq.heappush(queue, (fallback.skew, len(candidates) - 1, fallback))
    return None, candidates


def _failure_summary(candidates: list[_Candidate]) -> str:
    reasons: dict[str, int] = {}
    for c in candidates:
        reasons[c.reason] = reasons.get(c.reason, 0) + 1
    return ", ".join(f"{why} ({count}x)" for why, count in reasons.items())


# ----------------------------------------------------------------------------
# argument checks
# ----------------------------------------------------------------------------
#: Largest ``beta`` a design accepts: the light-damping mass scale grows as ``beta**2``.
MAX_DESIGN_BETA = 1e100


def _check_harmonics(harmonics):
    as_choice(harmonics, "harmonics", ("odd", "all"))


def _check_beta(beta):
    beta = as_positive_scalar(beta, "beta")
    if beta > MAX_DESIGN_BETA:
        raise ValueError(f"`beta` must be at most {MAX_DESIGN_BETA:g} for a design (the masses "
                         f"that keep the modes lightly damped would overflow), got {beta!r}")


def _check_options(ratio_bound, resonance_tol, n_starts, seed):
    ratio_bound = as_positive_scalar(ratio_bound, "ratio_bound")
    if ratio_bound <= 1:
        raise ValueError(f"`ratio_bound` must exceed 1, got {ratio_bound!r}")
    tol = as_scalar_in(resonance_tol, "resonance_tol", 0.0, 0.5, closed="left")
    n_starts = as_int(n_starts, "n_starts", minimum=1, maximum=1000)
    seed = as_seed(seed)
    return math.log(ratio_bound), tol, n_starts, seed


def _as_targets_with_free(value, name: str) -> np.ndarray:
    """1-D float array of targets where NaN (or None) marks a free entry; the prescribed
    entries must be positive and finite, and at least one must be prescribed."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.ndim != 1:
        return as_positive_vector(value, name)        # raises, in the shared wording
    free = np.isnan(arr)
    if arr.size and free.all():
        raise ValueError(f"`{name}` must prescribe at least one value, got {_format(arr)}")
    as_positive_vector(arr[~free], name)
    return arr


def _format(arr: np.ndarray) -> str:
    return "[" + ", ".join("None" if np.isnan(x) else f"{x:g}" for x in arr) + "]"


# ----------------------------------------------------------------------------
# public API
# ----------------------------------------------------------------------------
#: Largest modal damping ratio the automatic mass scaling aims at: just inside the
#: light-damping limit of :class:`Chain`, so that no warning is issued.
AUTO_DAMPING_RATIO = 0.999 * LIGHT_DAMPING_LIMIT


def _light_damping_mass_scale(masses: np.ndarray, stiffnesses: np.ndarray, beta: float) -> float:
    """Smallest factor >= 1 on all masses that leaves every ``beta*omega_i/2`` in range.

    Scaling all masses by ``s`` divides every frequency by ``sqrt(s)`` and leaves both
    ``q`` and ``q~`` unchanged, so this costs nothing in the targets.
    """
    w2_max = scipy.linalg.eigh(stiffness_matrix(stiffnesses), np.diag(masses),
                               eigvals_only=True)[-1]
    return max(1.0, beta**2 * w2_max / (4 * AUTO_DAMPING_RATIO**2))


def _no_admissible_chain(argument, targets, n, ratio_bound, tol, harmonics, screened, extra,
                         candidates):
    integers = "odd integers" if harmonics == "odd" else "integers"
    locking = (f", no mode pair inside its locking width under {screened}"
               if screened is not None else "")
    return DesignError(
        f"`{argument}` = {_format(targets)} is not reachable: no {n}-mass chain was found with "
        f"every m_i/m_1 and k_i/k_1 in [{1 / ratio_bound:g}, {ratio_bound:g}], frequency "
        f"ratios at least {tol:g} (relative) from {integers}{locking} and damping ratios "
        f"beta*omega_i/2 <= {LIGHT_DAMPING_LIMIT}{extra}; attempts: {_failure_summary(candidates)}"
    )


def _memoized(design):
    """Cache designs by their (hashable) arguments; each call still returns a new Chain.

    A design costs 0.2-1 s of CPU (2-4 masses, measured 2026-12-17) and notebooks and
    sweep workers ask for the same parameter points again and again.  Two layers hold only the numbers (so callers cannot alias
    each other's chains), failures included: an in-process LRU and a disk cache
    (``saf_core._disk_cache``) keyed by the arguments and this module's source.
    """
    disk = _disk_cache.DiskCache(f"designs/{design.__name__}", _DESIGN_FINGERPRINT)

    @functools.lru_cache(maxsize=256)
    def cached(targets, options):
        key = [list(targets), [list(item) for item in options]]
        stored = disk.get(key)
        if not (isinstance(stored, dict) and ("error" in stored or "masses" in stored)):
            try:
                # a design's warnings (a chain left inside a locking width) are part of its
                # result: kept with it and issued again on every call
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always", AveragingValidityWarning)
                    chain = design(list(targets), **dict(options))
                stored = {"masses": chain.masses.tolist(),
                          "stiffnesses": chain.stiffnesses.tolist(), "beta": chain.beta,
                          "warnings": list(dict.fromkeys(
                              str(w.message) for w in caught
                              if issubclass(w.category, AveragingValidityWarning)))}
                for w in caught:
                    if not issubclass(w.category, AveragingValidityWarning):
                        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            except DesignError as exc:
                stored = {"error": str(exc)}
            disk.put(key, stored)
        if "error" in stored:
            return stored["error"]
        return (np.array(stored["masses"]), np.array(stored["stiffnesses"]),
                float(stored["beta"]), tuple(stored.get("warnings", ())))

    target_name = next(iter(inspect.signature(design).parameters))

    @functools.wraps(design)
    def wrapper(*args, **options):
        if len(args) == 1 and target_name not in options:
            targets = args[0]
        elif not args and target_name in options:
            targets = options.pop(target_name)
        else:
            return design(*args, **options)  # let Python report the bad call
        options.setdefault("screen", DEFAULT_SCREEN)   # the default and its name: one entry
        try:
            values = np.asarray(targets, dtype=object)
            if values.ndim != 1:
                raise ValueError
            key = (tuple(None if t is None else float(t) for t in values), tuple(sorted(options.items())))
            hash(key)
        except (TypeError, ValueError):
            return design(targets, **options)  # let the design report the bad argument
        found = cached(*key)
        if isinstance(found, str):
            raise DesignError(found)
        masses, stiffnesses, beta, issued = found
        for message in issued:
            warnings.warn(message, AveragingValidityWarning, stacklevel=2)
        kind = "q" if "eps" not in options else "q_tilde"
        return Chain(masses, stiffnesses, beta)._designed_for(kind, key[0], options.get("eps"))

    return wrapper


def _widest_margin(design, targets, options, allowed=("all", "odd")):
    """Run ``design`` with the first preferred ``(resonance_tol, harmonics)`` that works.

    With the locking-width screen on (``options["screen"]``), the margins are tried with
    the screen required, and a last tier without any margin
    (:data:`SCREENED_LAST_MARGIN`) follows them: the screen alone then decides whether a
    chain near an integer ratio is admissible.  With ``"prefer"``, a target no clear chain
    reaches gets the chain of the designer without the screen, with a warning.
    """
    preferred = [tier for tier in PREFERRED_RESONANCE_MARGINS if tier[1] in allowed]
    passes = [(preferred, options["screen"])]
    if options["screen"] != "off":
        # every margin with the screen required first; only then, with "prefer", the
        # margins again, accepting at the first that admits any chain the best it has
        passes = [(preferred + [(SCREENED_LAST_MARGIN, allowed[-1])], "require")]
        if options["screen"] == "prefer":
            passes.append((preferred, "prefer"))
    errors = []
    for tiers, screen in passes:
        for margin, harmonics in tiers:
            try:
                return design(targets, resonance_tol=margin, harmonics=harmonics,
                              **{**options, "screen": screen})
            except DesignError as exc:
                last = exc
        errors.append(last)
    raise errors[0]   # the last margin of the first pass: its reasons include the screen's


#: Values of the ``screen`` argument of the design functions.
SCREEN_MODES = ("prefer", "require", "off")
#: ``screen`` of a design that gives none.
DEFAULT_SCREEN = "prefer"
_LOCKED_REASON = "inside a locking width"


def _solve_screened(problem: _Problem, build, check_outputs, mode, locking, **kwargs):
    """:func:`_solve` under the screen ``mode`` (see :func:`design_for_q`)."""
    if mode == "off":
        return _solve(problem, build, check_outputs, **kwargs)
    chain, candidates = _solve(problem, build, check_outputs, screen=locking, **kwargs)
    if chain is None and mode == "prefer" and any(
            (c.reason or "").startswith(_LOCKED_REASON) for c in candidates):
        chain, _ = _solve(problem, build, check_outputs, **kwargs)
        warnings.warn(
            "no candidate chain is clear of locking: returning the least skewed one, with "
            f"mode pairs inside their locking width ({locking(chain).summary()}); the paper's "
            "independent-phase stability letters may not hold for it (see "
            "saf_core.resonant.locking_screen; `screen`='require' refuses such a chain)",
            AveragingValidityWarning, stacklevel=2)
    return chain, candidates


@_memoized
def design_for_q(q, *, beta, mass_scale=None, stiffness_scale=1.0, omega1=None,
                 ratio_bound=DEFAULT_RATIO_BOUND, resonance_tol=None, harmonics="odd",
                 screen=DEFAULT_SCREEN, n_starts=12, seed=0) -> Chain:
    """Least skewed admissible chain whose sign-forcing ratios ``q`` equal the targets.

    ``q_j = (Phi_{n,j+1} omega_1 / (Phi_{n1} omega_{j+1}))**2`` (the ``q`` after eq. 5,
    ``q_1, q_2`` of Table 1; :attr:`Chain.q`) decide which single-mode limit cycles
    are stable (eqs. 6-8, Table 1).  They are unchanged when all masses or all
    stiffnesses are scaled, so the shape of the chain is designed with
    ``m_1 = k_1 = 1`` and then scaled.

    Parameters
    ----------
    q : sequence of float
        Targets ``q_1 .. q_{n-1}``, positive; the chain gets ``n = len(q) + 1`` masses.
    beta : float
        Damping coefficient of the returned chain (``C = beta*K``); it does not affect
        ``q`` but every mode must stay lightly damped, ``beta*omega_i/2 <= 0.1``.
    mass_scale : float, optional
        ``m_1`` of the returned chain (all masses scale with it).  By default
        ``m_1 = 1``, or larger if needed to keep every mode lightly damped.
    stiffness_scale : float, optional
        ``k_1`` of the returned chain (all stiffnesses scale with it).
    omega1 : float, optional
        Fundamental frequency of the returned chain; when given, the stiffnesses are
        scaled to reach it and ``stiffness_scale`` must be left at its default.
    ratio_bound : float, optional
        Every ``m_i/m_1`` and ``k_i/k_1`` must lie in ``[1/ratio_bound, ratio_bound]``.
    resonance_tol : float, optional
        No ``omega_j/omega_i`` may lie within this relative distance of an integer of
        ``harmonics`` (1 included, i.e. nearly repeated frequencies); 0 asks for no
        margin, leaving near-integer ratios to the screen.  By default the first entry
        of ``PREFERRED_RESONANCE_MARGINS`` that admits a chain (20 % down to 2 % from
        every integer, then 2 % from odd integers) and, with ``screen``, finally no
        margin.
    harmonics : {"odd", "all"}
        With an explicit ``resonance_tol``: keep the margin from odd integer ratios
        only or from every integer ratio.
    screen : {"prefer", "require", "off"}, optional
        The locking-width screen under sign forcing
        (:func:`saf_core.resonant.locking_screen`, at any ``eps``: the verdict does not
        depend on it).  ``"prefer"`` (default): admit only chains with no mode pair
        inside its locking width, but when no clear chain is found at any margin,
        return the chain ``"off"`` would and warn (``AveragingValidityWarning``, naming
        the locked pairs), so that every target stays reachable.  ``"require"``: the
        same without the fallback (:class:`DesignError`).  ``"off"``: the margin is the
        only resonance rule and stops at 2 % from odd integers -- the designer before
        the screen, bitwise.
    n_starts : int, optional
        Number of deterministic starts of the search (the first is the uniform chain).
    seed : int, optional
        Seed of the start points; the result is a deterministic function of the inputs.

    Returns
    -------
    Chain
        ``chain.q`` equals ``q`` to ``1e-10`` relative; among the admissible chains
        found it has the smallest norm of the log ratios ``log(m_i/m_1)``,
        ``log(k_i/k_1)``.

    Raises
    ------
    DesignError
        (a ``ValueError``) if no admissible chain realising ``q`` was found; the
        message lists why each candidate was refused (for the screen: the pairs inside
        their locking width, with their ratio, detuning and letters).
    ValueError
        For non-positive, non-finite or wrongly shaped ``q`` and bad options.

    See Also
    --------
    design_for_q_tilde : the Heaviside-forcing counterpart.

    Examples
    --------
    The 2-DOF chain of Fig. 2(b), where both single-mode limit cycles are stable:

    >>> import saf_core as saf
    >>> ch = saf.design_for_q([0.75], beta=0.02)
    >>> ch.n, bool(abs(ch.q[0] / 0.75 - 1) < 1e-10)
    (2, True)
    >>> ch.frequency_ratio_resonances(0.02)
    []

    The screen at work: without it (``screen="off"``) the least skewed chain for
    ``q = (0.694, 1.328, 1.708)`` keeps 5 % from every integer and puts
    ``omega_4/omega_3`` at 1.05, where modes 3 and 4 lock (mode 3's cycle loses the
    stability that eq. 7 gives it).  By default that chain is refused and the design
    moves to the next margin:

    >>> from saf_core.resonant import locking_screen
    >>> old = saf.design_for_q([0.694, 1.328, 1.708], beta=0.02, screen="off")
    >>> round(float(old.omega[3] / old.omega[2]), 3), locking_screen(old, saf.SignForcing(1.0)).summary()
    (1.05, 'modes 3-4 at 1:1 (2.73 decay rates, letters SS -> US)')
    >>> new = saf.design_for_q([0.694, 1.328, 1.708], beta=0.02)
    >>> round(float(new.omega[3] / new.omega[2]), 3), locking_screen(new, saf.SignForcing(1.0)).clear
    (1.2, True)

    A 3-DOF point of Fig. 6 with the fundamental frequency set to 1:

    >>> ch = saf.design_for_q([1.067, 0.422], beta=0.02, omega1=1.0)
    >>> ch.q.round(10).tolist(), round(float(ch.omega[0]), 12)
    ([1.067, 0.422], 1.0)
    """
    _check_harmonics(harmonics)
    _check_beta(beta)
    screen = as_choice(screen, "screen", SCREEN_MODES)
    if resonance_tol is None:
        return _widest_margin(design_for_q, q, dict(
            beta=beta, mass_scale=mass_scale, stiffness_scale=stiffness_scale, omega1=omega1,
            ratio_bound=ratio_bound, screen=screen, n_starts=n_starts, seed=seed))
    if harmonics not in ("odd", "all"):
        raise ValueError(f"`harmonics` must be 'odd' or 'all', got {harmonics!r}")
    targets = as_positive_vector(q, "q")
    beta = as_positive_scalar(beta, "beta")
    if mass_scale is not None:
        mass_scale = as_positive_scalar(mass_scale, "mass_scale")
    stiffness_scale = as_positive_scalar(stiffness_scale, "stiffness_scale")
    if omega1 is not None:
        omega1 = as_positive_scalar(omega1, "omega1")
        if stiffness_scale != 1.0:
            raise ValueError("`omega1` and `stiffness_scale` cannot both be set: "
                             "the stiffness scale fixes the fundamental frequency")
    log_bound, tol, n_starts, seed = _check_options(ratio_bound, resonance_tol, n_starts, seed)

    n = targets.size + 1
    # u = [log m_2..m_n, log k_2..k_n]; m_1 = k_1 = 1 while designing.
    transform = np.zeros((2 * n, 2 * n - 2))
    transform[1:n, : n - 1] = np.eye(n - 1)
    transform[n + 1:, n - 1:] = np.eye(n - 1)
    # log q_j = log lam_1 - log lam_{j+1} + 2 log tip_{j+1} - 2 log tip_1
    out = np.zeros((n - 1, 2 * n))
    out[:, 0] = 1.0
    out[:, 1:n] -= np.eye(n - 1)
    out[:, n] = -2.0
    out[:, n + 1:] += 2 * np.eye(n - 1)
    # log omega_n of the final chain, which light damping bounds -- unless the masses
    # are scaled afterwards, which can always lower the frequencies enough.
    damping_row = np.zeros(n)
    damping_row[-1] = 0.5
    log_omega_max = math.log(2 * LIGHT_DAMPING_LIMIT / beta)
    if omega1 is not None:
        damping_row[0] = -0.5
        damping_offset = math.log(omega1)
    elif mass_scale is not None:
        damping_offset = 0.5 * math.log(stiffness_scale / mass_scale)
    else:
        damping_offset, log_omega_max = 0.0, math.inf
    problem = _Problem(
        n=n, transform=transform, out_matrix=out, out_offset=np.zeros(n - 1),
        eq_idx=np.arange(n - 1), log_target=np.log(targets),
        cap_idx=np.zeros(0, int), log_cap=0.0,
        ratio_idx=np.arange(2 * n - 2), log_ratio_bound=log_bound, resonance_tol=tol,
        damping_row=damping_row, damping_offset=damping_offset, log_omega_max=log_omega_max,
        harmonics=harmonics,
    )

    def build(u):
        log_p = transform @ u
        masses = np.exp(log_p[:n])
        stiffnesses = np.exp(log_p[n:])
        if omega1 is not None:
            masses *= 1.0 if mass_scale is None else mass_scale
            w2_first = scipy.linalg.eigh(stiffness_matrix(stiffnesses), np.diag(masses),
                                         eigvals_only=True)[0]
            stiffnesses *= omega1**2 / w2_first
        else:
            stiffnesses *= stiffness_scale
            masses *= (_light_damping_mass_scale(masses, stiffnesses, beta)
                       if mass_scale is None else mass_scale)
        return Chain(masses=masses, stiffnesses=stiffnesses, beta=beta)

    def check(chain):
        if np.max(np.abs(chain.q / targets - 1)) > TARGET_RTOL:
            return "targets not met to 1e-10"
        return None

    forcing = SignForcing(SCREEN_SIGN_EPS)

    def locking(chain):
        return _screened(_marked(chain, "q", targets), forcing)

    chain, candidates = _solve_screened(problem, build, check, screen, locking,
                                        n_starts=n_starts, seed=seed)
    if chain is None:
        extra = f" at beta={beta:g}"
        if math.isfinite(log_omega_max):
            extra += (" (a smaller `omega1` or `stiffness_scale`, or a larger `mass_scale`, "
                      "lowers the frequencies)")
        raise _no_admissible_chain("q", targets, n, ratio_bound, tol, harmonics,
                                   "sign forcing" if screen != "off" else None, extra,
                                   candidates)
    return chain


@_memoized
def design_for_q_tilde(q_tilde, *, eps, beta, mass_scale=None, free_max=DEFAULT_FREE_MAX,
                       ratio_bound=DEFAULT_RATIO_BOUND, resonance_tol=None, harmonics="all",
                       screen=DEFAULT_SCREEN, x0=None, n_starts=12, seed=0) -> Chain:
    """Least skewed admissible chain whose Heaviside ratios ``q~`` equal the targets.

    ``q~_i = Phi_ni**2 * eps / (beta*omega_i**2)`` (Table 3; :meth:`Chain.q_tilde`)
    compares the energy fed into mode ``i`` with its damping: the trivial solution of
    mode ``i`` is unstable for ``q~_i > 1`` and a single-mode limit cycle exists for
    ``1 < q~_i < 2`` (eq. 18, Tables 3-4).  ``q~`` is unchanged when all masses are
    scaled but falls as ``1/k`` when all stiffnesses are, so only ``m_1`` is fixed.

    Parameters
    ----------
    q_tilde : sequence of float or None
        Targets ``q~_1 .. q~_n``; the chain gets ``n = len(q_tilde)`` masses.  An entry
        ``None`` (or NaN) is left free, subject only to ``q~_i <= free_max`` -- the way
        to ask for "``q~_1, q~_3 < 1``" as in Fig. 8.
    eps : float
        Heaviside forcing strength of :class:`~saf_core.forcing.HeavisideForcing`.
    beta : float
        Damping coefficient of the returned chain (``C = beta*K``).
    mass_scale : float, optional
        ``m_1`` of the returned chain.  It leaves ``q~`` unchanged but divides every
        frequency by ``sqrt(mass_scale)``.  By default ``m_1 = 1``, or larger if needed
        to keep every mode lightly damped (``beta*omega_i/2 <= 0.1``); a given value is
        kept, and light damping then becomes a constraint on the design.
    free_max : float, optional
        Upper bound of the free entries, default 0.9 (a margin below 1).
    ratio_bound, resonance_tol, harmonics, n_starts, seed
        As in :func:`design_for_q`; the preferred margins are those from every integer.
    screen : {"prefer", "require", "off"}, optional
        As in :func:`design_for_q` (default ``"prefer"``; ``"off"`` is the designer
        before the screen), with the screen under ``HeavisideForcing(eps, x0)``.
    x0 : float, optional
        Offset of the Heaviside forcing the chain is screened for.  The resonant flow
        is unchanged when ``x0`` and every amplitude are scaled together, so only its
        sign matters; by default a positive offset (``SCREEN_X0``), the case of the
        paper and of the book (``x0 = 0.03``).

    Returns
    -------
    Chain
        ``chain.q_tilde(eps)`` equals every prescribed entry to ``1e-10`` relative
        and is at most ``free_max`` at the free ones.

    Raises
    ------
    DesignError
        (a ``ValueError``) if no admissible chain realising ``q_tilde`` was found.
    ValueError
        For non-positive, non-finite or wrongly shaped ``q_tilde`` and bad options.

    See Also
    --------
    design_for_q : the sign-forcing counterpart.

    Examples
    --------
    The 4-DOF chain of Fig. 8(b): limit cycles possible only in modes 2 and 4.

    >>> import saf_core as saf
    >>> ch = saf.design_for_q_tilde([None, 1.55, None, 1.55], eps=0.05, beta=0.02)
    >>> qt = ch.q_tilde(0.05)
    >>> qt[[1, 3]].round(10).tolist(), bool(qt[0] <= 0.9 and qt[2] <= 0.9)
    ([1.55, 1.55], True)
    """
    _check_harmonics(harmonics)
    _check_beta(beta)
    screen = as_choice(screen, "screen", SCREEN_MODES)
    if x0 is not None:
        x0 = as_finite_scalar(x0, "x0")
    if resonance_tol is None:
        return _widest_margin(design_for_q_tilde, q_tilde, dict(
            eps=eps, beta=beta, mass_scale=mass_scale, free_max=free_max,
            ratio_bound=ratio_bound, screen=screen, x0=x0, n_starts=n_starts, seed=seed),
            allowed=("all",))
    if harmonics not in ("odd", "all"):
        raise ValueError(f"`harmonics` must be 'odd' or 'all', got {harmonics!r}")
    targets = _as_targets_with_free(q_tilde, "q_tilde")
    eps = as_positive_scalar(eps, "eps")
    beta = as_positive_scalar(beta, "beta")
    if mass_scale is not None:
        mass_scale = as_positive_scalar(mass_scale, "mass_scale")
    free_max = as_positive_scalar(free_max, "free_max")
    log_bound, tol, n_starts, seed = _check_options(ratio_bound, resonance_tol, n_starts, seed)

    n = targets.size
    given = ~np.isnan(targets)
    # u = [log m_2..m_n, log k_1, log(k_2/k_1)..log(k_n/k_1)]; m_1 = 1 while designing.
    dim = 2 * n - 1
    transform = np.zeros((2 * n, dim))
    transform[1:n, : n - 1] = np.eye(n - 1)
    transform[n:, n - 1] = 1.0
    transform[n + 1:, n:] = np.eye(n - 1)
    # log q~_i = 2 log tip_i - log lam_i + log(eps/beta)
    out = np.hstack([-np.eye(n), 2 * np.eye(n)])
    damping_row = np.zeros(n)
    damping_row[-1] = 0.5
    problem = _Problem(
        n=n, transform=transform, out_matrix=out, out_offset=np.full(n, math.log(eps / beta)),
        eq_idx=np.flatnonzero(given), log_target=np.log(targets[given]),
        cap_idx=np.flatnonzero(~given), log_cap=math.log(free_max),
        ratio_idx=np.delete(np.arange(dim), n - 1), log_ratio_bound=log_bound,
        resonance_tol=tol, damping_row=damping_row,
        damping_offset=0.0 if mass_scale is None else -0.5 * math.log(mass_scale),
        log_omega_max=math.inf if mass_scale is None
        else math.log(2 * LIGHT_DAMPING_LIMIT / beta),
        harmonics=harmonics,
    )

    def prepare(u):
        # q~ falls as 1/k: shift the overall stiffness so the prescribed entries are
        # matched on average, a cheap start for the search.
        u = u.copy()
        r, _ = problem.target_residual(u)
        u[n - 1] += float(np.mean(r))
        return u

    def build(u):
        log_p = transform @ u
        masses = np.exp(log_p[:n])
        stiffnesses = np.exp(log_p[n:])
        masses *= (_light_damping_mass_scale(masses, stiffnesses, beta)
                   if mass_scale is None else mass_scale)
        return Chain(masses=masses, stiffnesses=stiffnesses, beta=beta)

    def check(chain):
        achieved = chain.q_tilde(eps)
        if np.max(np.abs(achieved[given] / targets[given] - 1)) > TARGET_RTOL:
            return "targets not met to 1e-10"
        if np.any(achieved[~given] > free_max):
            return "a free entry above free_max"
        return None

    forcing = HeavisideForcing(eps, SCREEN_X0 if x0 is None else x0)

    def locking(chain):
        return _screened(_marked(chain, "q_tilde", targets, eps), forcing)

    chain, candidates = _solve_screened(problem, build, check, screen, locking,
                                        n_starts=n_starts, seed=seed, prepare=prepare)
    if chain is None:
        extra = f", free entries <= {free_max:g}, at eps={eps:g}, beta={beta:g}"
        if mass_scale is not None:
            extra += " (a larger `mass_scale` lowers the frequencies)"
        raise _no_admissible_chain("q_tilde", targets, n, ratio_bound, tol, harmonics,
                                   f"Heaviside forcing (x0 {'> 0' if x0 is None else f'= {x0:g}'})"
                                   if screen != "off" else None, extra, candidates)
    return chain
