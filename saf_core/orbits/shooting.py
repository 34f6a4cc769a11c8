"""Periodic orbits with any number of switches by multiple shooting, both forcings.

Unknowns: the switch states ``z_0 .. z_{N-1}`` and the segment durations
``tau_1 .. tau_N`` (regions alternate, ``r_1`` given).  Equations, for ``i = 1..N``
(indices mod ``N``):

    z_i - phi_{r_i}(tau_i, z_{i-1}) = 0,      g(z_{i-1}) = 0,

``N (2n + 1)`` equations in as many unknowns.  The phase is fixed by putting the start
on the surface, and the time shift of each switch is an unknown, so the system is
regular at a hyperbolic orbit.  Its Jacobian is exact: ``d phi / d z = e^{A tau}`` and
``d phi / d tau = f_r(phi)`` (:mod:`.flow`), so Newton's method converges
quadratically to rounding level.  Starts come from the closed form of :mod:`.relay`,
from a candidate's extra crossings (a cycle with more switches), from the averaged
single-mode cycle of the Heaviside forcing (``y_k = A_k* cos theta``, eq. 18), or from
the switches of a simulated run.
"""
from __future__ import annotations

import numpy as np

#: Newton stops when the residual is below this, relative to the orbit's state scale.
RESIDUAL_RTOL = 1e-13
MAX_NEWTON = 40
#: A converged segment shorter than this fraction of the period is a degenerate orbit.
MIN_DURATION = 1e-9


class ShootingError(ValueError):
    """Newton's method did not converge to an orbit."""


def _residual(flow, Z, tau, regions, gconst):
    N = len(tau)
    ends = np.array([flow.propagate(regions[i], Z[i], tau[i]) for i in range(N)])
    res_state = np.roll(Z, -1, axis=0) - ends
    res_g = Z @ flow.gvec + gconst
    return np.concatenate([res_state.ravel(), res_g]), ends


def solve(flow, states, taus, regions, *, max_iter: int = MAX_NEWTON):
    """Newton's method on the shooting equations; returns ``(states, taus, iterations)``.

    Raises :class:`ShootingError` when it does not converge, or a duration turns
    non-positive (the start is no orbit with this switch sequence).
    """
    Z = np.array(states, dtype=float)
    tau = np.array(taus, dtype=float)
    N, d = Z.shape
    gconst = flow.system.gconst
    scale = max(float(np.max(np.abs(Z))), abs(gconst), 1e-300)
    res, ends = _residual(flow, Z, tau, regions, gconst)
    norm = np.linalg.norm(res)
    for it in range(max_iter):
        if norm <= RESIDUAL_RTOL * scale * np.sqrt(res.size):
            if np.min(tau) <= MIN_DURATION * np.sum(tau):
                raise ShootingError("a segment shrank to zero duration: with these switches "
                                    "the orbit degenerates into a grazing one")
            return Z, tau, it
        J = np.zeros((res.size, res.size))
        for i in range(N):
            rows = slice(i * d, (i + 1) * d)
            nxt = (i + 1) % N
            J[rows, nxt * d:(nxt + 1) * d] += np.eye(d)
            J[rows, i * d:(i + 1) * d] -= flow.expm(regions[i], tau[i])
            J[rows, N * d + i] = -flow.field(regions[i], ends[i])
            J[N * d + i, i * d:(i + 1) * d] = flow.gvec
        try:
            step = np.linalg.solve(J, -res)
        except np.linalg.LinAlgError:
            raise ShootingError("singular shooting Jacobian (a degenerate orbit)") from None
        lam = 1.0
        for _ in range(30):        # backtracking: keep durations positive, reduce |res|
            tau_new = tau + lam * step[N * d:]
            if np.all(tau_new > 0):
                Z_new = Z + lam * step[:N * d].reshape(N, d)
                # a long trial duration may overflow the growing modes: an inf/NaN
                # residual is rejected by the comparison below, and the step halved
                with np.errstate(over="ignore", invalid="ignore"):
                    res_new, ends_new = _residual(flow, Z_new, tau_new, regions, gconst)
                    norm_new = np.linalg.norm(res_new)
                if norm_new < (1 - 1e-4 * lam) * norm or lam < 1e-3 and norm_new < norm:
                    break
            lam /= 2
        else:
            raise ShootingError("Newton's method made no progress (no orbit near the start)")
        Z, tau, res, ends = Z_new, tau_new, res_new, ends_new
        norm = np.linalg.norm(res)
    if norm <= 1e3 * RESIDUAL_RTOL * scale * np.sqrt(res.size) and \
            np.min(tau) > MIN_DURATION * np.sum(tau):
        return Z, tau, max_iter
    raise ShootingError(f"Newton's method did not converge in {max_iter} iterations "
                        f"(residual {norm / scale:.2e} of the state scale)")


def split_at_crossings(flow, states, taus, regions, crossings):
    """A start with more switches: cut segment ``i`` at its extra crossings
    ``crossings[i]`` (times inside it), evaluated on the candidate's own flow."""
    new_states, new_taus, new_regions = [], [], []
    for i, (z, tau, r) in enumerate(zip(states, taus, regions)):
        cuts = [0.0] + sorted(crossings[i]) + [tau]
        for j in range(len(cuts) - 1):
            start = z if j == 0 else flow.propagate(r, z, cuts[j])
            new_states.append(start)
            new_taus.append(cuts[j + 1] - cuts[j])
            new_regions.append(r if j % 2 == 0 else 1 - r)
    if len(new_regions) % 2:
        raise ShootingError("an odd number of switches cannot close an orbit")
    # after a cut the region flips; keep the alternation consistent from the start
    new_regions = [new_regions[0] if k % 2 == 0 else 1 - new_regions[0]
                   for k in range(len(new_regions))]
    return new_states, new_taus, new_regions


def heaviside_start(flow, chain, forcing, mode: int, amplitude: float):
    """Two-switch start from the averaged mode-``mode`` cycle ``y_k = A cos theta``:
    ``x_n = Phi_nk A cos theta`` crosses ``-x0`` upwards (into region 1) at
    ``theta = -arccos(-delta)``, ``delta = x0/(Phi_nk A)``; region 1 is kept for the
    phase interval ``2 arccos(-delta)``."""
    k = mode - 1
    w = chain.omega[k]
    delta = forcing.x0 / (chain.tip[k] * amplitude)
    arc = float(np.arccos(np.clip(-delta, -1, 1)))
    theta = -arc
    y = np.zeros(chain.n)
    yd = np.zeros(chain.n)
    y[k] = amplitude * np.cos(theta)
    yd[k] = -amplitude * w * np.sin(theta)
    x, v = chain.from_modal(y, yd)
    z = np.concatenate([x, v])
    z[chain.n - 1] = -forcing.x0
    taus = [2 * arc / w, 2 * (np.pi - arc) / w]
    return [z, flow.propagate(1, z, taus[0])], taus, [1, 0]


def start_from_run(flow, chain, forcing, z_start, period_guess: float, periods: int = 60):
    """Switch states and durations of the last period of a simulated run from
    ``z_start``: the smallest even number of switches after which the run's state
    returns (within a decade of the best return), so that a cycle is never taken for a repetition of
    a shorter one; the caller checks the period against the mode's."""
    from ..simulation.simulate import simulate

    n = chain.n
    T_run = periods * period_guess
    res = simulate(chain, forcing, z_start[:n], z_start[n:], (0.0, T_run))
    ts = res.t_switch
    if ts.size < 8:
        raise ShootingError("the simulated run switched fewer than 8 times")
    x_b, v_b = res.state_at([ts[-1]])
    z_b = np.concatenate([x_b[:, 0], v_b[:, 0]])
    errors = {}
    for N in range(2, min(ts.size // 2, 40), 2):
        x_a, v_a = res.state_at([ts[-1 - N]])
        errors[N] = np.linalg.norm(np.concatenate([x_a[:, 0], v_a[:, 0]]) - z_b) / np.linalg.norm(z_b)
    if not errors or min(errors.values()) > 1e-2:
        raise ShootingError("the simulated run did not settle on a cycle")
    # the shortest return within a decade of the best (a run still settling returns
    # only approximately; a repetition of a shorter cycle returns as well as it)
    good = max(10 * min(errors.values()), 1e-6)
    best = (None, min(N for N, e in errors.items() if e <= good))
    N = best[1]
    times = ts[-1 - N:]
    x, v = res.state_at(times[:-1])
    states = list(np.vstack([x, v]).T)
    taus = list(np.diff(times))
    xm, vm = res.state_at([0.5 * (times[0] + times[1])])
    r0 = 1 if flow.g(np.concatenate([xm[:, 0], vm[:, 0]])) > 0 else 0
    regions = [r0 if i % 2 == 0 else 1 - r0 for i in range(N)]
    return states, taus, regions
