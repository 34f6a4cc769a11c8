"""The paper's stability maps recomputed by exact simulation, cell by cell.

The paper predicts which single-mode limit cycles are stable from the slow flow
(Table 1 and Fig. 4 for sign forcing in the ``(q1, q2)`` plane of a 3-DOF chain;
Table 3 with eqs. 13-14 and Fig. 8(d) for Heaviside forcing in the ``(q~2, q~4)``
plane of a 4-DOF chain with ``q~1, q~3 < 1``) and checks it by simulation at a few
points.  Here every cell of a grid gets a chain designed for its centre
(:func:`saf_core.design_for_q` / :func:`saf_core.design_for_q_tilde`) and a basin study by exact
simulation (:func:`saf_core.simulation.basins.basin_fractions`); the cells run through
:func:`saf_core.studies.sweeps.sweep`, so a map is resumable and runs on a process pool or a
dask cluster.

Each cell is then *classified*: ``agree`` when the modes reached are exactly the
modes predicted stable; otherwise one or more reasons (column ``reason``), each the
outcome of a direct test on the cell's own runs:

``"tiny basin"``
    a predicted-stable mode that no sampled initial condition reached, although at
    least half of ``probe_ics`` initial conditions started close to its limit cycle
    (:data:`PROBE_SPREAD`) stay there: its basin exists but holds less than about
    ``3/n_ics`` of the sampled ball;
``"amplitude off"``
    runs (of the study, or probes of a missing mode) that end passing every test of
    mode ``k``'s label but the amplitude (frequency within ``freq_rtol`` of
    ``omega_k``, every other mode at most ``other_factor`` times its forced response)
    with ``A_k`` more than the label's ``amp_rtol`` (10 %) from the first-order
    prediction ``A_k*``, and that stay there: continued for
    :data:`CONTINUE` of the time limit, no modal amplitude moves by more than
    :data:`DRIFT` of the largest.  They sit on mode ``k``'s limit cycle, which
    first-order averaging places elsewhere (column ``amplitude_ratio``: median
    ``A_k/A_k*`` of those runs);
``"slow transient"``
    runs labelled 0 at the time limit (or probes of a missing mode) that are still
    moving: continued for :data:`CONTINUE` of the time limit, they reach a label or
    some modal amplitude moves by more than :data:`DRIFT` of the largest; or a reached
    mode that the prediction calls unstable, where the runs labelled with it leave it
    when continued to the time limit without the settle rule (the label had settled
    on a transient), or whose instability is too weak to show within the time limit:
    fewer than :data:`SLOW_EFOLDS` e-foldings (column ``efolds``), where runs put on
    weakly unstable cycles were measured to need more than that to leave them;
``"mixed-mode attractor"``
    runs that end on steady mixed-mode motion (label
    :data:`saf_core.simulation.mixed_modes.MIXED`: two or more modes at their own
    frequencies) and are still mixed when continued for :data:`CONTINUE` of the time
    limit (runs that leave it count as a slow transient); for a missing mode, probes
    started on its cycle that settle on such motion;
``"locked pair"``
    none of the direct tests explains the difference, and two modes of the cell's
    chain lie inside a computed locking width (column ``clear_of_locking`` False,
    :func:`saf_core.resonance.screen.locking_screen`): the resonant slow flow of the pair,
    not the independent-phase criterion, decides there;
``"unexplained"``
    none of the above.

Column ``mode_reasons`` keeps, for each missing or extra mode, the reasons found for that
mode (``"1:slow transient;3:tiny basin"``); ``run_reasons`` those of the runs labelled 0,
-1 or mixed; ``reason`` is their union.  :mod:`saf_core.studies.map_reasons` adds the exact
codes (issue #18) and reports which reasons discriminate.  Stores computed before
issue #18 gave ``"near resonance"`` where a frequency ratio lay within
:data:`NEAR_RESONANCE` of a harmonic (:func:`resonance_margin`, still a column); that test
also holds in most agreeing cells, so it is no longer a reason.

Initial conditions labelled 0 (not on one mode's cycle), -1 (diverged) or mixed are
reported with a reason too, even when the modes reached agree.  The continuation
checks run on at most ``probe_ics`` of the runs concerned (half of them for mixed runs).
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..simulation.basins import BasinSettings, InitialConditions, slowest_decay_time
from .._util.validation import as_count
from ..simulation.labellers import AMP_RTOL, FREQ_RTOL, OTHER_FACTOR, LimitCycleLabeller, labels_from
from ..model.chain import AveragingValidityWarning, Chain
from ..design.search import DEFAULT_SCREEN, SCREEN_MODES
from ..averaging.axial import axial_amplitudes, axial_eigenvalues, heaviside_delta_hat
from ..model.forcing import HeavisideForcing, SignForcing
from ..simulation.mixed_modes import MIXED
from ..resonance.screen import locking_screen
from .._util.validation import (ArgumentTypeError, as_choice, as_finite_scalar, as_int,
                                as_mapping, as_positive_scalar, as_seed)
from ..simulation.basins import MAX_ICS
from .cluster import is_dask_client, worker_count
from .store import store_path
from .sweeps import (MAX_POINTS, RUN_OPTIONS, ChainFromQ, ChainFromQTilde, basin_row,
                     check_study_options, read_store, study_basins, sweep)

#: A frequency ratio within this relative distance of a harmonic (see
#: :func:`resonance_margin`) counted as near resonance in stores computed before issue #18
#: (the designs keep 5-20 % where they can); kept for :mod:`saf_core.studies.map_reasons`,
#: which shows that the test does not discriminate.
NEAR_RESONANCE = 0.11
#: A predicted instability with fewer e-foldings than this over the time limit is slow.
#: Measured (``tools/slow_efolds_evidence.py``, output ``book/data/maps_slow_efolds.json``,
#: on the 10 x 10 and 8 x 8 maps): runs still on a predicted-unstable cycle at the time
#: limit of 40 decay times that left it later (by 120) took 7.4-18.5 e-foldings, all in
#: cells whose time limit holds 7.3; in every cell whose time limit holds 10.9 or more
#: no such run ever left.  Any value in (7.3, 10.9] separates the two.
SLOW_EFOLDS = 10.0
#: Continuation of the checks for "amplitude off" and "slow transient", as a fraction of
#: the time limit, and the relative amplitude change that counts as still moving.  The
#: instantaneous modal amplitudes of a settled cycle ripple: by up to 2 % under sign
#: forcing and 6 % on the Heaviside cycles near q~ = 2 (tests/test_simulated_maps.py).
CONTINUE = 0.25
DRIFT = 0.1
#: Relative spread of the probe initial conditions around a limit cycle (tiny-basin test).
PROBE_SPREAD = 0.05
REASONS = ("tiny basin", "mixed-mode attractor", "locked pair", "slow transient",
           "amplitude off", "unexplained")
#: Reasons of stores computed before issue #18 (still counted by :func:`agreement_summary`).
OLD_REASONS = ("near resonance",)


def resonance_margin(chain: Chain, forcing) -> float:
    """Smallest relative distance ``|r/k - 1|`` of any ``r = omega_j/omega_i`` (``j > i``)
    from an integer ``k`` that the forcing has harmonics at: odd integers for sign
    forcing (a square wave), every integer for Heaviside forcing (its offset ``x0``
    makes the force asymmetric)."""
    w = chain.omega
    if w.size < 2:
        return math.inf
    r = (w[None, :] / w[:, None])[np.triu_indices(w.size, 1)]
    k = np.arange(1, math.ceil(r.max()) + 2)
    if isinstance(forcing, SignForcing):
        k = k[k % 2 == 1]
    return float(np.min(np.abs(r[:, None] / k[None, :] - 1)))


def _modes_text(modes) -> str:
    return ",".join(str(int(k)) for k in sorted(modes))


def _probe_ics(ch: Chain, forcing, mode: int, n: int, seed: int) -> InitialConditions:
    """``n`` states near the limit cycle of ``mode`` (1-based): its amplitude within
    ``PROBE_SPREAD`` of ``A_k*``, the other modes at ``PROBE_SPREAD A_k*``, random phases."""
    rng = np.random.default_rng(seed)
    A_star = axial_amplitudes(ch, forcing)
    A = np.abs(rng.normal(0.0, PROBE_SPREAD, (n, ch.n))) * A_star[mode - 1]
    A[:, mode - 1] = A_star[mode - 1] * (1 + rng.uniform(-PROBE_SPREAD, PROBE_SPREAD, n))
    theta = rng.uniform(0, 2 * np.pi, (n, ch.n))
    x, v = ch.from_modal((A * np.cos(theta)).T, (-A * ch.omega * np.sin(theta)).T)
    return InitialConditions(x=x.T.copy(), v=v.T.copy(), amplitudes=A, phases=theta,
                             radius=2 * float(np.linalg.norm(A, axis=1).max()), scheme="probe")


def _off_prediction(ch: Chain, forcing, bf, amp_rtol: float, freq_rtol: float,
                    other_factor: float):
    """Runs labelled 0 that pass every test of the label of some mode ``k`` but the
    amplitude one (frequency within ``freq_rtol`` of ``omega_k``, every other mode at
    most ``other_factor`` times its forced response), with ``|A_k/A_k* - 1| >
    amp_rtol``: the mask and each run's ratio ``A_k/A_k*`` (NaN outside the mask)."""
    labeller = LimitCycleLabeller(ch, forcing, amp_rtol, freq_rtol, other_factor)
    k = labels_from(bf.amplitudes, bf.frequency, labeller.cycle_amplitudes, labeller.levels,
                     ch.omega, math.inf, freq_rtol, other_factor)
    ratio = np.full(k.size, np.nan)
    on = k > 0
    ratio[on] = bf.amplitudes[on, k[on] - 1] / labeller.cycle_amplitudes[k[on] - 1]
    with np.errstate(invalid="ignore"):
        off = (bf.labels == 0) & on & (np.abs(ratio - 1) > amp_rtol)
    return off, np.where(off, ratio, np.nan)


def _subset(ics: InitialConditions, idx) -> InitialConditions:
    return InitialConditions(x=ics.x[idx], v=ics.v[idx], amplitudes=ics.amplitudes[idx],
                             phases=ics.phases[idx], radius=ics.radius, scheme=ics.scheme)


def _continued(ch: Chain, forcing, bf, idx, options: dict, t_max: float):
    """Continue the runs ``idx`` of ``bf`` from the time limit ``t_max`` to
    ``(1 + CONTINUE) t_max`` without the settle rule (rerun from their initial
    conditions).  Returns, per run, the largest change of a modal amplitude relative to
    the largest amplitude at ``t_max``, and the label at the end."""
    idx = np.asarray(idx, dtype=int)
    if idx.size == 0:
        return np.zeros(0), np.zeros(0, dtype=np.int64)
    longer = study_basins(ch, forcing, options, _subset(bf.initial, idx), settle=False,
                          t_max=(1 + CONTINUE) * t_max)
    before = bf.amplitudes[idx]
    drift = np.max(np.abs(longer.amplitudes - before), axis=1) / np.max(before, axis=1)
    return drift, longer.labels


def _label0_reasons(ch, forcing, bf, off, options, settings, limit, locked) -> set:
    """Reasons for the runs of ``bf`` labelled 0 or -1 (``off`` from :func:`_off_prediction`),
    from at most ``limit`` continued runs of each kind."""
    reasons = set()
    t_max = settings.t_max
    off_idx = np.flatnonzero(off)[:limit]
    rest_idx = np.flatnonzero((bf.labels == 0) & ~off)[:limit]
    drift, later = _continued(ch, forcing, bf, np.concatenate([off_idx, rest_idx]), options,
                              t_max)
    if np.any(later == MIXED):
        reasons.add("mixed-mode attractor")
    moving = ((drift > DRIFT) | (later != 0)) & (later != MIXED)
    off_moving, rest_moving = moving[:off_idx.size], moving[off_idx.size:]
    off_still = ~off_moving & (later[:off_idx.size] != MIXED)
    rest_still = ~rest_moving & (later[off_idx.size:] != MIXED)
    if np.any(off_still):
        reasons.add("amplitude off")
    if np.any(off_moving) or np.any(rest_moving):
        reasons.add("slow transient")
    if np.any(rest_still) or np.any(bf.labels == -1):
        reasons.add("locked pair" if locked else "unexplained")
    return reasons


def _mixed_reasons(ch, forcing, bf, options, settings, limit) -> set:
    """Reasons for the runs of ``bf`` labelled :data:`~saf_core.simulation.mixed_modes.MIXED`: continued
    to ``(1 + CONTINUE) t_max`` without the settle rule, runs still mixed there make the
    cell's mixed motion a steady attractor; runs that left it for a cycle were a transient."""
    idx = np.flatnonzero(bf.labels == MIXED)[:max(1, limit // 2)]
    if idx.size == 0:
        return set()
    _, later = _continued(ch, forcing, bf, idx, options, settings.t_max)
    reasons = set()
    if np.any(later == MIXED):
        reasons.add("mixed-mode attractor")
    if np.any(later != MIXED):
        reasons.add("slow transient")
    return reasons


@dataclass(frozen=True)
class MapCellStudy:
    """Basin study of one map cell plus its classification against the prediction.

    ``options`` (keys of :data:`saf_core.studies.sweeps.STUDY_OPTIONS`) set the run
    settings and the labels' tolerances of :func:`saf_core.basin_fractions` (single-threaded
    inside a sweep); ``probe_ics`` initial conditions near each predicted-stable but
    unreached limit cycle decide between "tiny basin" and a cycle that does not
    attract in simulation.

    Examples
    --------
    >>> import saf_core as saf
    >>> from saf_core.studies.simulated_maps import MapCellStudy
    >>> ch = saf.design_for_q([1.0, 1.5], beta=0.02)
    >>> row = MapCellStudy(n_ics=6)(ch, saf.SignForcing(0.02))
    >>> row["predicted"], row["code"]
    ('1,2,3', 'SSS')
    """

    n_ics: int = 200
    seed: int = 0
    probe_ics: int = 8
    options: dict = field(default_factory=dict)

    def __post_init__(self):
        check_study_options(self.options)

    def basin_settings(self) -> BasinSettings:
        """The :class:`~saf_core.BasinSettings` of the cell's basin study."""
        return BasinSettings(n_ics=self.n_ics, seed=self.seed,
                             **{k: self.options[k] for k in RUN_OPTIONS if k in self.options})

    def tolerances(self) -> dict:
        """``amp_rtol``, ``freq_rtol``, ``other_factor`` of the cell's labels."""
        labeller = {"amp_rtol": AMP_RTOL, "freq_rtol": FREQ_RTOL, "other_factor": OTHER_FACTOR}
        return {k: self.options.get(k, v) for k, v in labeller.items()}

    def __call__(self, ch: Chain, forcing) -> dict:
        """The cell's store row: its basin study and the classification against the
        prediction."""
        options = self.options
        start = time.perf_counter()
        bf = study_basins(ch, forcing, options, n_ics=self.n_ics, seed=self.seed)
        with warnings.catch_warnings():
            # "code" is the paper's independent-phase prediction by design; a chain inside a
            # locking width is reported by the classification below ("locked pair"), so the
            # stability_code warning would only repeat it on the worker's stderr.
            warnings.simplefilter("ignore", AveragingValidityWarning)
            row = basin_row(ch, forcing, bf)
        predicted = {i + 1 for i, c in enumerate(row["code"]) if c == "S"}
        reached = set(bf.modes_reached)
        missing, extra = predicted - reached, reached - predicted
        margin = resonance_margin(ch, forcing)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            clear = locking_screen(ch, forcing).clear
        locked = not clear
        settings = self.basin_settings()
        tau = slowest_decay_time(ch)
        unsettled = float(np.mean((bf.labels == 0) & ~bf.settled))
        growth = axial_eigenvalues(ch, forcing)
        reasons = set()
        # the reasons found for each mode that is missing or extra (the disagreement itself)
        per_mode = {k: set() for k in sorted(missing | extra)}
        probe_hits, efolds = {}, {}
        amp_rtol, freq_rtol, other_factor = self.tolerances().values()
        ratios = []
        for k in sorted(missing):
            ics = _probe_ics(ch, forcing, k, self.probe_ics, self.seed + k)
            probe = study_basins(ch, forcing, options, ics)
            probe_hits[k] = probe.fractions[k]
            if probe.fractions[k] >= 0.5:
                per_mode[k].add("tiny basin")
                continue
            # Probes that left for another mode: that cycle does not attract here.
            if np.any((probe.labels > 0) & (probe.labels != k)):
                per_mode[k].add("locked pair" if locked else "unexplained")
            # Probes that settled on mixed motion: it took the cycle's place.
            per_mode[k] |= _mixed_reasons(ch, forcing, probe, options, settings, self.probe_ics)
            p_off, p_ratio = _off_prediction(ch, forcing, probe, amp_rtol, freq_rtol,
                                            other_factor)
            per_mode[k] |= _label0_reasons(ch, forcing, probe, p_off, options, settings,
                                           self.probe_ics, locked)
            ratios.append(p_ratio[p_off])
        for k in sorted(extra):
            # Run the initial conditions labelled k without the settle rule to the time
            # limit: if they leave, the label had settled on a transient.
            idx = np.flatnonzero(bf.labels == k)[:self.probe_ics]
            long = study_basins(ch, forcing, options, _subset(bf.initial, idx), settle=False)
            probe_hits[k] = long.fractions[k]
            rate = float(np.nanmax(growth[k - 1])) if np.any(np.isfinite(growth[k - 1])) else 0.0
            efolds[k] = rate * settings.t_max * tau
            if long.fractions[k] < 0.5 or efolds[k] < SLOW_EFOLDS:
                per_mode[k].add("slow transient")
            elif locked:
                per_mode[k].add("locked pair")
            else:
                per_mode[k].add("unexplained")
        off, off_ratio = _off_prediction(ch, forcing, bf, amp_rtol, freq_rtol, other_factor)
        if np.any((bf.labels == 0) | (bf.labels == -1)):
            reasons |= _label0_reasons(ch, forcing, bf, off, options, settings,
                                       self.probe_ics, locked)
        reasons |= _mixed_reasons(ch, forcing, bf, options, settings, self.probe_ics)
        mixed = bf.labels == MIXED
        A_star = axial_amplitudes(ch, forcing)
        with np.errstate(invalid="ignore", divide="ignore"):
            mixed_amps = (np.median(bf.amplitudes[mixed], axis=0) / A_star if np.any(mixed)
                          else np.full(ch.n, np.nan))
        runs = set(reasons)
        for found in per_mode.values():
            reasons |= found
        ratios.insert(0, off_ratio[off])
        ratios = np.concatenate(ratios)
        amp_ratio = float(np.median(ratios)) if ratios.size else math.nan
        row.update({
            "predicted": _modes_text(predicted), "agree": not missing and not extra,
            "missing": _modes_text(missing), "extra": _modes_text(extra),
            "reason": ";".join(r for r in REASONS if r in reasons),
            "mode_reasons": ";".join(f"{k}:" + "+".join(r for r in REASONS if r in found)
                                     for k, found in per_mode.items()),
            "run_reasons": ";".join(r for r in REASONS if r in runs),
            "mixed_amplitudes": ";".join(f"{a:.3g}" for a in mixed_amps),
            "unsettled": unsettled, "amplitude_off": float(np.mean(off)),
            "amplitude_ratio": amp_ratio, "resonance_margin": margin,
            "clear_of_locking": clear,
            "probe_fraction": ";".join(f"{k}:{v:g}" for k, v in probe_hits.items()),
            "efolds": ";".join(f"{k}:{v:.3g}" for k, v in efolds.items()),
            "t_mean": float(np.mean(bf.t_final) / tau), "beta": ch.beta,
            "seconds": time.perf_counter() - start,
        })
        row.update({f"m{i + 1}": float(m) for i, m in enumerate(ch.masses)})
        row.update({f"k{i + 1}": float(k) for i, k in enumerate(ch.stiffnesses)})
        return row


@dataclass(frozen=True)
class QuietDesigns:
    """A sweep builder (``ChainFromQ`` or ``ChainFromQTilde``) whose designs do not warn
    that no chain is clear of locking: :class:`MapCellStudy` records that verdict in the
    cell's row (``clear_of_locking``) instead of on the workers' stderr."""

    build: object

    def names(self, k):
        """Column names of a point's coordinates (those of the wrapped builder)."""
        return self.build.names(k)

    def check_point(self, point):
        """Refuse a point the wrapped builder refuses."""
        self.build.check_point(point)

    def __call__(self, point):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AveragingValidityWarning)
            return self.build(point)


# -- the two planes of the paper -------------------------------------------------------
#: Ranges of the maps: Fig. 4 (sign forcing) and Fig. 8(d) (Heaviside, 1 < q~ < 2).
PLANES = {
    "sign": {"range": (0.1, 3.1), "names": ("q1", "q2")},
    "heaviside": {"range": (1.0, 2.0), "names": ("qt2", "qt4")},
}


def cell_centres(lo: float, hi: float, n: int) -> np.ndarray:
    """Centres of ``n`` equal cells of ``[lo, hi]``.  For the default ranges and
    ``n = 30`` they avoid every boundary of Table 1 exactly (q1, q2 = 0.5, 2 and
    q2/q1 = 0.5, 2), where the prediction itself is marginal."""
    return lo + (np.arange(n) + 0.5) * (hi - lo) / n


@dataclass(frozen=True)
class MapSettings:
    """Everything that determines a simulated map (stored next to it as JSON)."""

    plane: str = "sign"
    n_cells: int = 30
    n_ics: int = 200
    seed: int = 0
    probe_ics: int = 8
    beta: float = 0.02
    eps: float = 0.02          # sign forcing; the Heaviside plane uses 0.05 (chapter 5)
    x0: float = 0.03
    options: dict = field(default_factory=dict)
    #: Extra keyword arguments of the design function (e.g. fewer ``n_starts`` for the
    #: ci coarse grid: other, equally admissible chains, found faster).
    design: dict = field(default_factory=dict)
    #: The designer's locking-width screen (``screen`` of :func:`saf_core.design_for_q`);
    #: stores written before it was recorded were designed with ``"off"``.
    screen: str = DEFAULT_SCREEN

    def __post_init__(self):
        # checked, not converted: the settings are stored and compared as given
        as_choice(self.plane, "plane", tuple(PLANES))
        as_int(self.n_cells, "n_cells", minimum=1, maximum=math.isqrt(MAX_POINTS))
        as_int(self.n_ics, "n_ics", minimum=1, maximum=MAX_ICS)
        as_int(self.probe_ics, "probe_ics", minimum=1, maximum=MAX_ICS)
        as_seed(self.seed)
        as_positive_scalar(self.beta, "beta")
        as_positive_scalar(self.eps, "eps")
        as_finite_scalar(self.x0, "x0")
        check_study_options(self.options)
        as_choice(self.screen, "screen", SCREEN_MODES)
        if "screen" in as_mapping(self.design, "design", "design options"):
            raise ValueError("`design` must not hold 'screen': give it as `screen`")
        self.builder()            # the design options, as the sweep's builder checks them

    @classmethod
    def from_stored(cls, stored: dict) -> "MapSettings":
        """The settings a store's JSON records (``screen`` ``"off"`` when it has none)."""
        if not isinstance(stored, dict):
            raise ArgumentTypeError(f"`stored` must be a dict of MapSettings fields (a map's "
                                    f"settings JSON), got {type(stored).__name__}")
        unknown = sorted(set(stored) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"`stored` has unknown settings {unknown}")
        return cls(**{"screen": "off", **stored})

    @classmethod
    def for_plane(cls, plane: str, **changes) -> "MapSettings":
        """Defaults of the book's chapters: eps 0.02 (sign, ch. 4), 0.05 (Heaviside, ch. 5)."""
        eps = {"sign": 0.02, "heaviside": 0.05}.get(plane, 0.02) if isinstance(plane, str) else 0.02
        return cls(plane=plane, **{"eps": eps, **changes})

    @property
    def axes(self):
        """The grid values of the two axes: cell centres of the plane's range."""
        lo, hi = PLANES[self.plane]["range"]
        grid = cell_centres(lo, hi, self.n_cells)
        return grid, grid

    @property
    def names(self):
        """Column names of the two axes in the store (``q1, q2`` or ``qt2, qt4``)."""
        return PLANES[self.plane]["names"]

    def points(self):
        """Every cell centre ``(x, y)`` of the grid, row by row."""
        x, y = self.axes
        return [(float(a), float(b)) for b in y for a in x]

    def builder(self):
        """The chain builder of the plane's points, wrapped in :class:`QuietDesigns`."""
        if self.plane == "sign":
            build = ChainFromQ(beta=self.beta, eps=self.eps,
                               design={**self.design, "screen": self.screen})
        else:
            build = ChainFromQTilde(n=4, modes=(2, 4), eps=self.eps, beta=self.beta,
                                    x0=self.x0, design={**self.design, "screen": self.screen})
        return QuietDesigns(build)

    def study(self) -> MapCellStudy:
        """The per-cell study: :class:`MapCellStudy` with these settings."""
        return MapCellStudy(n_ics=self.n_ics, seed=self.seed, probe_ics=self.probe_ics,
                            options=dict(self.options))

    def forcing(self):
        """The plane's forcing: sign forcing ``eps``, or Heaviside forcing ``(eps, x0)``."""
        if self.plane == "sign":
            return SignForcing(self.eps)
        return HeavisideForcing(self.eps, self.x0)

    def to_dict(self) -> dict:
        """The settings as a plain dict (what the store's JSON records)."""
        return dataclasses.asdict(self)


#: The coarse grids of the ci build (``make maps MAPS=ci`` and the chapters at
#: ``FIDELITY=ci``), per plane: 4 probes per cell and designs from 3 starts instead of 12
#: (other admissible chains than the full map's); 3 x 3 sign cells with 40 initial
#: conditions, 2 x 2 Heaviside cells with 20 (chosen when 3 x 3 Heaviside cells took 51 s
#: of CPU, most of it the basin labeller's locked-state search before that became a closed
#: form; the 2 x 2 grid now takes about 5 s, the sign grid about 3 s).
CI_GRID = {"sign": {"n_cells": 3, "n_ics": 40, "probe_ics": 4, "design": {"n_starts": 3}},
           "heaviside": {"n_cells": 2, "n_ics": 20, "probe_ics": 4, "design": {"n_starts": 3}}}


def coarse_map(plane: str):
    """The ci coarse grid of ``plane`` (:data:`CI_GRID`), computed in this process (one
    thread, as a notebook of the ci build runs next to another):
    ``(frame, MapSettings)``.

    Examples
    --------
    >>> from saf_core.studies.simulated_maps import coarse_map
    >>> frame, settings = coarse_map("sign")          # doctest: +SKIP
    """
    from concurrent.futures import ThreadPoolExecutor

    if plane not in CI_GRID:
        raise ValueError(f"`plane` must be one of {tuple(CI_GRID)}, got {plane!r}")
    settings = MapSettings.for_plane(plane, **CI_GRID[plane])
    with ThreadPoolExecutor(1) as pool:
        frame = simulated_map(settings, executor=pool, progress=False)
    return frame, settings


def settings_path(store) -> Path:
    """``maps_sign.parquet`` -> ``maps_sign.json``."""
    return Path(store).with_suffix(".json")


def simulated_map(settings: MapSettings, store=None, *, executor=None, n_workers=None,
                  progress: bool = True):
    """Simulate every cell of ``settings``' grid; one row per cell (see the module notes).

    ``store`` (Parquet or CSV) makes the run resumable; its settings are written to
    :func:`settings_path` and a store made with other settings is refused.  The
    JSON also records the last run: wall and CPU time (CPU only with the sweep's own
    process pool), worker count, load average at start and end, and the code version.

    Returns
    -------
    pandas.DataFrame
    """
    if not isinstance(settings, MapSettings):
        raise ArgumentTypeError(f"`settings` must be a MapSettings, got {type(settings).__name__}")
    path = store_path(store)            # a known suffix in an existing folder, or None
    meta, claimed = None, False
    if path is not None:
        meta = settings_path(path)
        if meta.exists():
            old = _stored_settings(path)
            try:
                same = MapSettings.from_stored(old) == settings
            except (TypeError, ValueError):
                same = False
            if not same:
                raise ValueError(f"`store` {str(store)!r} was made with other settings "
                                 f"({old}); remove it and {meta.name}, or choose another file")
        elif path.exists():
            raise ValueError(f"`store` {str(store)!r} has no settings file {meta.name} (deleted?): "
                             "its cells cannot be matched to a grid; restore the file, or "
                             "remove the store to compute the map afresh")
        else:   # claim the store for these settings before the first cell is written
            meta.write_text(json.dumps({"settings": settings.to_dict()}, indent=1) + "\n")
            claimed = True
    start, cpu = time.perf_counter(), _cpu_seconds()
    load = _load_average()
    try:
        frame = sweep(settings.points(), settings.builder(), settings.study(),
                      names=settings.names, executor=executor, n_workers=n_workers, store=store,
                      progress=progress)
    except BaseException:
        if claimed and not path.exists():     # refused or stopped before its first cell
            meta.unlink(missing_ok=True)
        raise
    if meta is not None:
        import datetime
        import os

        meta.write_text(json.dumps({
            "settings": settings.to_dict(), "cells": int(len(frame)),
            "last_run_seconds": round(time.perf_counter() - start, 1),
            "last_run_cpu_seconds": round(_cpu_seconds() - cpu, 1) if executor is None else None,
            "last_run_workers": (worker_count(executor) if is_dask_client(executor)
                                 else n_workers or os.cpu_count()),
            "last_run_load_average": [load, _load_average()],
            "last_run_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"),
            "computed_with": _code_version(),
        }, indent=1) + "\n")
    return frame


def _cpu_seconds() -> float:
    """CPU time (user + system) of this process and its finished children (the workers
    of a process pool the sweep made and shut down)."""
    import resource

    own, kids = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _load_average():
    import os

    try:
        return round(os.getloadavg()[0], 2)
    except OSError:  # pragma: no cover - not on this platform
        return None


def _code_version() -> str:
    """The commit of the package's checkout (``+ edits`` when ``saf_core/`` differs from
    it), else the installed version."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        run = lambda *a: subprocess.run(["git", *a], cwd=here, capture_output=True,  # noqa: E731
                                        text=True, timeout=10)
        commit = run("rev-parse", "--short=12", "HEAD")
        if commit.returncode != 0:
            raise OSError(commit.stderr)
        edited = run("diff", "--quiet", "HEAD", "--", ".").returncode != 0
        return f"saf_core at commit {commit.stdout.strip()}" + (" + edits" if edited else "")
    except (OSError, subprocess.SubprocessError):
        from .sweeps import saf_version
        return "saf_core " + saf_version()


def read_map(store):
    """A stored simulated map and its settings: ``(frame, MapSettings)``."""
    frame = read_store(store)
    if frame.empty:
        raise ValueError(f"`store` {str(store)!r} holds no simulated map")
    for c in ("predicted", "missing", "extra", "reason", "probe_fraction", "efolds",
              "mode_reasons", "run_reasons", "mixed_amplitudes"):
        # a store written before a column existed reads it as empty
        frame[c] = frame[c].fillna("").astype(str) if c in frame.columns else ""
    settings = MapSettings.from_stored(_stored_settings(store))
    if len(frame) > settings.n_cells ** 2:
        raise ValueError(f"`store` {str(store)!r} holds {len(frame)} rows, its settings "
                         f"({settings_path(store).name}) a map of {settings.n_cells ** 2} cells: "
                         "they do not belong together")
    return frame, settings


def _stored_settings(store) -> dict:
    """The settings recorded next to ``store`` (:func:`settings_path`); a missing or
    damaged file is a ``ValueError`` naming it."""
    meta = settings_path(store)
    try:
        text = meta.read_text()
    except FileNotFoundError:
        raise ValueError(f"`store` settings file {str(meta)!r} is missing: a map is not read "
                         "without its settings (restore it, or compute the map again)") from None
    except OSError as exc:
        raise ValueError(f"`store` settings file {str(meta)!r} cannot be read "
                         f"({exc.strerror})") from None
    try:
        record = json.loads(text)
    except ValueError:
        record = None
    if not isinstance(record, dict) or not isinstance(record.get("settings"), dict):
        raise ValueError(f"`store` settings file {str(meta)!r} is damaged (not a JSON record "
                         "with 'settings'): restore it, or remove it and the store")
    return record["settings"]


def agreement_summary(frame) -> dict:
    """Counts: cells, cells whose modes reached equal the predicted ones, per reason the
    number of cells that give it (a cell can give several) and the cells whose chain is
    not clear of locking (when the store records it)."""
    ok = frame[frame["error"] == ""] if "error" in frame.columns else frame
    out = {"cells": int(len(frame)), "designed": int(len(ok)), "agree": int(ok["agree"].sum()),
           "disagree": int((~ok["agree"].astype(bool)).sum())}
    for reason in REASONS + OLD_REASONS:
        out[reason] = int(ok["reason"].str.contains(reason, regex=False).sum())
    if "clear_of_locking" in ok.columns:   # stores from before the designer's screen lack it
        out["not clear of locking"] = int((~ok["clear_of_locking"].astype(bool)).sum())
    return out


def cell_chain(row, settings: MapSettings) -> Chain:
    """The stored chain of one cell (rebuilt from its masses and stiffnesses)."""
    n = 3 if settings.plane == "sign" else 4
    return Chain([row[f"m{i + 1}"] for i in range(n)], [row[f"k{i + 1}"] for i in range(n)],
                 row["beta"])


def resimulate(frame, settings: MapSettings, n_cells: int, seed: int = 0):
    """Re-run a random sample of stored cells from scratch (design and simulation) and
    compare: one row per cell with stored and fresh fractions and whether the designed
    chain, the modes reached and the classification are the same."""
    import pandas as pd

    ok = frame[frame["error"] == ""]
    rng = np.random.default_rng(seed)
    take = rng.choice(len(ok), size=min(n_cells, len(ok)), replace=False)
    names = settings.names
    build, study = settings.builder(), settings.study()
    rows = []
    for i in sorted(take):
        old = ok.iloc[i]
        ch, forcing = build((old[names[0]], old[names[1]]))
        new = study(ch, forcing)
        fcols = [c for c in new if c.startswith("f_")]
        # a label the stored row has no column for (a store written before the label
        # existed, e.g. f_mixed) counted none of its runs: fraction 0
        diff = max(abs(new[c] - (old[c] if c in old.index and pd.notna(old[c]) else 0.0))
                   for c in fcols)
        rows.append({names[0]: old[names[0]], names[1]: old[names[1]],
                     "stored": old["modes_reached"], "fresh": new["modes_reached"],
                     "max_fraction_change": diff,
                     "chain_rel_change": float(max(
                         np.max(np.abs(ch.masses / [old[f"m{j + 1}"] for j in range(ch.n)] - 1)),
                         np.max(np.abs(ch.stiffnesses / [old[f"k{j + 1}"] for j in range(ch.n)] - 1)))),
                     "same_reason": new["reason"] == old["reason"]})
    return pd.DataFrame(rows)


def prediction_boundaries(settings: MapSettings, n: int = 200) -> dict:
    """The paper's stability boundaries of each mode in the map's plane, as curves.

    Returns ``{mode: [(x, y), ...]}``.  Sign forcing, Table 1: mode 1 loses stability at
    ``q1 = 2`` and ``q2 = 2``, mode 2 at ``q1 = 0.5`` and ``q2 = 2 q1``, mode 3 at
    ``q2 = 0.5`` and ``q2 = 0.5 q1``.  Heaviside forcing, eqs. 13-14: mode 2 at
    ``q~4 = pi/arccos(-delta^_2)`` and mode 4 at ``q~2 = pi/arccos(-delta^_4)``, with
    ``delta^`` the root of eq. 18 for that mode's ``q~``
    (:func:`saf_core.averaging.axial.heaviside_delta_hat`).

    Examples
    --------
    >>> from saf_core.studies.simulated_maps import MapSettings, prediction_boundaries
    >>> curves = prediction_boundaries(MapSettings.for_plane("heaviside"), n=3)
    >>> [round(float(v), 3) for v in curves[2][0][1]]
    [1.001, 1.708, 2.0]
    """
    lo, hi = PLANES[settings.plane]["range"]
    t = np.linspace(lo, hi, n)
    if settings.plane == "sign":
        const = lambda c: np.full(n, c)                                  # noqa: E731
        return {1: [(const(2.0), t), (t, const(2.0))],
                2: [(const(0.5), t), (t, 2 * t)],
                3: [(t, const(0.5)), (t, 0.5 * t)]}
    inner = np.linspace(lo + 1e-9, hi - 1e-9, n)
    delta = np.array([heaviside_delta_hat(q, settings.x0) for q in inner])
    edge = np.pi / np.arccos(-delta)
    return {2: [(inner, edge)], 4: [(edge, inner)]}
