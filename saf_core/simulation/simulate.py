"""Exact event-driven simulation of the chain under sign or Heaviside tip forcing.

Eq. (1) with either forcing is piecewise linear (see :mod:`saf_core.simulation.switched`): each
segment between two switches of the discontinuity is a closed-form solution
(modal damped oscillators, or the eigen-decomposition of the first-order matrix of
the Heaviside region ``x_n > -x0`` whose damping matrix is ``C - eps e_n e_n^T``).  Only
the switching times are computed numerically, as roots of the closed-form switching
function, to a few ulps.  There is no step-size error, for any number of masses.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import kernel as _kernel
from .switched import SwitchedSystem, evaluate_segments, switched_system
from .._util.validation import (ArgumentTypeError, as_bool, as_finite_array, as_int,
                          as_positive_scalar)
from ..model.checks import check_chain, check_chain_forcing
from ..model.chain import Chain
from ..model.forcing import forcing_scale

#: The divergence rule (:func:`divergence_bounds`, shared with :mod:`saf_core.simulation.basins`):
#: a trajectory is declared diverged once the size of its state exceeds a factor times
#: the reference scale -- the larger of its initial state and a reference size.
#: :func:`simulate` uses this factor and the forcing's natural amplitude scale, so growth
#: (Heaviside q~ >= 2) is reported, never overflowed.
DIVERGENCE_FACTOR = 1e6
#: Default guard against Zeno behaviour: this many times the number of half periods
#: of the fastest eigenvalue in the time span (plus a floor).
ZENO_FACTOR = 50
_RECORD_CHUNK = 4096
#: Largest ``max_switches`` accepted (the compiled kernel counts in 64-bit integers).
MAX_SWITCHES_LIMIT = 2**62

_STATUS_FINISHED = _kernel.RUNNING
_STATUS = {_kernel.RUNNING: "finished", _kernel.DIVERGED: "diverged",
           _kernel.MAX_SWITCHES: "max_switches"}


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Trajectory of :func:`simulate`.

    Attributes
    ----------
    t : ndarray (k,)
        Output times: ``t_eval`` if given, else the start, every switch and the end
        (the end is the divergence / last switch time when the run stopped early).
    x, v : ndarray (n, k)
        Physical displacements and velocities at ``t``.
    t_switch : ndarray
        Times at which the discontinuity switched.
    n_switches : int
    status : str
        ``"finished"``, ``"diverged"`` or ``"max_switches"``.
    message : str
    t_final : float
        Time the integration reached (the divergence time for ``"diverged"``).
    x_final, v_final : ndarray (n,)
        State at ``t_final``.
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    t_switch: np.ndarray
    n_switches: int
    status: str
    message: str
    t_final: float
    x_final: np.ndarray
    v_final: np.ndarray
    _segments: tuple = field(default=(), repr=False)
    _system: SwitchedSystem | None = field(default=None, repr=False)

    def state_at(self, t):
        """Dense output: ``(x, v)`` of shape ``(n, len(t))`` at any times in
        ``[t0, t_final]``, evaluated from the closed-form segments.

        Examples
        --------
        >>> import saf_core as saf
        >>> ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.05)
        >>> res = saf.simulate(ch, saf.SignForcing(0.01), [0.0], [0.01], (0.0, 10.0))
        >>> x, v = res.state_at([res.t_switch[0]])
        >>> abs(float(v[0, 0])) < 1e-15
        True
        """
        if not self._segments:
            raise ValueError("`t`: dense output is kept only by a simulate run without "
                             "`t_eval`; evaluate the times through `t_eval` instead")
        t = np.atleast_1d(np.asarray(t, dtype=float))
        seg_t, seg_X, seg_r = self._segments
        if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(t < seg_t[0]) \
                or np.any(t > self.t_final):
            raise ValueError("`t` must be finite times inside [t0, t_final]")
        X = evaluate_segments(self._system, seg_t, seg_X, seg_r, t)
        n = self.x.shape[0]
        return X[:, :n].T.copy(), X[:, n:].T.copy()

    @property
    def success(self) -> bool:
        """True when the whole ``t_span`` was integrated."""
        return self.status == "finished"

    def to_frame(self):
        """Output samples as a :class:`pandas.DataFrame` (columns ``t, x1.., v1..``)."""
        import pandas as pd

        n = self.x.shape[0]
        data = {"t": self.t}
        data.update({f"x{i + 1}": self.x[i] for i in range(n)})
        data.update({f"v{i + 1}": self.v[i] for i in range(n)})
        return pd.DataFrame(data)


def as_state(value, n: int, name: str, batch: bool = False) -> np.ndarray:
    """``value`` as a float state of ``n`` coordinates (``(k, n)`` with ``batch``), or a ValueError
    naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be an array of numbers") from None
    if batch:
        arr = np.atleast_2d(arr)
        if arr.ndim != 2 or arr.shape[1] != n:
            raise ValueError(f"`{name}` must have shape (n_ics, {n}), got {np.shape(value)}")
    elif arr.shape != (n,):
        raise ValueError(f"`{name}` must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be finite")
    return arr


def _as_t_span(t_span):
    try:
        t0, t1 = (float(v) for v in t_span)
    except (TypeError, ValueError):
        raise ValueError(f"`t_span` must be a pair (t0, t1), got {t_span!r}") from None
    if not (np.isfinite(t0) and np.isfinite(t1)) or t1 <= t0:
        raise ValueError(f"`t_span` must be finite with t1 > t0, got {t_span!r}")
    return t0, t1


def divergence_bounds(sys: SwitchedSystem, X0: np.ndarray, scale: float,
                      factor: float = DIVERGENCE_FACTOR) -> np.ndarray:
    """The divergence rule: per-trajectory bound on ``vnorm*sum|z|`` (see the kernel).

    ``factor * max(|X0 - Xeq|_inf, scale) * (1 + vnorm)`` for each initial state (row of
    ``X0``), i.e. ``factor`` times the larger of the start's size and the reference
    ``scale`` (1 when both vanish).  :func:`simulate` uses :data:`DIVERGENCE_FACTOR` and
    :func:`saf_core.model.forcing.forcing_scale`; a basin study uses its own factor and the
    sampling radius (:data:`saf_core.simulation.basins.BASIN_DIVERGENCE_FACTOR`).
    """
    size = np.max(np.abs(X0 - sys.Xeq[0]), axis=1)
    ref = np.maximum(size, scale)
    ref = np.where(ref > 0, ref, 1.0)
    return factor * ref * (1 + sys.vnorm)


def default_max_switches(sys: SwitchedSystem, duration: float) -> int:
    """Zeno guard used when ``max_switches`` is None."""
    fastest = float(np.max(np.abs(sys.mu)))
    return int(ZENO_FACTOR * (duration * fastest / np.pi + 1) + 10_000)


def simulate(chain: Chain, forcing, x0, v0, t_span, t_eval=None, max_switches=None,
             divergence_bound=None, record_switches=True) -> SimulationResult:
    """Integrate eq. (1) with a discontinuous tip force exactly (closed-form segments).

    Parameters
    ----------
    chain : Chain
    forcing : SignForcing or HeavisideForcing
    x0, v0 : array_like (n,)
        Initial displacements and velocities.
    t_span : (float, float)
        Start and end time.
    t_eval : array_like, optional
        Times (inside ``t_span``, sorted) at which to report the state; by default the
        start, every switch and the end.  After an early stop (divergence,
        ``max_switches``) only the times up to ``t_final`` are reported.
    max_switches : int, optional
        Stop with status ``"max_switches"`` after this many switches (Zeno guard).  By
        default a generous guard of ``50*(duration*max|mu|/pi + 1) + 10000``.
    divergence_bound : float, optional
        Size of the state (in displacement units) beyond which the run stops with status
        ``"diverged"``; default ``1e6`` times the larger of the initial state and the
        forcing's amplitude scale.
    record_switches : bool
        Keep the switch times in ``t_switch`` (8 bytes per switch).  With ``t_eval``
        given and ``record_switches=False`` memory stays O(len(t_eval)) however long
        the span (a 1e8 span with 1000 output times runs in well under 200 MB,
        ``make bench``); the closed-form segments are then not kept, so
        :meth:`SimulationResult.state_at` needs a run without ``t_eval``.

    Returns
    -------
    SimulationResult

    Notes
    -----
    *Switching.*  Sign forcing switches when the tip velocity changes sign, Heaviside
    forcing when ``x_n + x0`` does.  The switching function is sampled every eighth of
    the fastest period and each root is refined by Newton's method on the closed form.
    A sign change of ``x_n + x0``/``v_n`` that happens twice inside one sample interval
    is found through the interval's extremum.  A *grazing* contact (the switching
    function touches zero without changing sign, a double root) is not a switch; when
    rounding makes an exact tangency look like a crossing, it shows as a pair of
    switches a few ``1e-8`` apart, and the trajectory is the same to rounding.

    *Starting on the surface.*  The side is chosen by the time derivative of the
    switching function summed over both sides' flows (then the second derivative;
    region ``g > 0`` on a tie).  For the sign forcing the surface ``v_n = 0`` has a
    repelling sliding band, where the forcing-free tip acceleration is smaller than
    ``eps/m_n``: both flows leave the surface and the solution is not unique.  The
    simulator then leaves on the side of the forcing-free acceleration (the force
    pushes it further), so it never slides; a transversal arrival never lands in
    the band, since on arrival the relay always flips the force towards crossing.
    The Heaviside forcing has no sliding (eq. 17).

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.05)
    >>> res = saf.simulate(ch, saf.SignForcing(eps=0.01), [0.0], [0.01], (0.0, 10.0))
    >>> res.status, res.n_switches
    ('finished', 3)
    >>> [round(float(t), 6) for t in res.t_switch]
    [2.344426, 5.487001, 8.629576]
    """
    check_chain_forcing(chain, forcing)
    sys = switched_system(chain, forcing)
    n = chain.n
    x0 = as_state(x0, n, "x0")
    v0 = as_state(v0, n, "v0")
    t0, t1 = _as_t_span(t_span)
    if t_eval is not None:
        t_eval = as_finite_array(t_eval, "t_eval")
        if t_eval.ndim != 1:
            raise ValueError("`t_eval` must be a finite 1-D array")
        if np.any(np.diff(t_eval) < 0) or (t_eval.size and
                                           (t_eval[0] < t0 or t_eval[-1] > t1)):
            raise ValueError("`t_eval` must be sorted and lie inside `t_span`")
    if max_switches is None:
        max_switches = default_max_switches(sys, t1 - t0)
    else:
        max_switches = as_int(max_switches, "max_switches", minimum=1, maximum=MAX_SWITCHES_LIMIT)
    record_switches = as_bool(record_switches, "record_switches")
    X = np.concatenate([x0, v0])
    bound = (as_positive_scalar(divergence_bound, "divergence_bound") if divergence_bound is not None
             else divergence_bounds(sys, X[None], forcing_scale(chain, forcing))[0])
    r, surf = _kernel.choose_region(X, sys.A, sys.b, sys.gvec, sys.gconst)
    rec_t = np.empty(_RECORD_CHUNK)
    rec_X = np.empty((_RECORD_CHUNK, 2 * n))
    rec_r = np.empty(_RECORD_CHUNK, dtype=np.int64)
    # Segments are kept whole for the default output (every switch) and dense output;
    # with t_eval they are consumed chunk by chunk, so memory is O(len(t_eval)) plus the
    # switch times when record_switches.
    seg_t, seg_X, seg_r = [np.array([t0])], [X[None].copy()], [np.array([r])]
    switches = []
    if t_eval is not None:
        states = np.empty((t_eval.size, 2 * n))
        filled = 0
    t = t0
    n_sw = 0
    while True:
        status, t, r, surf, n_sw, n_rec, _nw, _tf, _tl = _kernel.advance(
            X, t, t1, r, surf, sys.kernel, bound, int(max_switches), n_sw, math.inf,
            rec_t, rec_X, rec_r)
        more = status == _kernel.BUFFER_FULL
        if record_switches:
            switches.append(rec_t[:n_rec].copy())
        if t_eval is None:
            seg_t.append(rec_t[:n_rec].copy())
            seg_X.append(rec_X[:n_rec].copy())
            seg_r.append(rec_r[:n_rec].copy())
        else:
            chunk_t = np.concatenate([seg_t[0], rec_t[:n_rec]])
            chunk_X = np.concatenate([seg_X[0], rec_X[:n_rec]])
            chunk_r = np.concatenate([seg_r[0], rec_r[:n_rec]])
            # times before the chunk's last switch are final; the rest wait for more
            upto = (int(np.searchsorted(t_eval, chunk_t[-1], side="left")) if more
                    else int(np.searchsorted(t_eval, t, side="right")))
            if status == _STATUS_FINISHED:
                upto = t_eval.size
            if upto > filled:
                states[filled:upto] = evaluate_segments(sys, chunk_t, chunk_X, chunk_r,
                                                        t_eval[filled:upto])
                filled = upto
            seg_t, seg_X, seg_r = [chunk_t[-1:]], [chunk_X[-1:]], [chunk_r[-1:]]
        if not more:
            break
    t_switch = np.concatenate(switches) if record_switches else np.empty(0)
    status_name = _STATUS[status]
    message = {
        "finished": "integrated over the whole t_span",
        "diverged": f"state grew beyond the divergence bound at t = {t:.6g}",
        "max_switches": f"stopped after max_switches = {max_switches} switches at t = {t:.6g}",
    }[status_name]
    if t_eval is None:
        seg_t = np.concatenate(seg_t)
        seg_X = np.concatenate(seg_X)
        seg_r = np.concatenate(seg_r)
        times = np.append(seg_t, t)
        states = np.vstack([seg_X, X])
        segments = (seg_t, seg_X, seg_r)
    else:
        times = t_eval[:filled]
        states = states[:filled]
        segments = ()
    return SimulationResult(t=times, x=states[:, :n].T.copy(), v=states[:, n:].T.copy(),
                            t_switch=t_switch, n_switches=int(n_sw), status=status_name,
                            message=message, t_final=float(t), x_final=X[:n].copy(),
                            v_final=X[n:].copy(), _segments=segments, _system=sys)


def modal_amplitudes(res, chain: Chain) -> np.ndarray:
    """Modal amplitudes ``A_i(t) = sqrt(y_i^2 + (ydot_i/omega_i)^2)`` of a trajectory.

    ``y = Phi^T M x`` are the modal coordinates of eq. (2); for a single free mode this
    is its oscillation amplitude.  ``res`` is a :class:`SimulationResult` or a pair
    ``(x, v)`` of arrays shaped ``(n, ...)``; the result has the shape of ``x``.

    Examples
    --------
    >>> import numpy as np, saf_core as saf
    >>> ch = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)
    >>> x, v = ch.from_modal([0.3, 0.0], [0.0, 0.0])
    >>> saf.modal_amplitudes((x, v), ch).round(12).tolist()
    [0.3, 0.0]
    """
    check_chain(chain)
    if isinstance(res, SimulationResult):
        x, v = res.x, res.v
    else:
        if isinstance(res, (str, bytes)) or not hasattr(res, "__len__") or len(res) != 2:
            raise ArgumentTypeError("`res` must be a SimulationResult or a pair (x, v), "
                                    f"got {type(res).__name__}")
        x, v = (as_finite_array(a, "res") for a in res)
    x, v = np.asarray(x, float), np.asarray(v, float)
    if x.shape != v.shape or x.ndim == 0 or x.shape[0] != chain.n:
        raise ValueError(f"`res` must hold x and v of shape ({chain.n}, ...) for this chain, "
                         f"got {x.shape} and {v.shape}")
    return amplitudes_and_modal_coordinates(chain, x, v)[0]


def amplitudes_and_modal_coordinates(chain: Chain, x, v):
    """``(A, y, ydot)``: the modal amplitudes of :func:`modal_amplitudes` with the modal
    coordinates ``y = Phi^T M x``, ``ydot = Phi^T M v`` (eq. 2) they come from, for
    callers that need both (the mixed-mode share of a labeller); ``x, v`` of shape
    ``(n, ...)``, already checked.

    Examples
    --------
    >>> import numpy as np, saf_core as saf
    >>> ch = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)
    >>> x, v = ch.from_modal([0.0, 0.0], [0.0, 0.2])
    >>> A, y, yd = amplitudes_and_modal_coordinates(ch, x, v)
    >>> bool(np.isclose(A[1], 0.2 / ch.omega[1])), bool(np.isclose(yd[1], 0.2))
    (True, True)
    """
    y, yd = chain.to_modal(x, v)
    w = chain.omega.reshape((-1,) + (1,) * (np.ndim(y) - 1))
    return np.sqrt(y**2 + (yd / w) ** 2), y, yd
