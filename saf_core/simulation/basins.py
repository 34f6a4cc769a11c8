"""Basins of attraction of the single-mode limit cycles, by exact simulation.

The paper checks its slow-flow predictions (Figs. 6, 8(a)-(c), 9) by simulating the
physical chain from many initial conditions -- half near the unstable origin, half
near the sphere of radius ``2 L_1`` of eq. (11) in modal amplitude space -- and
counting which single-mode limit cycle each one reaches.  This module does that with
the exact simulator of :mod:`saf_core.simulation.simulate`.

Labels: ``k`` (1-based) = the single-mode limit cycle of mode ``k``; ``-2``
(:data:`saf_core.simulation.mixed_modes.MIXED`) = steady mixed-mode motion, two or more
modes at their own frequencies; ``0`` = anything else (decayed to rest, not settled within
the time limit, not recognised); ``-1`` = diverged.
"""
from __future__ import annotations

import math
import os
from concurrent.futures import Executor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass

import numpy as np

from . import kernel as _kernel
from .._util.executor import executor_for
from .switched import switched_system
from .._util.validation import (as_bool, as_choice, as_count, as_int, as_positive_scalar,
                                as_scalar_in, as_seed)
from ..model.checks import check_chain_forcing
from ..model.chain import Chain
from ..averaging.axial import axial_amplitudes
from ..averaging.critical import amplitude_bounds
from ..model.forcing import SignForcing
from .labellers import LockedCycleLabeller, checked_labels
from .mixed_modes import MIXED
from .simulate import default_max_switches, divergence_bounds, modal_amplitudes

SCHEMES = ("paper", "uniform")
#: "Near the origin": modal amplitude radius below this fraction of 2 L_1.
NEAR_ORIGIN = 0.05
#: "Near the boundary": radius between this fraction of 2 L_1 and 2 L_1.
NEAR_BOUNDARY = 0.9
#: Factor of the divergence rule (:func:`saf_core.simulation.simulate.divergence_bounds`) in a basin
#: study: a run counts as diverged once its state is this many times larger than the
#: sampling radius (or its own start, if larger).  Smaller than the simulator's
#: :data:`saf_core.simulation.simulate.DIVERGENCE_FACTOR`: every attractor lies inside the ball.
BASIN_DIVERGENCE_FACTOR = 100.0


# -- initial conditions ------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class InitialConditions:
    """Initial states drawn by :func:`sample_initial_conditions`.

    Attributes
    ----------
    x, v : ndarray (n_ics, n)
        Physical displacements and velocities.
    amplitudes, phases : ndarray (n_ics, n)
        Modal amplitudes ``A_i`` and phases ``theta_i``: ``y_i = A_i cos(theta_i)``,
        ``ydot_i = -omega_i A_i sin(theta_i)``.
    radius : float
        Radius ``2 L_1`` of the sampled ball in modal amplitude space.
    scheme : str
    """

    x: np.ndarray
    v: np.ndarray
    amplitudes: np.ndarray
    phases: np.ndarray
    radius: float
    scheme: str

    def __len__(self) -> int:
        return self.x.shape[0]

    def to_frame(self):
        """One row per initial condition: ``A1.., theta1.., x1.., v1..``."""
        import pandas as pd

        n = self.x.shape[1]
        cols = {}
        for name, arr in (("A", self.amplitudes), ("theta", self.phases), ("x", self.x),
                          ("v", self.v)):
            cols.update({f"{name}{i + 1}": arr[:, i] for i in range(n)})
        return pd.DataFrame(cols)


#: Longest run a basin study accepts, in slowest decay times.
MAX_DECAY_TIMES = 1e6
#: Largest number of initial conditions one call samples (about 1 GB of states at n = 8).
MAX_ICS = 10_000_000



def default_radius(chain: Chain, forcing) -> float:
    """Radius of the sampled ball in modal amplitude space.

    Sign forcing: ``2 L_1`` with ``L_1`` from :func:`saf_core.averaging.critical.amplitude_bounds`
    (eq. 11).  Heaviside forcing has no such bound in the paper; the ball then has
    radius twice the largest single-mode amplitude ``A_k*`` (or ``2|x0|/min Phi_nk``
    when no mode has a limit cycle), which contains every single-mode cycle.
    """
    if isinstance(forcing, SignForcing):
        return 2 * float(np.asarray(amplitude_bounds(chain, forcing))[0])
    A_star = axial_amplitudes(chain, forcing)
    if np.any(np.isfinite(A_star)):
        return 2 * float(np.nanmax(A_star))
    return 2 * abs(forcing.x0) / float(np.min(chain.tip)) or 1.0


def sample_initial_conditions(chain: Chain, forcing, n: int = 1000, seed: int = 0,
                              scheme: str = "paper", radius=None) -> InitialConditions:
    """Random initial conditions in modal amplitude space (Section 2.3.3).

    ``scheme="paper"``: the first ``n//2`` have modal amplitude vectors of length below
    ``0.05 R`` (near the unstable origin), the rest lengths between ``0.9 R`` and ``R``
    (near the boundary of the region of eq. 11), with ``R = 2 L_1`` from
    :func:`saf_core.averaging.critical.amplitude_bounds`.  ``scheme="uniform"``: uniform in the
    ball of radius ``R``.  Directions are uniform on the non-negative part of the
    sphere, phases uniform in ``[0, 2 pi)``; the result is a deterministic function of
    ``seed``.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)
    >>> ics = saf.sample_initial_conditions(ch, saf.SignForcing(0.02), n=4, seed=1)
    >>> ics.x.shape, len(ics)
    ((4, 2), 4)
    >>> bool((ics.amplitudes[:2].sum(1) < ics.amplitudes[2:].sum(1)).all())
    True
    """
    check_chain_forcing(chain, forcing)
    n_ics = as_int(n, "n", minimum=1, maximum=MAX_ICS)
    as_choice(scheme, "scheme", SCHEMES)
    seed = as_seed(seed)
    R = default_radius(chain, forcing) if radius is None else as_positive_scalar(radius, "radius")
    rng = np.random.default_rng(seed)
    dim = chain.n
    direction = np.abs(rng.standard_normal((n_ics, dim)))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    u = rng.random(n_ics)
    if scheme == "paper":
        near = np.arange(n_ics) < n_ics // 2
        # uniform in volume inside each shell
        lo = np.where(near, 0.0, NEAR_BOUNDARY * R)
        hi = np.where(near, NEAR_ORIGIN * R, R)
        rho = (lo**dim + u * (hi**dim - lo**dim)) ** (1 / dim)
    else:
        rho = R * u ** (1 / dim)
    A = direction * rho[:, None]
    theta = rng.uniform(0, 2 * np.pi, (n_ics, dim))
    y = A * np.cos(theta)
    yd = -A * chain.omega * np.sin(theta)
    x, v = chain.from_modal(y.T, yd.T)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
        raise ValueError(f"`radius` {R!r} is too large: the initial states overflow")
    return InitialConditions(x=x.T.copy(), v=v.T.copy(), amplitudes=A, phases=theta,
                             radius=R, scheme=scheme)


@dataclass(frozen=True)
class BasinSettings:
    """The settings of a basin study: how many initial conditions, sampled how, how long
    each run goes and when it stops (validated, frozen).

    Parameters
    ----------
    n_ics : int
        Number of initial conditions :func:`sample_initial_conditions` draws (at most
        ``MAX_ICS``); like ``seed`` and ``scheme``, not used when :func:`basin_fractions`
        is given its initial conditions.
    seed : int
        Seed of that sample.
    scheme : {"paper", "uniform"}
        Sampling scheme, see :func:`sample_initial_conditions`.
    t_max : float
        Time limit, in slowest decay times (:func:`slowest_decay_time`).
    window : float
        Check interval, in slowest decay times (at most ``t_max``); the dominant
        frequency handed to the labeller is measured over the last interval.
    settle : bool
        Stop a run once its label has settled: the same positive label at
        ``settle_checks`` consecutive checks.  Otherwise every run goes to ``t_max``.
    settle_checks : int
        Consecutive checks with the same positive label after which a run stops there
        (with ``settle``).
    settle_modes : tuple of int or None
        With ``settle``, the modes (1-based) on whose cycles a run may stop early; a run
        labelled with any other mode, or mixed, goes on to ``t_max``.  None: every mode,
        and mixed motion after ``mixed_checks``.  A cycle that is unstable but only slowly
        so holds a run near it for several checks before letting it go, so that a run
        stopped there is miscounted; restricting the early stop to the modes whose exact
        cycle is stable (:func:`saf_core.exact_stability_code`) avoids it at a fraction of
        the cost of running every start to ``t_max`` (chapter "Beyond the paper").
    max_switches : int or None
        Zeno guard per run (label 0 when hit); None: the simulator's default guard.
    mixed_checks : int
        Consecutive checks a run must be labelled mixed
        (:data:`~saf_core.simulation.mixed_modes.MIXED`) before it stops there: 12 slowest
        decay times by default, the span over which the mixed motion of the sign map's
        cell (2.15, 0.65) was first seen to persist.

    Examples
    --------
    >>> BasinSettings(t_max=20.0).window
    1.0
    >>> BasinSettings(settle_modes=[3, 1]).settle_modes
    (1, 3)
    """

    n_ics: int = 1000
    seed: int = 0
    scheme: str = "paper"
    t_max: float = 40.0
    window: float = 1.0
    settle: bool = True
    settle_checks: int = 3
    settle_modes: tuple | None = None
    max_switches: int | None = None
    mixed_checks: int = 12

    def __post_init__(self):
        object.__setattr__(self, "n_ics", as_int(self.n_ics, "n_ics", minimum=1, maximum=MAX_ICS))
        object.__setattr__(self, "seed", as_seed(self.seed))
        as_choice(self.scheme, "scheme", SCHEMES)
        object.__setattr__(self, "t_max", as_scalar_in(self.t_max, "t_max", 0.0, MAX_DECAY_TIMES,
                                                       closed="right"))
        object.__setattr__(self, "window", as_positive_scalar(self.window, "window"))
        object.__setattr__(self, "settle", as_bool(self.settle, "settle"))
        object.__setattr__(self, "settle_checks", as_count(self.settle_checks, "settle_checks"))
        object.__setattr__(self, "mixed_checks", as_count(self.mixed_checks, "mixed_checks"))
        if self.settle_modes is not None:
            object.__setattr__(self, "settle_modes", _as_modes(self.settle_modes))
        if self.max_switches is not None:
            object.__setattr__(self, "max_switches", as_count(self.max_switches, "max_switches"))
        if self.window > self.t_max:
            raise ValueError("`window` must not exceed `t_max`")


def _as_modes(value) -> tuple:
    """``settle_modes`` as a sorted tuple of distinct mode numbers >= 1."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise TypeError(f"`settle_modes` must be a sequence of mode numbers, got {value!r}")
    modes = tuple(sorted(as_int(m, "settle_modes", minimum=1) for m in value))
    if len(set(modes)) != len(modes):
        raise ValueError(f"`settle_modes` names a mode twice: {list(value)!r}")
    return modes


def slowest_decay_time(chain: Chain) -> float:
    """``max_i 2/(beta omega_i^2)``: the e-folding time of the slowest modal amplitude
    (the linear part of eq. 2)."""
    return float(1.0 / np.min(chain.decay_rates))


def _run_block(ch: Chain, forcing, X0: np.ndarray, settings: BasinSettings, labeller,
               scale: float) -> dict:
    """Simulate one block of initial states until labelled; returns per-IC arrays.

    ``scale`` is the sampling radius: every attractor lies well inside the sampled
    ball, so far outside it is divergence (:func:`saf_core.simulation.simulate.divergence_bounds`)."""
    sys = switched_system(ch, forcing)
    n = ch.n
    N = X0.shape[0]
    X = np.ascontiguousarray(X0, dtype=float).copy()
    t = np.zeros(N)
    r = np.empty(N, dtype=np.int64)
    surf = np.empty(N, dtype=np.bool_)
    for i in range(N):
        r[i], surf[i] = _kernel.choose_region(X[i], sys.A, sys.b, sys.gvec, sys.gconst)
    status = np.zeros(N, dtype=np.int64)
    nsw = np.zeros(N, dtype=np.int64)
    nwin = np.zeros(N, dtype=np.int64)
    tfirst = np.full(N, np.nan)
    tlast = np.full(N, np.nan)
    tau = slowest_decay_time(ch)
    T_max = settings.t_max * tau
    chunk = settings.window * tau
    bound = divergence_bounds(sys, X, scale, BASIN_DIVERGENCE_FACTOR)
    max_sw = (default_max_switches(sys, T_max) if settings.max_switches is None
              else settings.max_switches)
    labels = np.zeros(N, dtype=np.int64)
    freq = np.full(N, np.nan)
    streak = np.zeros(N, dtype=np.int64)
    done = np.zeros(N, dtype=bool)
    settled = np.zeros(N, dtype=bool)
    n_checks = max(1, math.ceil(settings.t_max / settings.window - 1e-9))
    for c in range(1, n_checks + 1):
        t_end = min(c * chunk, T_max)
        idx = np.flatnonzero(~done)
        if idx.size == 0:
            break
        nwin[idx] = 0
        _kernel.advance_batch(X, t, r, surf, status, nsw, nwin, tfirst, tlast, t_end,
                              t_end - chunk, sys.kernel, bound, int(max_sw), idx)
        k = nwin[idx]
        with np.errstate(invalid="ignore", divide="ignore"):
            f = np.where(k >= 3, np.pi * (k - 1) / (tlast[idx] - tfirst[idx]), np.nan)
        freq[idx] = f
        lab = checked_labels(labeller, labeller.label_states(X[idx, :n], X[idx, n:], f),
                             idx.size, n).copy()
        st = status[idx]
        lab[st == _kernel.DIVERGED] = -1
        lab[st == _kernel.MAX_SWITCHES] = 0
        named = (lab > 0) | (lab == MIXED)
        same = (lab == labels[idx]) & named
        streak[idx] = np.where(same, streak[idx] + 1, np.where(named, 1, 0))
        labels[idx] = lab
        stop = st != _kernel.RUNNING
        if settings.settle:
            # steady mixed motion must persist longer before the run stops on it
            need = np.where(lab == MIXED, max(settings.settle_checks, settings.mixed_checks),
                            settings.settle_checks)
            now_settled = streak[idx] >= need
            if settings.settle_modes is not None:
                now_settled &= np.isin(lab, settings.settle_modes)
            settled[idx[now_settled]] = True
            stop |= now_settled
        done[idx[stop]] = True
    amps = modal_amplitudes((X[:, :n].T, X[:, n:].T), ch).T
    return {"labels": labels, "amplitudes": amps, "frequency": freq, "t_final": t,
            "n_switches": nsw, "settled": settled, "status": status}


@dataclass(frozen=True, eq=False)
class BasinResult:
    """Outcome of :func:`basin_fractions`.

    Attributes
    ----------
    fractions, stderr, counts : dict
        Per label (-2 mixed, -1, 0, 1..n, every key present): fraction ``f`` of the initial
        conditions, its binomial standard error ``sqrt(f(1-f)/N)``, and the count.
    labels : ndarray (N,)
        Per initial condition: ``k`` = limit cycle of mode ``k``, -2 = mixed-mode motion,
        0 = other / not settled, -1 = diverged.
    amplitudes : ndarray (N, n)
        Modal amplitudes at the end of each run.
    frequency : ndarray (N,)
        Dominant angular frequency over the last check interval (from switch counts).
    t_final : ndarray (N,)
        Time each run stopped (earlier than the limit once its label had settled).
    settled : ndarray of bool (N,)
    n_switches : ndarray (N,)
    initial : InitialConditions
    A_star : ndarray (n,)
        Predicted single-mode amplitudes used by the labels.
    decay_time : float
        Slowest modal decay time ``2/(beta omega_1^2)``; ``t_max`` is in these units.
    t_max : float
    locked_cycles : tuple of LockedState
        Phase-locked cycles the labeller recognised (:class:`LockedCycleLabeller`): label
        ``k`` then also stands for the locked cycle dominated by mode ``k``, which carries
        its partner (see :attr:`locked_modes`).
    """

    fractions: dict
    stderr: dict
    counts: dict
    labels: np.ndarray
    amplitudes: np.ndarray
    frequency: np.ndarray
    t_final: np.ndarray
    settled: np.ndarray
    n_switches: np.ndarray
    initial: InitialConditions
    A_star: np.ndarray
    decay_time: float
    t_max: float
    locked_cycles: tuple = ()

    @property
    def locked_modes(self) -> tuple:
        """Labels (modes) that denote a phase-locked cycle with a partner, not a single mode."""
        return tuple(sorted({s.dominant for s in self.locked_cycles}))

    @property
    def n_ics(self) -> int:
        """Number of initial conditions simulated."""
        return int(self.labels.size)

    @property
    def modes_reached(self) -> tuple:
        """Sorted modes (1-based) that at least one initial condition reached."""
        return tuple(int(k) for k in np.unique(self.labels) if k > 0)

    def to_frame(self):
        """One row per label: ``label, count, fraction, stderr``."""
        import pandas as pd

        keys = sorted(self.counts)
        return pd.DataFrame({"label": keys, "count": [self.counts[k] for k in keys],
                             "fraction": [self.fractions[k] for k in keys],
                             "stderr": [self.stderr[k] for k in keys],
                             "locked": [k in self.locked_modes for k in keys]})

    def per_ic_frame(self):
        """One row per initial condition: where it started (``A0_i, theta0_i, x0_i,
        v0_i``) and its outcome (label, final amplitudes ``A_i``, frequency, t_final)."""
        import pandas as pd

        n = self.amplitudes.shape[1]
        start = self.initial
        cols = {}
        for name, arr in (("A0_", start.amplitudes), ("theta0_", start.phases),
                          ("x0_", start.x), ("v0_", start.v)):
            cols.update({f"{name}{i + 1}": arr[:, i] for i in range(n)})
        cols.update({"label": self.labels, "frequency": self.frequency,
                     "t_final": self.t_final, "settled": self.settled,
                     "n_switches": self.n_switches})
        cols.update({f"A{i + 1}": self.amplitudes[:, i] for i in range(n)})
        return pd.DataFrame(cols)


def basin_fractions(chain: Chain, forcing, settings: BasinSettings | None = None, *,
                    ics: InitialConditions | None = None, labeller=None,
                    executor: Executor | None = None, n_workers: int | None = None,
                    progress: bool = True) -> BasinResult:
    """Fractions of initial conditions reaching each single-mode limit cycle.

    Three pieces: the initial conditions (``ics``, or ``settings.n_ics`` drawn by
    :func:`sample_initial_conditions`), a labeller mapping states to labels, and the
    orchestration here.  Each initial condition is simulated exactly and checked
    every ``settings.window`` slowest decay times ``2/(beta omega_1^2)``: its state is
    labelled (dominant frequency from the switches in the last interval).  A run stops
    once the same positive label was found at ``settings.settle_checks`` consecutive checks
    (``settings.settle``), or at ``settings.t_max`` decay times, where it keeps the label of
    its final state; a run that diverges (:func:`saf_core.simulation.simulate.divergence_bounds`
    with :data:`BASIN_DIVERGENCE_FACTOR` and the sampling radius) is labelled -1.

    Parameters
    ----------
    chain, forcing
    settings : BasinSettings, optional
        Sample size and run settings; default ``BasinSettings()``.
    ics : InitialConditions, optional
        The initial conditions; default ``sample_initial_conditions(chain, forcing,
        settings.n_ics, settings.seed, settings.scheme)``.
    labeller : optional
        An object with ``label_states`` (see :class:`~saf_core.simulation.labellers.LimitCycleLabeller`
        for the protocol); default
        :class:`LockedCycleLabeller(chain, forcing) <saf_core.simulation.labellers.LockedCycleLabeller>`
        -- single-mode and phase-locked cycles, with the default tolerances
        (pass ``LockedCycleLabeller(chain, forcing, amp_rtol=...)`` for others).
    executor : concurrent.futures.Executor, optional
        Where the blocks of initial conditions run; by default a thread pool of
        ``n_workers`` (default ``os.cpu_count()``) threads -- the compiled kernel
        releases the GIL.
    n_workers : int, optional
    progress : bool
        tqdm progress bar over initial conditions.

    Returns
    -------
    BasinResult

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.05)
    >>> bf = saf.basin_fractions(ch, saf.SignForcing(0.01), saf.BasinSettings(n_ics=8),
    ...                          progress=False)
    >>> bf.fractions[1], bf.counts[0]
    (1.0, 0)
    """
    check_chain_forcing(chain, forcing)
    progress = as_bool(progress, "progress")
    if settings is None:
        settings = BasinSettings()
    elif not isinstance(settings, BasinSettings):
        raise ValueError("`settings` must be a BasinSettings")
    if settings.settle_modes and settings.settle_modes[-1] > chain.n:
        raise ValueError(f"`settle_modes` {list(settings.settle_modes)} names a mode beyond "
                         f"the chain's {chain.n}")
    if labeller is None:
        labeller = LockedCycleLabeller(chain, forcing)
    elif not callable(getattr(labeller, "label_states", None)):
        raise ValueError("`labeller` must have a label_states(x, v, frequency) method")
    if ics is None:
        ics = sample_initial_conditions(chain, forcing, n=settings.n_ics, seed=settings.seed,
                                        scheme=settings.scheme)
    elif not isinstance(ics, InitialConditions):
        raise ValueError("`ics` must be an InitialConditions from sample_initial_conditions")
    elif ics.x.shape[1] != chain.n:
        raise ValueError(f"`ics` has {ics.x.shape[1]} coordinates, the chain {chain.n}")
    X = np.hstack([ics.x, ics.v])
    N = X.shape[0]
    radius = float(ics.radius if ics.radius > 0 else default_radius(chain, forcing))
    if n_workers is not None:
        n_workers = as_int(n_workers, "n_workers", minimum=1, maximum=1024)
    workers = n_workers or os.cpu_count() or 1
    n_blocks = min(N, 4 * workers) if workers > 1 else min(N, 8)
    blocks = np.array_split(np.arange(N), n_blocks)
    from tqdm.auto import tqdm

    results = [None] * len(blocks)
    with executor_for(executor, ThreadPoolExecutor, workers) as pool:
        futures = {pool.submit(_run_block, chain, forcing, X[b], settings, labeller, radius): i
                   for i, b in enumerate(blocks)}
        with tqdm(total=N, unit="IC", disable=not progress, desc="basins") as bar:
            for fut in as_completed(futures):
                i = futures[fut]
                results[i] = fut.result()
                bar.update(blocks[i].size)
    merged = {key: np.concatenate([res[key] for res in results]) for key in results[0]}
    labels = merged["labels"]
    keys = sorted(set(range(-1, chain.n + 1)) | {MIXED} | {int(k) for k in np.unique(labels)})
    counts = {k: int(np.sum(labels == k)) for k in keys}
    fractions = {k: counts[k] / N for k in keys}
    stderr = {k: math.sqrt(fractions[k] * (1 - fractions[k]) / N) for k in keys}
    return BasinResult(fractions=fractions, stderr=stderr, counts=counts, labels=labels,
                       amplitudes=merged["amplitudes"], frequency=merged["frequency"],
                       t_final=merged["t_final"], settled=merged["settled"],
                       n_switches=merged["n_switches"], initial=ics,
                       A_star=axial_amplitudes(chain, forcing), decay_time=slowest_decay_time(chain),
                       t_max=settings.t_max,
                       locked_cycles=tuple(getattr(labeller, "locked_states", ())))
