"""The paper's stability maps recomputed by exact simulation, cell by cell.

The paper predicts which single-mode limit cycles are stable from the slow flow
(Table 1 and Fig. 4 for sign forcing in the ``(q1, q2)`` plane of a 3-DOF chain;
Table 3 with eqs. 13-14 and Fig. 8(d) for Heaviside forcing in the ``(q~2, q~4)``
plane of a 4-DOF chain with ``q~1, q~3 < 1``) and checks it by simulation at a few
points.  Here every cell of a grid gets a chain designed for its centre
(:func:`saf_core.design_for_q` / :func:`saf_core.design_for_q_tilde`) and a basin study by exact
simulation (:func:`saf_core.basins.basin_fractions`); the cells run through
:func:`saf_core.sweeps.sweep`, so a map is resumable and runs on a process pool or a
dask cluster.

Each cell is then *classified*: ``agree`` when the modes reached are exactly the
modes predicted stable; otherwise one or more reasons (column ``reason``):

``"tiny basin"``
    a predicted-stable mode that no sampled initial condition reached, although
    initial conditions started close to its limit cycle stay there: its basin
    exists but holds less than about ``3/n_ics`` of the sampled ball;
``"near resonance"``
    none of the direct tests explains the difference, and some frequency ratio
    ``omega_j/omega_i`` lies within :data:`NEAR_RESONANCE` (relative) of a harmonic
    of the forcing (:func:`resonance_margin`), where the passive modes are forced
    strongly and exchange energy in a way first-order averaging ignores;
``"slow transient"``
    labels not settled by the time limit; or a reached mode that the prediction
    calls unstable, where the runs labelled with it leave it when continued to the
    time limit without the settle rule (the label had settled on a transient), or
    whose instability is so weak (fewer than :data:`SLOW_EFOLDS` e-foldings over
    the time limit) that no run could show it;
``"amplitude off"``
    runs that end oscillating at the frequency of one mode ``k`` (within the label's
    ``freq_rtol``) with that mode dominant, but with an amplitude further than the
    label's ``amp_rtol`` (10 %) from the first-order prediction ``A_k*``: settled on
    the mode's limit cycle, which first-order averaging places elsewhere (column
    ``amplitude_ratio``: median ``A_k/A_k*`` of those runs);
``"unexplained"``
    none of the above.

Initial conditions labelled 0 (not settled, mixed) or -1 (diverged) are reported
with a reason too, even when the modes reached agree.
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .basins import InitialConditions, basin_fractions, slowest_decay_time
from .chain import Chain
from .axial import axial_amplitudes, axial_eigenvalues, heaviside_delta_hat
from .forcing import HeavisideForcing, SignForcing
from .sweeps import ChainFromQ, ChainFromQTilde, basin_row, read_store, sweep

#: A frequency ratio within this relative distance of a harmonic (see
#: :func:`resonance_margin`) counts as near resonance.  The designs keep 5-20 % where they
#: can (a design at the 10 % margin counts as near), so this reason is given only to
#: cells that the direct tests below leave unexplained.
NEAR_RESONANCE = 0.11
#: A predicted instability with fewer e-foldings than this over the time limit is slow.
SLOW_EFOLDS = 3.0
#: Relative spread of the probe initial conditions around a limit cycle (tiny-basin test).
PROBE_SPREAD = 0.05
REASONS = ("tiny basin", "near resonance", "slow transient", "amplitude off", "unexplained")
#: Defaults of :func:`saf_core.basins.basin_fractions` that the classification needs.
_SETTLE_DEFAULTS = {"window": 1.0, "settle_checks": 3, "t_max": 40.0}


def resonance_margin(ch: Chain, forcing) -> float:
    """Smallest relative distance ``|r/k - 1|`` of any ``r = omega_j/omega_i`` (``j > i``)
    from an integer ``k`` that the forcing has harmonics at: odd integers for sign
    forcing (a square wave), every integer for Heaviside forcing (its offset ``x0``
    makes the force asymmetric)."""
    w = ch.omega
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


def _off_prediction(ch: Chain, bf, A_star, freq_rtol: float):
    """Runs labelled 0 that oscillate at some ``omega_k`` with mode ``k`` dominant
    (relative to ``A_j*``): a mask and the median ``A_k/A_k*`` over them (NaN if none)."""
    w = ch.omega
    scale = np.where(np.isfinite(A_star), A_star, np.inf)
    rel = bf.amplitudes / scale
    k = np.argmax(rel, axis=1)
    with np.errstate(invalid="ignore"):
        on_freq = np.abs(bf.frequency / w[k] - 1) <= freq_rtol
    off = (bf.labels == 0) & on_freq & np.isfinite(scale[k])
    ratio = float(np.median(rel[off, k[off]])) if off.any() else math.nan
    return off, ratio


@dataclass(frozen=True)
class MapCellStudy:
    """Basin study of one map cell plus its classification against the prediction.

    ``options`` go to :func:`saf_core.basins.basin_fractions` (single-threaded inside
    a sweep); ``probe_ics`` initial conditions near each predicted-stable but
    unreached limit cycle decide between "tiny basin" and a cycle that does not
    attract in simulation.

    Examples
    --------
    >>> import saf_core as saf
    >>> from saf_core.simulated_maps import MapCellStudy
    >>> ch = saf.design_for_q([1.0, 1.5], beta=0.02)
    >>> row = MapCellStudy(n_ics=6)(ch, saf.SignForcing(0.02))
    >>> row["predicted"], row["code"]
    ('1,2,3', 'SSS')
    """

    n_ics: int = 200
    seed: int = 0
    probe_ics: int = 8
    options: dict = field(default_factory=dict)

    def settings(self) -> dict:
        return {**_SETTLE_DEFAULTS, **self.options}

    def __call__(self, ch: Chain, forcing) -> dict:
        options = {"n_workers": 1, "progress": False, **self.options}
        start = time.perf_counter()
        bf = basin_fractions(ch, forcing, n_ics=self.n_ics, seed=self.seed, **options)
        row = basin_row(ch, forcing, bf)
        predicted = {i + 1 for i, c in enumerate(row["code"]) if c == "S"}
        reached = set(bf.modes_reached)
        missing, extra = predicted - reached, reached - predicted
        margin = resonance_margin(ch, forcing)
        near = margin < NEAR_RESONANCE
        settings = self.settings()
        tau = slowest_decay_time(ch)
        unsettled = float(np.mean((bf.labels == 0) & ~bf.settled))
        growth = axial_eigenvalues(ch, forcing)
        reasons = set()
        probe_hits = {}
        for k in sorted(missing):
            ics = _probe_ics(ch, forcing, k, self.probe_ics, self.seed + k)
            probe = basin_fractions(ch, forcing, ics=ics, **options)
            probe_hits[k] = probe.fractions[k]
            if probe.fractions[k] >= 0.5:
                reasons.add("tiny basin")
            elif np.any((probe.labels == 0) & ~probe.settled):
                reasons.add("slow transient")
            elif near:
                reasons.add("near resonance")
            else:
                reasons.add("unexplained")
        for k in sorted(extra):
            # Run the initial conditions labelled k without the settle rule to the time
            # limit: if they leave, the label had settled on a transient.
            idx = np.flatnonzero(bf.labels == k)[:self.probe_ics]
            ics = InitialConditions(x=bf.initial.x[idx], v=bf.initial.v[idx],
                                    amplitudes=bf.initial.amplitudes[idx],
                                    phases=bf.initial.phases[idx], radius=bf.initial.radius,
                                    scheme=bf.initial.scheme)
            long = basin_fractions(ch, forcing, ics=ics, **{**options, "settle": False})
            probe_hits[k] = long.fractions[k]
            rate = float(np.nanmax(growth[k - 1])) if np.any(np.isfinite(growth[k - 1])) else 0.0
            if long.fractions[k] < 0.5 or rate * settings["t_max"] * tau < SLOW_EFOLDS:
                reasons.add("slow transient")
            elif near:
                reasons.add("near resonance")
            else:
                reasons.add("unexplained")
        off, amp_ratio = _off_prediction(ch, bf, A_star=bf.A_star,
                                         freq_rtol=settings.get("freq_rtol", 0.01))
        if off.any():
            reasons.add("amplitude off")
        rest = (bf.labels == -1) | ((bf.labels == 0) & ~off)
        if rest.any():
            reasons.add("slow transient" if np.any(rest & ~bf.settled & (bf.labels == 0)) else
                        "near resonance" if near else "unexplained")
        row.update({
            "predicted": _modes_text(predicted), "agree": not missing and not extra,
            "missing": _modes_text(missing), "extra": _modes_text(extra),
            "reason": ";".join(r for r in REASONS if r in reasons),
            "unsettled": unsettled, "amplitude_off": float(np.mean(off)),
            "amplitude_ratio": amp_ratio, "resonance_margin": margin,
            "probe_fraction": ";".join(f"{k}:{v:g}" for k, v in probe_hits.items()),
            "t_mean": float(np.mean(bf.t_final) / tau), "beta": ch.beta,
            "seconds": time.perf_counter() - start,
        })
        row.update({f"m{i + 1}": float(m) for i, m in enumerate(ch.masses)})
        row.update({f"k{i + 1}": float(k) for i, k in enumerate(ch.stiffnesses)})
        return row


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

    def __post_init__(self):
        if self.plane not in PLANES:
            raise ValueError(f"`plane` must be one of {tuple(PLANES)}, got {self.plane!r}")
        for name in ("n_cells", "n_ics", "probe_ics"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"`{name}` must be a positive integer, got {value!r}")

    @classmethod
    def for_plane(cls, plane: str, **changes) -> "MapSettings":
        """Defaults of the book's chapters: eps 0.02 (sign, ch. 4), 0.05 (Heaviside, ch. 5)."""
        eps = {"sign": 0.02, "heaviside": 0.05}.get(plane, 0.02)
        return cls(plane=plane, **{"eps": eps, **changes})

    @property
    def axes(self):
        lo, hi = PLANES[self.plane]["range"]
        grid = cell_centres(lo, hi, self.n_cells)
        return grid, grid

    @property
    def names(self):
        return PLANES[self.plane]["names"]

    def points(self):
        x, y = self.axes
        return [(float(a), float(b)) for b in y for a in x]

    def builder(self):
        if self.plane == "sign":
            return ChainFromQ(beta=self.beta, eps=self.eps)
        return ChainFromQTilde(n=4, modes=(2, 4), eps=self.eps, beta=self.beta, x0=self.x0)

    def study(self) -> MapCellStudy:
        return MapCellStudy(n_ics=self.n_ics, seed=self.seed, probe_ics=self.probe_ics,
                            options=dict(self.options))

    def forcing(self):
        if self.plane == "sign":
            return SignForcing(self.eps)
        return HeavisideForcing(self.eps, self.x0)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def settings_path(store) -> Path:
    """``maps_sign.parquet`` -> ``maps_sign.json``."""
    return Path(store).with_suffix(".json")


def simulated_map(settings: MapSettings, store=None, *, executor=None, n_workers=None,
                  progress: bool = True):
    """Simulate every cell of ``settings``' grid; one row per cell (see the module notes).

    ``store`` (Parquet or CSV) makes the run resumable; its settings are written to
    :func:`settings_path` and a store made with other settings is refused.  The
    JSON also records the wall time and the machine's worker count of the last run.

    Returns
    -------
    pandas.DataFrame
    """
    if not isinstance(settings, MapSettings):
        raise ValueError(f"`settings` must be a MapSettings, got {type(settings).__name__}")
    meta = None
    if store is not None:
        meta = settings_path(store)
        if meta.exists():
            old = json.loads(meta.read_text()).get("settings")
            if old != settings.to_dict():
                raise ValueError(f"`store` {str(store)!r} was made with other settings "
                                 f"({old}); remove it and {meta.name}, or choose another file")
        else:   # claim the store for these settings before the first cell is written
            Path(store).parent.mkdir(parents=True, exist_ok=True)
            meta.write_text(json.dumps({"settings": settings.to_dict()}, indent=1) + "\n")
    start = time.perf_counter()
    frame = sweep(settings.points(), settings.builder(), settings.study(), names=settings.names,
                  executor=executor, n_workers=n_workers, store=store, progress=progress)
    if meta is not None:
        import datetime
        import os

        meta.write_text(json.dumps({
            "settings": settings.to_dict(), "cells": int(len(frame)),
            "last_run_seconds": round(time.perf_counter() - start, 1),
            "last_run_workers": n_workers or os.cpu_count(),
            "last_run_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"),
        }, indent=1) + "\n")
    return frame


def read_map(store):
    """A stored simulated map and its settings: ``(frame, MapSettings)``."""
    frame = read_store(store)
    if frame.empty:
        raise ValueError(f"`store` {str(store)!r} holds no simulated map")
    for c in ("predicted", "missing", "extra", "reason", "probe_fraction"):
        if c in frame.columns:
            frame[c] = frame[c].fillna("").astype(str)
    meta = json.loads(settings_path(store).read_text())
    return frame, MapSettings(**meta["settings"])


def agreement_summary(frame) -> dict:
    """Counts: cells, cells whose modes reached equal the predicted ones, and per reason
    the number of cells that give it (a cell can give several)."""
    ok = frame[frame["error"] == ""] if "error" in frame.columns else frame
    out = {"cells": int(len(frame)), "designed": int(len(ok)), "agree": int(ok["agree"].sum()),
           "disagree": int((~ok["agree"].astype(bool)).sum())}
    for reason in REASONS:
        out[reason] = int(ok["reason"].str.contains(reason, regex=False).sum())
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
        diff = max(abs(new[c] - old[c]) for c in fcols)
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
    (:func:`saf_core.axial.heaviside_delta_hat`).

    Examples
    --------
    >>> from saf_core.simulated_maps import MapSettings, prediction_boundaries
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
