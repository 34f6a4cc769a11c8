"""The 2-DOF family in which near-1:1 locking is studied, and the boundary of its locked cycles."""
from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import optimize

from .._util.validation import as_finite_scalar, as_positive_scalar
from ..model.chain import AveragingValidityWarning, Chain
from .flow import ResonantSlowFlow


#: Largest ``omega_2/omega_1`` of :func:`two_dof_chain` (the family's tip mass falls as the
#: fourth power of the ratio: far beyond this the masses leave the floating-point range).
MAX_FREQUENCY_RATIO = 1e3


def two_dof_chain(frequency_ratio: float, q: float, beta: float) -> Chain:
    """The 2-DOF chain ``masses=[1, mu]``, ``stiffnesses=[1, mu*kappa]`` with the given
    ``omega_2/omega_1`` and ``q`` (of eqs. 5-7), solved for ``(mu, kappa)`` by Newton's method.

    A small tip mass with ``kappa ~ 1`` puts the two frequencies close together: this is
    the family in which near-1:1 locking is studied.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.two_dof_chain(1.05, 1.5, beta=0.02)
    >>> round(float(ch.omega[1] / ch.omega[0]), 12), round(float(ch.q[0]), 12)
    (1.05, 1.5)
    """
    ratio = as_finite_scalar(frequency_ratio, "frequency_ratio")
    q = as_finite_scalar(q, "q")
    beta = as_positive_scalar(beta, "beta")
    if not 1 < ratio <= MAX_FREQUENCY_RATIO:
        raise ValueError(f"`frequency_ratio` must exceed 1 and be at most "
                         f"{MAX_FREQUENCY_RATIO:g}, got {frequency_ratio!r}")
    if q <= 0:
        raise ValueError(f"`q` must be positive, got {q!r}")

    def build(x):
        return Chain([1.0, math.exp(x[0])], [1.0, math.exp(x[0] + x[1])], beta=beta)

    def residual(x):
        ch = build(x)
        return [math.log(ch.omega[1] / ch.omega[0] / ratio), math.log(ch.q[0] / q)]

    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", AveragingValidityWarning)
        warnings.simplefilter("ignore", RuntimeWarning)
        Chain([1.0, 1.0], [1.0, 1.0], beta=beta)   # a `beta` no chain takes fails here, named
        # small tip mass, kappa ~ 1: omega_2^2/omega_1^2 ~ 1 + 2 sqrt(mu)
        guess = math.log(max(((ratio**2 - 1) / 2) ** 2, 1e-12))
        for start in ([guess, 0], [guess, 0.1], [guess, -0.1], [-6, 0], [-4, 0], [-2, 0],
                      [0, 1], [1, 2], [-1, 1]):
            try:
                sol = optimize.root(residual, start, method="hybr", options={"xtol": 1e-14})
            except (ValueError, OverflowError):
                continue
            # hybr may report "no progress" once the residual is at rounding level
            if np.max(np.abs(residual(sol.x))) < 1e-12:
                break
        else:
            raise ValueError(f"no chain of the family has `frequency_ratio`={ratio} and `q`={q}")
    return build(sol.x)



def weakest_locked_state(flow: ResonantSlowFlow, dominant: int):
    """The locked state dominated by ``dominant`` with the smallest partner share -- the
    continuation of that mode's single-mode cycle -- or None."""
    mine = [s for s in flow.locked_points() if s.dominant == dominant]
    return min(mine, key=lambda s: s.partner_share) if mine else None


def one_to_one_boundary(frequency_ratio: float, forcing, beta: float, mode: int = 1,
                        q_range=None, steps: int = 24, xtol: float = 1e-4):
    """``q`` at which the locked cycle of ``mode`` of :func:`two_dof_chain` is lost near 1:1.

    The paper's criterion puts this at ``q = 2`` for mode 1 and ``q = 1/2`` for mode 2,
    for every frequency ratio (eqs. 6-8).  The state of :func:`weakest_locked_state` is
    taken at the safe end of ``q_range`` (default ``(1.0, 1.999)`` for mode 1,
    ``(1.0, 0.501)`` for mode 2, first entry the start) and continued along ``steps``
    values of ``q``, each solve started from the previous state; the first ``q`` where it
    turns unstable (Hopf) or ceases to exist (saddle-node, or it is no longer dominated by
    ``mode``) is refined by bisection.  None when the state survives the whole range or
    does not exist at its start.

    Examples
    --------
    >>> import saf_core as saf
    >>> from saf_core.resonance.two_dof import one_to_one_boundary
    >>> round(one_to_one_boundary(1.05, saf.SignForcing(0.02), beta=0.02), 2)
    1.88
    """
    if mode not in (1, 2):
        raise ValueError(f"`mode` must be 1 or 2, got {mode!r}")
    if q_range is None:
        q_range = (1.0, 1.999) if mode == 1 else (1.0, 0.501)
    start, end = (float(v) for v in q_range)

    def follow(q, anchor):
        flow = ResonantSlowFlow(two_dof_chain(frequency_ratio, q, beta), forcing, (1, 2), (1, 1))
        near = flow.locked_point_near(anchor.amplitudes, anchor.psi)
        return near if near is not None and near.dominant == mode and near.stable else None

    first = ResonantSlowFlow(two_dof_chain(frequency_ratio, start, beta), forcing, (1, 2), (1, 1))
    state = weakest_locked_state(first, mode)
    if state is None or not state.stable:
        return None
    prev = start
    for q in np.linspace(start, end, steps)[1:]:
        nxt = follow(q, state)
        if nxt is None:
            good, bad, anchor = prev, q, state
            while abs(bad - good) > xtol:
                mid = 0.5 * (good + bad)
                found = follow(mid, anchor)
                if found is None:
                    bad = mid
                else:
                    good, anchor = mid, found
            return float(0.5 * (good + bad))
        state, prev = nxt, q
    return None
