"""Screening a chain for near resonances: which mode pairs lie near a low-order frequency
ratio, whether the resonant flow changes the paper's stability letters there (the locking
width), the stability code with that check, and the warning it raises."""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .._util.results import Results
from .._util.validation import ArgumentTypeError, as_bool, as_positive_scalar
from ..model.checks import check_chain_forcing
from ..model.chain import AveragingValidityWarning, Chain
from ..averaging.axial import axial_eigenvalues, code_from_eigenvalues
from ..model.forcing import HeavisideForcing
from .flow import ResonantSlowFlow, check_order

#: Pairs closer than this many decay rates ``max(d_i, d_j)`` to a low-order ratio are
#: examined, and locking widths are searched below it.  Widths measured with
#: :func:`near_resonances` on the 2-DOF family of :func:`two_dof_chain` (beta = eps =
#: 0.02): sign 1:1 -- 0 for q <= 1.5, 5.0 at q = 1.9, 8.6 at q = 1.97 (the width grows
#: without bound as q -> 2, where the paper's own margin vanishes); sign 2:1 -- 0.46 at
#: q = 1.9; sign 3:1 -- 0 for q in 0.52..1.9.
LOCKING_SCAN = 20.0


@dataclass(frozen=True)
class NearResonance:
    """A mode pair close to a low-order frequency ratio, as found by :func:`near_resonances`.

    Attributes
    ----------
    modes : (int, int)
        1-based pair ``(i, j)``, ``omega_j > omega_i``.
    ratio : (int, int)
        ``(p, r)``: ``omega_j/omega_i ~ p/r``.
    frequency_ratio : float
    detuning : float
        ``r omega_j - p omega_i``.
    detuning_in_decay_rates : float
        ``|detuning| / max(d_i, d_j)``.
    locking_width : float
        Largest ``|detuning|`` (same units) at which the resonant flow's stability answer
        for the pair differs from the independent-phase one, 0 when it never does within
        ``LOCKING_SCAN`` decay rates; NaN when not computed (``widths=False``).
    independent, resonant : str
        Stability letters (``S``/``U``) of modes ``i`` and ``j``: independent phases (eqs.
        6-7, 13-14) and resonant flow at the chain's own detuning.
    prediction_holds : bool
        ``independent == resonant``.
    """

    modes: tuple
    ratio: tuple
    frequency_ratio: float
    detuning: float
    detuning_in_decay_rates: float
    locking_width: float
    independent: str
    resonant: str
    prediction_holds: bool

    def as_row(self) -> dict:
        """One table row: the pair, its ratio, detuning, locking width and both stability answers."""
        return {"modes": self.modes, "ratio": f"{self.ratio[0]}:{self.ratio[1]}",
                "frequency_ratio": self.frequency_ratio, "detuning": self.detuning,
                "detuning/decay": self.detuning_in_decay_rates, "locking_width": self.locking_width,
                "independent": self.independent, "resonant": self.resonant,
                "prediction_holds": self.prediction_holds}


def independent_code(chain: Chain, forcing) -> str:
    """The paper's stability letters per mode (eqs. 6-7, 13-14), without the resonance check."""
    return code_from_eigenvalues(axial_eigenvalues(chain, forcing))


def nearest_ratio(frequency_ratio: float, max_order: int) -> tuple:
    """The coprime ``(p, r)``, ``r <= p <= max_order``, closest to ``frequency_ratio`` in log
    (``max_order`` at most :data:`~saf_core.resonance.flow.MAX_ORDER`)."""
    frequency_ratio = as_positive_scalar(frequency_ratio, "frequency_ratio")
    max_order = check_order(max_order)
    best = None
    for p in range(1, max_order + 1):
        for r in range(1, p + 1):
            if math.gcd(p, r) != 1:
                continue
            gap = abs(math.log(frequency_ratio * r / p))
            if best is None or gap < best[0]:
                best = (gap, (p, r))
    return best[1]


def partner_is_driven(flow: ResonantSlowFlow, dominant: int) -> bool:
    """Whether the tip force of a ``dominant``-mode cycle has a harmonic at the partner's
    frequency: always at 1:1; at ``p:1`` for the slower mode when the force has a ``p``-th
    harmonic (Heaviside: every order; sign forcing, a square wave: odd ``p``); never for the
    faster mode of ``p:r`` with ``p > r`` (its harmonics all lie above the partner)."""
    p, r = flow.ratio
    if (p, r) == (1, 1):
        return True
    if dominant != flow.modes[0] or r != 1:
        return False
    return isinstance(flow.forcing, HeavisideForcing) or p % 2 == 1


def pair_letters(flow: ResonantSlowFlow, fallback: str) -> str:
    """``S``/``U`` for the pair's two modes from the flow's locked states.

    A mode whose cycle drives its partner (:func:`partner_is_driven`) has no cycle
    without it: it is ``S`` exactly when a stable locked state dominated by it exists.  A
    mode that does not drive its partner keeps its independent-phase letter from
    ``fallback`` (two letters, modes ``i, j``) unless a locked state dominated by it exists,
    which then decides.
    """
    states = flow.locked_points()
    letters = []
    for mode, old in zip(flow.modes, fallback):
        mine = [s for s in states if s.dominant == mode]
        if mine or partner_is_driven(flow, mode):
            letters.append("S" if any(s.stable for s in mine) else "U")
        else:
            letters.append(old)
    return "".join(letters)


def _candidate_pairs(chain: Chain, max_order: int):
    max_order = check_order(max_order)
    omega, d = chain.omega, chain.decay_rates
    for i in range(chain.n):
        for j in range(i + 1, chain.n):
            p, r = nearest_ratio(omega[j] / omega[i], max_order)
            delta = r * omega[j] - p * omega[i]
            yield i, j, (p, r), delta, abs(delta) / max(d[i], d[j])


def _locking_width(flow: ResonantSlowFlow, fallback: str, independent: str, rate: float,
                   steps: int = 12, refine: int = 5) -> float:
    """Largest ``|Delta|`` with an answer different from ``independent`` (geometric scan
    down from ``LOCKING_SCAN * rate``, then bisection in log)."""
    sign = 1.0 if flow.detuning >= 0 else -1.0
    grid = LOCKING_SCAN * rate * np.geomspace(1.0, 1e-2, steps)

    def differs(width):
        return pair_letters(flow.with_detuning(sign * width), fallback) != independent

    previous = None
    for w in grid:
        if differs(w):
            if previous is None:
                return float(w)
            lo, hi = w, previous  # differs at lo, agrees at hi
            for _ in range(refine):
                mid = math.sqrt(lo * hi)
                lo, hi = (mid, hi) if differs(mid) else (lo, mid)
            return float(math.sqrt(lo * hi))
        previous = w
    return 0.0


def near_resonances(chain: Chain, forcing, max_order: int = 3, *, widths: bool = True,
                    scan: float | None = None) -> Results:
    """Mode pairs near a low-order frequency ratio and what the resonant flow says there.

    Every pair ``i < j`` is matched to its nearest coprime ratio ``p/r`` with
    ``r <= p <= max_order``; pairs closer than ``scan`` decay rates (default
    ``LOCKING_SCAN``) of it are reported, with the stability of the pair's modes by the
    independent-phase criterion and by :class:`ResonantSlowFlow` at the chain's detuning.

    Parameters
    ----------
    chain, forcing
    max_order : int
        Largest ``p`` considered, at most :data:`~saf_core.resonance.flow.MAX_ORDER`.
    widths : bool
        Also compute each pair's locking width (a scan of the detuning: ~20 locked-state
        searches per pair).
    scan : float, optional
        Reporting range in decay rates ``max(d_i, d_j)``.

    Returns
    -------
    Results of NearResonance

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.two_dof_chain(1.05, 1.95, beta=0.02)
    >>> [(r.ratio, r.independent, r.resonant) for r in saf.near_resonances(ch, saf.SignForcing(0.02), widths=False)]
    [((1, 1), 'SS', 'US')]
    """
    check_chain_forcing(chain, forcing)
    max_order = check_order(max_order)
    widths = as_bool(widths, "widths")
    scan = LOCKING_SCAN if scan is None else as_positive_scalar(scan, "scan")
    code = independent_code(chain, forcing)
    rows = []
    for i, j, ratio, delta, in_rates in _candidate_pairs(chain, max_order):
        if in_rates >= scan:
            continue
        flow = ResonantSlowFlow(chain, forcing, (i + 1, j + 1), ratio)
        fallback = code[i] + code[j]
        resonant = pair_letters(flow, fallback)
        rate = max(chain.decay_rates[i], chain.decay_rates[j])
        width = _locking_width(flow, fallback, fallback, rate) / rate if widths else math.nan
        rows.append(NearResonance(modes=(i + 1, j + 1), ratio=ratio,
                                  frequency_ratio=float(chain.omega[j] / chain.omega[i]),
                                  detuning=float(delta), detuning_in_decay_rates=float(in_rates),
                                  locking_width=float(width), independent=fallback,
                                  resonant=resonant, prediction_holds=resonant == fallback))
    return Results(rows)


#: Two near pairs that share a mode, each closer than this many decay rates to its ratio,
#: make a cluster of three or more mutually locked modes, which a pair analysis cannot
#: describe: in the last six-mass chain of chapter 7 (modes 4, 5, 6 within 7 % of each
#: other) the exact motion settles on a three-mode locked cycle that neither the paper's
#: criterion nor the pair flow predicts (tests/test_resonant_simulation.py).  The value is
#: the scale of the widths in :data:`LOCKING_SCAN`'s notes.
CLUSTER_LINK = 5.0


def resonance_clusters(rows) -> tuple:
    """Groups (sorted mode tuples) of three or more modes linked by near pairs of ``rows``
    (:func:`near_resonances` results) closer than :data:`CLUSTER_LINK` decay rates."""
    if isinstance(rows, (str, bytes)) or not hasattr(rows, "__iter__"):
        raise ArgumentTypeError(f"`rows` must be near_resonances results, got {rows!r}")
    rows = list(rows)
    if not all(isinstance(row, NearResonance) for row in rows):
        raise ArgumentTypeError("`rows` must hold NearResonance records (near_resonances "
                                f"results), got {[type(r).__name__ for r in rows]}")
    parent = {}

    def root(m):
        while parent.setdefault(m, m) != m:
            m = parent[m]
        return m

    for row in rows:
        if row.detuning_in_decay_rates < CLUSTER_LINK:
            a, b = (root(m) for m in row.modes)
            parent[a] = b
    groups = {}
    for m in parent:
        groups.setdefault(root(m), []).append(m)
    return tuple(sorted(tuple(sorted(g)) for g in groups.values() if len(g) >= 3))


#: Largest ``p`` of the ratios ``p:r`` (``r <= p``) that :func:`locking_screen` examines:
#: 1:1, 2:1, 3:1 and 3:2, the orders whose locked states the package has checked against
#: the exact simulator (sign 1:1 and 3:1, Heaviside 1:1 and 2:1).
SCREEN_ORDER = 3


@dataclass(frozen=True)
class LockingScreen:
    """Verdict of :func:`locking_screen` on one chain under one forcing.

    Attributes
    ----------
    clear : bool
        No mode pair inside its locking width and no cluster of three or more locked modes:
        the paper's independent-phase stability letters hold for this chain.
    inside : tuple of NearResonance
        The pairs inside their locking width (``prediction_holds`` False).
    clusters : tuple of tuple
        Groups of :func:`resonance_clusters` linked by near-1:1 pairs.
    examined : Results of NearResonance
        Every pair close enough to a low-order ratio to be examined.
    """

    clear: bool
    inside: tuple
    clusters: tuple
    examined: Results

    def summary(self) -> str:
        """One line naming what makes the chain unclear (empty when it is clear)."""
        parts = [f"modes {r.modes[0]}-{r.modes[1]} at {r.ratio[0]}:{r.ratio[1]} "
                 f"({r.detuning_in_decay_rates:.3g} decay rates, letters {r.independent} -> "
                 f"{r.resonant})" for r in self.inside]
        parts += ["modes " + "-".join(map(str, group)) + " locked as a group"
                  for group in self.clusters]
        return "; ".join(parts)


def locking_screen(chain: Chain, forcing, max_order: int = SCREEN_ORDER) -> LockingScreen:
    """Whether any mode pair of ``chain`` lies inside its locking width.

    The locking width of a pair (:attr:`NearResonance.locking_width`) is the largest
    detuning ``|r omega_j - p omega_i|`` at which :class:`ResonantSlowFlow` gives the pair's
    modes other stability letters than the paper's independent-phase criterion (eqs. 6-8
    and Table 1 for sign forcing, Tables 3-4 for Heaviside forcing).  A pair is inside it
    when the two answers differ at the chain's *own* detuning, so the screen compares them
    there (:func:`near_resonances` with ``widths=False``: one locked-state search per
    examined pair, no scan of the detuning) and adds the cluster check of
    :func:`resonance_clusters`, where no pair analysis applies.  Clusters are formed from
    the near-1:1 pairs only, as in the warning of :func:`saf_core.stability_code`: the
    three-mode locking that motivates them was seen among modes within a few per cent of
    each other, while a chain of a 3:1 and a 3:2 pair (widths measured near zero) is
    ordinary in designed chains and is judged pair by pair.

    The verdict does not depend on the size of the forcing where the flow has no scale of
    its own: under sign forcing the resonant flow is unchanged when ``eps`` and every
    amplitude are multiplied by the same factor (the averages of ``sign`` are of degree
    0 in the amplitudes), so any ``eps`` gives the same verdict; under Heaviside forcing
    ``(A, x0)`` scale together, so only ``eps``, ``beta`` and the sign of ``x0`` matter.

    Parameters
    ----------
    chain : Chain
    forcing : SignForcing or HeavisideForcing
    max_order : int, optional
        Largest ``p`` of the ratios examined, default :data:`SCREEN_ORDER`.

    Returns
    -------
    LockingScreen

    Examples
    --------
    A 2-DOF chain with ``omega_2/omega_1 = 1.05`` near ``q = 2``: the locked mode-1 cycle is
    unstable where the paper's criterion calls both modes stable.

    >>> import saf_core as saf
    >>> from saf_core.resonance.screen import locking_screen
    >>> verdict = locking_screen(saf.two_dof_chain(1.05, 1.95, beta=0.02), saf.SignForcing(0.02))
    >>> verdict.clear, verdict.summary()
    (False, 'modes 1-2 at 1:1 (4.6 decay rates, letters SS -> US)')
    >>> locking_screen(saf.two_dof_chain(1.05, 1.5, beta=0.02), saf.SignForcing(0.02)).clear
    True
    """
    rows = near_resonances(chain, forcing, max_order, widths=False)
    inside = tuple(row for row in rows if not row.prediction_holds)
    clusters = resonance_clusters([row for row in rows if row.ratio == (1, 1)])
    return LockingScreen(clear=not inside and not clusters, inside=inside, clusters=clusters,
                         examined=rows)


def resonant_stability_code(chain: Chain, forcing, max_order: int = 3) -> str:
    """Stability letter per mode with every near resonance accounted for.

    Modes outside near-resonant pairs keep the paper's letter; a mode in one or more
    pairs of :func:`near_resonances` is ``S`` only if every such pair's resonant flow calls
    it stable (the locked state's Jacobian includes the growth of all other modes).  Modes
    of a :func:`resonance_clusters` group are marked ``?``: there the modes lock as a group
    and neither criterion applies.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.two_dof_chain(1.05, 1.95, beta=0.02)
    >>> saf.resonant_stability_code(ch, saf.SignForcing(0.02))
    'US'
    """
    code = list(independent_code(chain, forcing))
    rows = near_resonances(chain, forcing, max_order, widths=False)
    clustered = {m for group in resonance_clusters(rows) for m in group}
    verdict = {}
    for row in rows:
        for mode, letter in zip(row.modes, row.resonant):
            verdict[mode] = verdict.get(mode, True) and letter == "S"
    for mode, ok in verdict.items():
        code[mode - 1] = "?" if mode in clustered else ("S" if ok else "U")
    return "".join(code)


#: Order of the ratios that :func:`saf_core.stability_code` screens by default: 1:1 only.
#: The locking widths measured for 2:1 (0.46 decay rates) and 3:1 (0) are small, and
#: their general-path search costs seconds per pair; :func:`near_resonances` with
#: ``max_order=3`` examines them on request.
WARNING_ORDER = 1


def warn_if_resonant(chain: Chain, forcing, code: str, max_order: int = WARNING_ORDER) -> None:
    """Warn (``AveragingValidityWarning``) when a near resonance changes ``code``."""
    if not any(rates < LOCKING_SCAN for *_, rates in _candidate_pairs(chain, max_order)):
        return
    corrected = resonant_stability_code(chain, forcing, max_order)
    if corrected != code:
        unknown = ("; '?': modes locked as a group of three or more, where neither criterion "
                   "applies") if "?" in corrected else ""
        warnings.warn(
            f"near-resonant mode pairs change the stability code from {code!r} to {corrected!r}"
            f"{unknown}: the independent-phase averaging does not hold there; see "
            "saf_core.near_resonances and saf_core.resonant_stability_code",
            AveragingValidityWarning, stacklevel=3)


def stability_code(chain: Chain, forcing, check_resonances: bool = True) -> str:
    """One letter per mode, ``S`` if its single-mode limit cycle exists and is stable, else ``U``.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain([1, 0.05], [1, 0.79], beta=0.02)
    >>> saf.stability_code(ch, saf.SignForcing(0.02))
    'SS'

    Notes
    -----
    The letters assume independent modal phases.  When a mode pair lies within
    ``saf_core.resonance.screen.LOCKING_SCAN`` decay rates of a 1:1 ratio, the resonant slow flow
    of that pair is solved as well, and an
    :class:`AveragingValidityWarning` names the corrected code if it differs (see
    :func:`saf_core.resonant_stability_code`); ``check_resonances=False`` skips this.
    """
    code = code_from_eigenvalues(axial_eigenvalues(chain, forcing))
    if check_resonances:
        warn_if_resonant(chain, forcing, code)
    return code
