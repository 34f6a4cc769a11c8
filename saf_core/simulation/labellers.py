"""Labels of simulated end states: which single-mode limit cycle (or locked cycle of a
near-resonant pair) a run has reached.

Labels: ``k`` (1-based) = the single-mode limit cycle of mode ``k``; ``-2``
(:data:`saf_core.simulation.mixed_modes.MIXED`) = steady mixed-mode motion, two or more
modes at their own frequencies; ``0`` = anything else (decayed to rest, not settled within
the time limit, not recognised); ``-1`` = diverged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._util.validation import ArgumentTypeError, as_positive_scalar, as_real_array
from ..model.checks import check_chain_forcing
from ..model.chain import Chain
from ..averaging.axial import axial_amplitudes
from ..model.forcing import SignForcing
from ..resonance.flow import ResonantSlowFlow
from ..resonance.screen import near_resonances
from .mixed_modes import MIXED, MIXED_SHARE, tip_velocity_shares
from .simulate import (SimulationResult, amplitudes_and_modal_coordinates, as_state,
                       modal_amplitudes)

#: Default tolerances of the labels (:class:`LimitCycleLabeller`, :func:`label_attractor`):
#: a cycle's modal amplitude within ``AMP_RTOL`` of ``A_k*``, its dominant frequency within
#: ``FREQ_RTOL`` of ``omega_k``, every other mode at most ``OTHER_FACTOR`` times its forced level.
AMP_RTOL = 0.1
FREQ_RTOL = 0.01
OTHER_FACTOR = 3.0
#: Harmonics of the tip force summed in the forced-response level of a passive mode.
FORCED_HARMONICS = 25


def forced_levels(chain: Chain, forcing, A_star: np.ndarray) -> np.ndarray:
    """``U[k, j]``: modal amplitude of passive mode ``j`` forced by the tip force of the
    mode-``k`` limit cycle (as measured by :func:`modal_amplitudes`).

    The tip force is periodic with frequency ``omega_k`` and amplitude ``F0`` (``eps``
    for sign forcing, ``eps*Phi_nk*omega_k*A_k*`` for Heaviside); its harmonics are
    bounded by those of a square wave, ``4 F0/(pi m)``.  Each harmonic drives mode
    ``j`` through its damped receptance; ``max(1, m omega_k/omega_j)`` converts the
    response into the measured amplitude ``sqrt(y^2 + (ydot/omega_j)^2)``.
    """
    w = chain.omega
    n = chain.n
    m = np.arange(1, FORCED_HARMONICS + 1)
    if isinstance(forcing, SignForcing):
        F0 = np.full(n, forcing.eps)
        m = m[m % 2 == 1]
    else:
        F0 = forcing.eps * chain.tip * w * np.nan_to_num(A_star)
    U = np.zeros((n, n))
    for k in range(n):
        wf = m * w[k]
        for j in range(n):
            if j == k:
                continue
            rec = np.abs(w[j] ** 2 - wf**2 + 1j * chain.beta * w[j] ** 2 * wf)
            U[k, j] = np.sum(4 * F0[k] * chain.tip[j] / (np.pi * m) / rec * np.maximum(1, wf / w[j]))
    return U


def labels_from(A, freq, A_star, U, omega, amp_rtol, freq_rtol, other_factor):
    """Vectorised labelling of amplitude rows A (k, n) with dominant frequencies."""
    k_ics, n = A.shape
    labels = np.zeros(k_ics, dtype=np.int64)
    for k in range(n):
        if not np.isfinite(A_star[k]):
            continue
        ok = np.abs(A[:, k] / A_star[k] - 1) <= amp_rtol
        for j in range(n):
            if j != k:
                ok &= A[:, j] <= other_factor * U[k, j]
        with np.errstate(invalid="ignore"):
            ok &= np.abs(freq / omega[k] - 1) <= freq_rtol
        labels[ok] = k + 1
    return labels


@dataclass(frozen=True, eq=False)
class LimitCycleLabeller:
    """Maps a state, or a simulated run, to the single-mode limit cycle it sits on.

    Label ``k`` (1-based) when mode ``k`` has a predicted single-mode limit cycle of
    amplitude ``A_k*`` (:func:`saf_core.averaging.axial.axial_amplitudes`), its modal
    amplitude is within ``amp_rtol`` of ``A_k*``, every other mode is no larger than
    ``other_factor`` times its forced response to that cycle (:func:`forced_levels`)
    and the dominant angular frequency is within ``freq_rtol`` of ``omega_k``;
    otherwise 0.  A state that passes these tests, or one left at 0 whose frequency is
    that of the mode carrying most of the tip velocity, is labelled
    :data:`~saf_core.simulation.mixed_modes.MIXED` instead when some other mode carries a
    free oscillation -- not the response forced by that mode's cycle -- of more than
    ``mixed_share`` of its tip velocity
    (:func:`saf_core.simulation.mixed_modes.tip_velocity_shares`, issue #18): on the
    committed sign map such states had been counted as mode 1.

    Its subclass :class:`LockedCycleLabeller` is the default labeller of
    :func:`basin_fractions`.  Any object with the same
    two methods can replace it (the role of a mapper in Attractors.jl):

    * ``label_states(x, v, frequency) -> ndarray of int``: ``x, v`` of shape ``(k, n)``
      (physical displacements and velocities), ``frequency`` of shape ``(k,)`` (dominant
      angular frequency over the last check interval, NaN when unknown);
    * ``label_run(result) -> int`` for one :class:`~saf_core.simulation.simulate.SimulationResult`.

    Labels are integers from 0 to ``n``, or :data:`~saf_core.simulation.mixed_modes.MIXED`
    (:func:`basin_fractions` refuses others, naming the labeller): positive ones name
    attractors (a run stops once the same positive label was found at ``settle_checks``
    consecutive checks), ``0`` means "not identified", ``MIXED`` (``-2``) steady mixed-mode
    motion (a run stops on it after ``mixed_checks`` consecutive checks,
    :class:`~saf_core.simulation.basins.BasinSettings`), and ``-1`` is set by the
    orchestration for diverged runs.  The labeller must be picklable to run on a process
    pool or a cluster.

    Parameters
    ----------
    chain : Chain
    forcing : SignForcing or HeavisideForcing
    amp_rtol, freq_rtol, other_factor : float
        Tolerances of the criteria above (positive).
    mixed_share : float or None
        Free tip-velocity share above which a state is mixed
        (:data:`~saf_core.simulation.mixed_modes.MIXED_SHARE`); None: no mixed label.

    Examples
    --------
    >>> import numpy as np, saf_core as saf
    >>> ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.05)
    >>> labeller = saf.LimitCycleLabeller(ch, saf.SignForcing(0.01))
    >>> res = saf.simulate(ch, saf.SignForcing(0.01), [0.0], [0.01], (0.0, 1500.0))
    >>> labeller.label_run(res)
    1
    """

    chain: Chain
    forcing: object
    amp_rtol: float = AMP_RTOL
    freq_rtol: float = FREQ_RTOL
    other_factor: float = OTHER_FACTOR
    mixed_share: float | None = MIXED_SHARE

    def __post_init__(self):
        check_chain_forcing(self.chain, self.forcing)
        for name in ("amp_rtol", "freq_rtol", "other_factor"):
            object.__setattr__(self, name, as_positive_scalar(getattr(self, name), name))
        if self.mixed_share is not None:
            object.__setattr__(self, "mixed_share",
                               as_positive_scalar(self.mixed_share, "mixed_share"))
        A_star = axial_amplitudes(self.chain, self.forcing)
        object.__setattr__(self, "_A_star", A_star)
        object.__setattr__(self, "_levels", forced_levels(self.chain, self.forcing, A_star))

    @property
    def cycle_amplitudes(self) -> np.ndarray:
        """``A_k*`` per mode (:func:`~saf_core.axial_amplitudes`; NaN: no cycle)."""
        return self._A_star

    @property
    def levels(self) -> np.ndarray:
        """``U[k, j]``: forced level of mode ``j`` on the cycle of mode ``k``
        (:func:`forced_levels`)."""
        return self._levels

    def label_states(self, x, v, frequency=None) -> np.ndarray:
        """Labels of the states ``(x[i], v[i])`` with dominant frequencies ``frequency[i]``
        (NaN or missing fails the frequency test)."""
        n = self.chain.n
        xs = as_state(x, n, "x", batch=True)
        vs = as_state(v, n, "v", batch=True)
        if vs.shape != xs.shape:
            raise ValueError(f"`v` must have the shape of `x`, {xs.shape}")
        if frequency is None:
            freq = np.full(xs.shape[0], np.nan)
        else:
            freq = as_real_array(frequency, "frequency")
            if freq.shape not in ((), (xs.shape[0],)):
                raise ValueError(f"`frequency` must have shape ({xs.shape[0]},) (one per state), "
                                 f"got {freq.shape}")
            freq = np.broadcast_to(freq, (xs.shape[0],))
        A, y, yd = (c.T for c in amplitudes_and_modal_coordinates(self.chain, xs.T, vs.T))
        labels = labels_from(A, freq, self._A_star, self._levels, self.chain.omega,
                              self.amp_rtol, self.freq_rtol, self.other_factor)
        single = labels > 0
        labels = self._locked_labels(A, labels)
        return self._mixed_labels(y, yd, A, freq, labels, single)

    def _locked_labels(self, A, labels):
        """Labels of states the single-mode criteria leave at 0 (none here)."""
        return labels

    def _mixed_labels(self, y, yd, A, freq, labels, single):
        """:data:`MIXED` for states on a mode's cycle by the single-mode criteria
        (``single``), or left at 0 with the frequency of the mode carrying most of the
        tip velocity, whose other modes carry a free share above ``mixed_share``
        (:func:`saf_core.simulation.mixed_modes.tip_velocity_shares`)."""
        if self.mixed_share is None:
            return labels
        w = self.chain.omega
        dominant = np.argmax(A * w * np.abs(self.chain.tip), axis=1)
        with np.errstate(invalid="ignore"):
            on_freq = np.abs(freq / w[dominant] - 1) <= self.freq_rtol
        mode = np.where(single, labels, dominant + 1)
        candidate = single | ((labels == 0) & on_freq & np.isfinite(self._A_star[dominant]))
        labels = labels.copy()
        for k in np.unique(mode[candidate]):
            idx = np.flatnonzero(candidate & (mode == k))
            shares = tip_velocity_shares(self.chain, self.forcing, y[idx], yd[idx], k, freq[idx])
            labels[idx[shares > self.mixed_share]] = MIXED
        return labels

    def label_run(self, result: SimulationResult) -> int:
        """Label of a run's final state, with the frequency from its switches in the last
        quarter of the run; a diverged run is labelled -1."""
        if not isinstance(result, SimulationResult):
            raise ArgumentTypeError(f"`result` must be a SimulationResult (from simulate), got "
                                    f"{type(result).__name__}")
        if result.status == "diverged":
            return -1
        ts = result.t_switch
        start = result.t[0] + 0.75 * (result.t_final - result.t[0])
        tail = ts[ts >= start]
        freq = np.pi * (tail.size - 1) / (tail[-1] - tail[0]) if tail.size >= 3 else np.nan
        return int(self.label_states(result.x_final[None], result.v_final[None], [freq])[0])



@dataclass(frozen=True, eq=False)
class LockedCycleLabeller(LimitCycleLabeller):
    """:class:`LimitCycleLabeller` that also recognises phase-locked cycles.

    Near a 1:1 frequency ratio (within :data:`saf_core.resonance.screen.LOCKING_SCAN` decay rates,
    ratios up to ``max_order``) a single-mode cycle carries its partner along: the stable
    locked states of :meth:`saf_core.ResonantSlowFlow.locked_points` replace it, often with
    the partner at 20 % or more of the dominant amplitude, far above the forced level the
    independent-phase labels allow.  A state the base criteria leave at 0 gets the label
    of a locked state's dominant mode when both pair amplitudes lie within ``amp_rtol``
    (relative to the dominant amplitude) of the locked ones and every mode outside the pair
    stays below ``other_factor`` times its forced level; the frequency test is not applied
    to locked states (the common frequency lies between the two modal ones).

    Attributes
    ----------
    locked_states : tuple of LockedState
        The stable locked states used, in the order they are tried.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.two_dof_chain(1.05, 1.5, beta=0.02)
    >>> labeller = saf.LockedCycleLabeller(ch, saf.SignForcing(0.02))
    >>> [s.label for s in labeller.locked_states]
    ['1<2', '2<1']
    >>> x, v = labeller.locked_states[0].initial_state(ch)
    >>> int(saf.LimitCycleLabeller(ch, saf.SignForcing(0.02)).label_states([x], [v])[0]), int(labeller.label_states([x], [v])[0])
    (0, 1)
    """

    max_order: int = 1

    def __post_init__(self):
        super().__post_init__()
        locked = []
        for row in near_resonances(self.chain, self.forcing, self.max_order, widths=False):
            flow = ResonantSlowFlow(self.chain, self.forcing, row.modes, row.ratio)
            locked.extend(s for s in flow.locked_points() if s.stable)
        object.__setattr__(self, "locked_states", tuple(locked))

    def _locked_labels(self, A, labels):
        if not self.locked_states or not np.any(labels == 0):
            return labels
        labels = labels.copy()
        n = self.chain.n
        for state in self.locked_states:
            pair = [m - 1 for m in state.modes]
            dom = state.dominant - 1
            ok = labels == 0
            ok &= np.all(np.abs(A[:, pair] - state.amplitudes[pair])
                         <= self.amp_rtol * state.amplitudes[dom], axis=1)
            for j in range(n):
                if j not in pair:
                    ok &= A[:, j] <= self.other_factor * self._levels[dom, j]
            labels[ok] = state.dominant
        return labels


def label_attractor(chain: Chain, forcing, x, v=None, frequency=None, *,
                    amp_rtol: float = AMP_RTOL, freq_rtol: float = FREQ_RTOL,
                    other_factor: float = OTHER_FACTOR,
                    mixed_share: float | None = MIXED_SHARE):
    """Label end states by the single-mode limit cycle they sit on (:class:`LimitCycleLabeller`).

    Parameters
    ----------
    chain, forcing
    x : SimulationResult or array_like (n,) or (k, n)
        A finished trajectory (see :meth:`LimitCycleLabeller.label_run`), or displacements.
    v : array_like, optional
        Velocities, same shape as ``x`` (when ``x`` is an array).
    frequency : float or array_like, optional
        Dominant angular frequency of each state (when ``x`` is an array); NaN or
        missing fails the frequency test.
    amp_rtol, freq_rtol, other_factor, mixed_share : float
        Tolerances, see :class:`LimitCycleLabeller`.

    Returns
    -------
    int or ndarray of int

    Examples
    --------
    >>> import numpy as np, saf_core as saf
    >>> ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.05)
    >>> res = saf.simulate(ch, saf.SignForcing(0.01), [0.0], [0.01], (0.0, 1500.0))
    >>> int(saf.label_attractor(ch, saf.SignForcing(0.01), res))
    1
    """
    labeller = LimitCycleLabeller(chain, forcing, amp_rtol, freq_rtol, other_factor, mixed_share)
    if isinstance(x, SimulationResult):
        return labeller.label_run(x)
    if v is None:
        raise ValueError("`v` is required when `x` is an array")
    labels = labeller.label_states(x, v, frequency)
    return int(labels[0]) if np.ndim(x) == 1 else labels


# -- basin study ----------------------------------------------------------------------


def checked_labels(labeller, raw, n_states: int, n_modes: int) -> np.ndarray:
    """The output of ``labeller.label_states`` for ``n_states`` states, checked against the
    protocol of :class:`LimitCycleLabeller`: one integer per state, each in ``0..n_modes``.
    Anything else is a ``ValueError`` naming the labeller (never a label silently made up,
    nor an ``IndexError`` later)."""
    who = f"`labeller` {type(labeller).__name__}.label_states"
    try:
        labels = np.asarray(raw)
    except (TypeError, ValueError):
        raise ValueError(f"{who} must return an array of integers, got {type(raw).__name__}") from None
    if labels.dtype.kind not in "iu":
        raise ValueError(f"{who} must return integers, got {labels.dtype} values "
                         f"{labels.ravel()[:3].tolist()}")
    if labels.shape != (n_states,):
        size = labels.size if labels.ndim == 1 else f"shape {labels.shape}"
        raise ValueError(f"{who} returned {size} labels for {n_states} states")
    bad = labels[((labels < 0) & (labels != MIXED)) | (labels > n_modes)]
    if bad.size:
        raise ValueError(f"{who} returned label {int(bad[0])}: labels must lie in 0..{n_modes} "
                         f"or be {MIXED} (0 = not identified, k = mode k, {MIXED} = steady "
                         "mixed-mode motion; -1 marks divergence and is set by basin_fractions)")
    return labels.astype(np.int64)
