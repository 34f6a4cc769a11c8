"""The search behind the inverse design: targets and constraints in log parameters, a
multi-start bounded least-squares search, the SLSQP polish along the solution manifold and the
least skewed admissible candidate (the method of :mod:`saf_core.design.targets`)."""
from __future__ import annotations

import collections
import functools
import heapq
import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ..model.chain import AveragingValidityWarning, Chain
from ..resonance.screen import locking_screen
from .kernel import modal_log_derivatives

#: Values of the ``screen`` argument of the design functions.
SCREEN_MODES = ("prefer", "require", "off")
#: ``screen`` of a design that gives none.
DEFAULT_SCREEN = "prefer"
#: Failure reason of a candidate the screen rejects.
LOCKED_REASON = "inside a locking width"

# Interior margin (in log units) kept from inequality boundaries during the polish,
# so that the final Newton correction and rounding cannot push a design across one.
_LOG_MARGIN = 1e-5


class DesignError(ValueError):
    """No admissible chain realises the requested ``q`` / ``q~`` targets."""


# ----------------------------------------------------------------------------
# modal data and its derivatives with respect to log parameters
# ----------------------------------------------------------------------------


# ----------------------------------------------------------------------------
# the generic constrained design problem
# ----------------------------------------------------------------------------
@dataclass
class Problem:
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
        """Number of free log parameters ``u``."""
        return self.transform.shape[1]

    def evaluate(self, u: np.ndarray):
        """``(log lam, outputs, d log lam/du, d outputs/du)``, cached for the last ``u``."""
        key = u.tobytes()
        if key != self._cache_key:
            lam, tip, D = modal_log_derivatives(self.transform @ u)
            state = np.concatenate([np.log(lam), np.log(tip)])
            dstate = D @ self.transform
            outputs = self.out_matrix @ state + self.out_offset
            self._cached = (state[: self.n], outputs, dstate[: self.n], self.out_matrix @ dstate)
            self._cache_key = key
            self._ratios = None
        return self._cached

    # -- residuals ------------------------------------------------------------
    def target_residual(self, u):
        """Residual of the prescribed outputs, ``log outputs - log targets``, and its Jacobian in
        ``u``."""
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


def _newton_refine(problem: Problem, u: np.ndarray, max_iter: int = 20) -> np.ndarray:
    """Minimum-norm Gauss-Newton on the targets alone: ``u <- u - pinv(J) r``."""
    for _ in range(max_iter):
        r, J = problem.target_residual(u)
        if np.max(np.abs(r), initial=0.0) < 1e-14:
            break
        u = u - np.linalg.lstsq(J, r, rcond=None)[0]
    return u


def _search(problem: Problem, u0: np.ndarray) -> np.ndarray | None:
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


def _polish(problem: Problem, u: np.ndarray) -> np.ndarray:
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
class Candidate:
    skew: float
    chain: Chain | None
    reason: str | None


def _finish(problem: Problem, u: np.ndarray, build, check_outputs) -> Candidate:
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
        return Candidate(np.inf, None, "search diverged")
    if np.max(np.abs(ratios), initial=0.0) > problem.log_ratio_bound + 1e-9:
        return Candidate(skew, None, "mass/stiffness ratios out of bounds")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", AveragingValidityWarning)
            chain = build(u)
    except AveragingValidityWarning:
        return Candidate(skew, None, "a mode is not lightly damped")
    except ValueError:
        return Candidate(skew, None, "repeated natural frequencies")
    if chain.frequency_ratio_resonances(problem.resonance_tol, harmonics=problem.harmonics):
        return Candidate(skew, None, "internal resonance")
    reason = check_outputs(chain)
    return Candidate(skew, chain if reason is None else None, reason)


def _starts(problem: Problem, n_starts: int, seed: int):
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


def _search_signature(problem: Problem) -> tuple:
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


def _search_once(problem: Problem, u0: np.ndarray) -> np.ndarray | None:
    found = _search(problem, u0)
    if found is not None:
        found.setflags(write=False)   # shared by every later call with the same start
    return found


def _remembered_search(problem: Problem, u0: np.ndarray) -> np.ndarray | None:
    return _remembered(_SEARCH_MEMO, _SEARCH_MEMO_SIZE,
                       (_search_signature(problem), u0.tobytes()),
                       lambda: _search_once(problem, u0))


#: Verdicts of the locking-width screen by chain and forcing: the default design meets
#: the same candidate again under several margins of ``PREFERRED_RESONANCE_MARGINS``.
_SCREEN_MEMO: collections.OrderedDict = collections.OrderedDict()
_SCREEN_MEMO_SIZE = 512


def marked(chain: Chain, kind: str, targets, eps=None) -> Chain:
    """A copy of a candidate that reports its design targets, as the returned chain will
    (so that a target on a threshold of the paper is judged on it, not by rounding)."""
    return Chain(chain.masses, chain.stiffnesses, chain.beta)._designed_for(kind, targets, eps)


def screened(chain: Chain, forcing):
    """:func:`saf_core.resonance.screen.locking_screen` of ``chain`` under ``forcing``, remembered."""
    def compute():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return locking_screen(chain, forcing)

    key = (chain.masses.tobytes(), chain.stiffnesses.tobytes(), chain.beta, repr(forcing))
    return _remembered(_SCREEN_MEMO, _SCREEN_MEMO_SIZE, key, compute)


def solve(problem: Problem, build, check_outputs, *, n_starts, seed, prepare=None,
           screen=None):
    """Multi-start search + polish; the least skewed admissible chain, or the failure reasons.

    ``screen(chain)`` (optional) returns a :class:`~saf_core.resonance.screen.LockingScreen`.  It is
    the costly rule, so it is applied last and lazily: to the candidates that pass every
    other rule, least skewed first, until one is clear.  When the least skewed candidate is
    clear the result is the one found without the screen.
    """
    if not problem.margin_admits_some_chain():
        return None, [Candidate(np.inf, None, f"no {problem.n}-mode chain has every "
                                 "frequency ratio that far from the integers")]
    candidates: list[Candidate] = []
    fallbacks: dict[int, np.ndarray] = {}   # candidate index -> unpolished point of its start
    seen: list[np.ndarray] = []
    for u0 in _starts(problem, n_starts, seed):
        if prepare is not None:
            u0 = prepare(u0)
        found = _remembered_search(problem, u0)
        if found is None:
            candidates.append(Candidate(np.inf, None, "no start reached the targets in bounds"))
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
        candidate.reason = f"{LOCKED_REASON} ({verdict.summary()})"
        if k in fallbacks:
            # the polish may have pushed a ratio into a width the unpolished point is clear of
            fallback = _finish(problem, fallbacks.pop(k), build, check_outputs)
            if fallback.chain is not None:
                candidates.append(fallback)
                heapq.heappush(queue, (fallback.skew, len(candidates) - 1, fallback))
    return None, candidates


def failure_summary(candidates: list[Candidate]) -> str:
    """The reasons the candidates failed, each with its count, as one line."""
    reasons: dict[str, int] = {}
    for c in candidates:
        reasons[c.reason] = reasons.get(c.reason, 0) + 1
    return ", ".join(f"{why} ({count}x)" for why, count in reasons.items())


