"""Why a simulated map cell disagrees with Table 1 (Table 3): reasons that discriminate.

A reason offered for a disagreement is worth something only if its test holds where the
simulation and the first-order prediction disagree and fails where they agree.  Every
reason here is therefore a *test on a cell*, evaluated on every cell of a map, agreeing
or not; :func:`reason_statistics` reports for each how many disagreeing and how many
agreeing cells it holds in, and how many disagreeing cells it explains.

The cells are those of :func:`saf_core.studies.simulated_maps.simulated_map` (a store written
by ``make maps``); the exact codes come from the exact periodic orbits of each cell's
own chain (:func:`saf_core.exact_stability_code`, issue #18) at the map's ``beta``,
``eps`` and ``x0``.

Reasons, in the order a disagreeing mode is attributed to them
(:data:`REASON_ORDER`):

``"exact threshold"``
    test: the exact code's stable modes differ from Table 1's.  It explains a mode that
    is missing (or extra) when the exact code calls that mode unstable or without a
    cycle (stable): the first-order threshold is off, the exact one is not.
``"locked pair"``
    test: two modes of the cell's chain lie inside a computed locking width
    (:func:`saf_core.resonance.screen.locking_screen`: the resonant slow flow of the pair gives
    other letters than the independent-phase criterion at the chain's own detuning).
    It explains a mode when the resonant letters
    (:func:`saf_core.resonant_stability_code`) agree with the simulation for it.
``"tiny basin"``
    test (run only for a missing mode): probes started on its cycle stay there.
``"mixed-mode attractor"``
    test: runs of the cell end on steady mixed-mode motion
    (:data:`saf_core.simulation.mixed_modes.MIXED`, still mixed when continued).  It explains a
    missing mode whose probes settled on that motion.
``"amplitude off"``, ``"slow transient"``
    the direct tests of :mod:`saf_core.studies.simulated_maps` on the runs of the missing or
    extra mode (column ``mode_reasons``; a store written before that column existed has
    only the cell's reasons, which then stand for each of its missing and extra modes).  As tests on the cell: ``"slow transient"`` holds when a mode that
    Table 1 calls unstable grows by fewer than :data:`~saf_core.studies.simulated_maps.SLOW_EFOLDS`
    e-foldings within the time limit; ``"amplitude off"`` when some runs of the cell
    sit on a cycle more than 10 % from ``A_k*``.

The old *near resonance* reason (a frequency ratio within
:data:`~saf_core.studies.simulated_maps.NEAR_RESONANCE` of a harmonic) is reported by
:func:`reason_statistics` for comparison only: it holds in most agreeing cells too.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..averaging.axial import axial_eigenvalues
from ..model.chain import AveragingValidityWarning
from ..simulation.basins import slowest_decay_time
from .simulated_maps import NEAR_RESONANCE, SLOW_EFOLDS, MapSettings, cell_chain

#: Order in which a disagreeing mode is attributed to the reasons that explain it.
REASON_ORDER = ("exact threshold", "locked pair", "tiny basin", "mixed-mode attractor",
                "amplitude off", "slow transient")
#: Reasons found by the direct tests on a cell's own runs (:mod:`saf_core.studies.simulated_maps`).
SIM_REASONS = ("tiny basin", "mixed-mode attractor", "amplitude off", "slow transient")
#: The reasons' tests in words (the rows of :func:`reason_statistics`).
TESTS = {
    "exact threshold": "the exact code's stable modes differ from Table 1's",
    "locked pair": "two modes inside a computed locking width",
    "tiny basin": "probes on a missing mode's cycle stay there (run only where a mode is missing)",
    "mixed-mode attractor": "runs end on steady mixed-mode motion",
    "amplitude off": "runs stay on a cycle more than 10 % from A_k*",
    "slow transient": "a mode Table 1 calls unstable grows by fewer than "
                      f"{SLOW_EFOLDS:g} e-foldings within the time limit",
    "near resonance (old)": f"a frequency ratio within {NEAR_RESONANCE:.0%} of a harmonic",
}


def stable_modes(code: str) -> frozenset:
    """1-based modes that a code (``"SUS"``, ``"SNU"``) calls stable."""
    return frozenset(i + 1 for i, c in enumerate(str(code)) if c == "S")


def _modes(text) -> frozenset:
    return frozenset(int(k) for k in str(text).split(",") if k.strip())


def _mode_reasons(text) -> dict:
    """``"1:slow transient+tiny basin;3:"`` -> ``{1: {...}, 3: set()}``."""
    out = {}
    for part in str(text).split(";"):
        if ":" in part:
            k, found = part.split(":", 1)
            out[int(k)] = {r for r in found.split("+") if r}
    return out


def exact_path(store) -> Path:
    """``maps_sign.parquet`` -> ``maps_sign_exact.csv``: where ``make maps`` keeps the
    exact codes of a simulated map's cells."""
    store = Path(store)
    return store.with_name(store.stem + "_exact.csv")


def exact_map(frame, settings: MapSettings, *, n_workers: int = 1, executor=None):
    """The exact stability map over a simulated map's own chains.

    :func:`saf_core.exact_stability_map` at the map's ``beta``, ``eps`` and ``x0`` with
    ``chains`` the stored chain of every cell (:func:`~saf_core.studies.simulated_maps.cell_chain`;
    cells without a chain are skipped).

    Returns
    -------
    DataFrame
        One row per row of ``frame``, in its order: the map's point names, ``exact_code``
        and the exact map's layers (``averaged``, ``mu<k>``, ``kind<k>``, ``switches<k>``,
        ``grazing_margin``, ``error``).
    """
    import pandas as pd

    from ..orbits.maps import exact_stability_map

    x, y = settings.axes
    names = settings.names
    col = np.rint((frame[names[0]].to_numpy() - x[0]) / (x[1] - x[0])).astype(int) \
        if len(x) > 1 else np.zeros(len(frame), int)
    row = np.rint((frame[names[1]].to_numpy() - y[0]) / (y[1] - y[0])).astype(int) \
        if len(y) > 1 else np.zeros(len(frame), int)
    grid = [[None] * len(x) for _ in y]
    ok = frame["error"].fillna("").eq("") if "error" in frame.columns else \
        pd.Series(True, index=frame.index)
    for (_, cell), r, c, good in zip(frame.iterrows(), row, col, ok):
        if good:
            grid[r][c] = cell_chain(cell, settings)
    exact = exact_stability_map(x, y, plane=settings.plane, beta=settings.beta,
                                eps=settings.eps, x0=settings.x0, chains=grid,
                                n_workers=n_workers, executor=executor).to_frame()
    exact = exact.drop(columns=[c for c in ("n_stable",) if c in exact.columns])
    exact = exact.rename(columns={exact.columns[0]: names[0], exact.columns[1]: names[1],
                                  "code": "exact_code"})
    picked = exact.iloc[row * len(x) + col].reset_index(drop=True)
    picked[names[0]] = frame[names[0]].to_numpy()
    picked[names[1]] = frame[names[1]].to_numpy()
    return picked


def write_exact(exact, store) -> Path:
    """Write a frame of :func:`exact_map` next to the simulated map ``store``."""
    path = exact_path(store)
    exact.to_csv(path, index=False, na_rep="nan", float_format="%.10g")
    return path


def _aligned(exact, frame, names):
    """The rows of ``exact`` in the order of ``frame``'s cells (matched by their point)."""
    key = lambda f: list(zip(np.round(f[names[0]].to_numpy(), 9),        # noqa: E731
                             np.round(f[names[1]].to_numpy(), 9)))
    where = {point: i for i, point in enumerate(key(exact))}
    missing = [p for p in key(frame) if p not in where]
    if missing:
        raise ValueError(f"`exact` has no code for the cells {missing[:3]} of `frame`")
    return exact.iloc[[where[p] for p in key(frame)]].reset_index(drop=True)


def read_exact(store):
    """The exact codes ``make maps`` wrote next to a simulated map (:func:`exact_path`)."""
    import pandas as pd

    path = exact_path(store)
    if not path.exists():
        raise ValueError(f"`store` {str(store)!r} has no exact codes ({path.name}): run "
                         "`make maps` (or tools/make_maps.py --exact-only)")
    return pd.read_csv(path, keep_default_na=False, na_values=["nan"])


def _slow_instability(chain, forcing, code: str, t_max: float) -> bool:
    growth = axial_eigenvalues(chain, forcing)
    tau = slowest_decay_time(chain)
    for k, letter in enumerate(code):
        if letter == "S" or not np.any(np.isfinite(growth[k])):
            continue
        if float(np.nanmax(growth[k])) * t_max * tau < SLOW_EFOLDS:
            return True
    return False


def explain_map(frame, settings: MapSettings, exact=None):
    """Every cell of a simulated map with its exact code and each reason's test.

    Parameters
    ----------
    frame : DataFrame
        A map from :func:`saf_core.studies.simulated_maps.read_map`.
    settings : MapSettings
    exact : DataFrame or sequence of str, optional
        The exact codes in the frame's order: a frame from :func:`exact_map` or
        :func:`read_exact` (column ``exact_code``) or the codes themselves; default
        :func:`exact_map` (computed here).

    Returns
    -------
    DataFrame
        The frame plus ``exact_code``, ``resonant_code`` (cells not clear of locking),
        ``holds: <reason>`` (the test, every cell), ``explains: <reason>`` (disagreeing
        cells: the reason accounts for at least one missing or extra mode),
        ``explained`` (every missing and extra mode accounted for) and ``explanation``
        (per missing/extra mode the first reason of :data:`REASON_ORDER` that accounts
        for it, ``"unexplained"`` if none; empty in agreeing cells).
    """
    from ..resonance.screen import resonant_stability_code

    if exact is None:
        exact = exact_map(frame, settings)
    if hasattr(exact, "columns"):
        exact = _aligned(exact, frame, settings.names)
        codes = list(exact["exact_code"])
    else:
        codes = list(exact)
    if len(codes) != len(frame):
        raise ValueError(f"`exact` must hold one code per row of `frame` ({len(frame)}), "
                         f"got {len(codes)}")
    out = frame.copy()
    out["exact_code"] = [str(c) for c in codes]
    forcing = settings.forcing()
    t_max = settings.study().basin_settings().t_max
    holds = {r: [] for r in REASON_ORDER}
    holds["near resonance (old)"] = []
    explains = {r: [] for r in REASON_ORDER}
    explained, explanation, resonant = [], [], []
    per_stored = "mode_reasons" in frame.columns and frame["mode_reasons"].fillna("").ne("").any()
    for _, row in out.iterrows():
        chain = cell_chain(row, settings)
        table, exact_code = str(row["code"]), str(row["exact_code"])
        reached = _modes(row["modes_reached"])
        agree = bool(row["agree"])
        reasons = set(str(row.get("reason", "")).split(";")) - {""}
        locked = not bool(row.get("clear_of_locking", True))
        res_code = ""
        if locked:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", AveragingValidityWarning)
                warnings.simplefilter("ignore", RuntimeWarning)
                res_code = resonant_stability_code(chain, forcing)
        resonant.append(res_code)
        holds["exact threshold"].append(stable_modes(exact_code) != stable_modes(table))
        holds["locked pair"].append(locked)
        holds["tiny basin"].append("tiny basin" in reasons)
        holds["mixed-mode attractor"].append("mixed-mode attractor" in reasons)
        holds["amplitude off"].append("amplitude off" in reasons)
        holds["slow transient"].append(_slow_instability(chain, forcing, table, t_max))
        holds["near resonance (old)"].append(float(row["resonance_margin"]) < NEAR_RESONANCE)
        per_mode = _mode_reasons(row.get("mode_reasons", ""))
        if not per_stored:
            # a store from before per-mode reasons: the cell's direct tests stand for
            # every missing or extra mode (as chapters 4 and 5 counted them)
            per_mode = {k: reasons & set(SIM_REASONS) for k in stable_modes(table) ^ reached}
        differing = sorted((stable_modes(table) ^ reached))
        found = {}
        for k in differing:
            sim_stable = k in reached
            candidates = {
                "exact threshold": (k in stable_modes(exact_code)) == sim_stable,
                "locked pair": locked and (k in stable_modes(res_code)) == sim_stable,
            }
            for r in SIM_REASONS:
                candidates[r] = r in per_mode.get(k, set())
            found[k] = [r for r in REASON_ORDER if candidates[r]]
        for r in REASON_ORDER:
            explains[r].append(not agree and any(r in v for v in found.values()))
        explained.append(not agree and all(found.values()))
        explanation.append("" if agree else ";".join(
            f"{k}:{v[0] if v else 'unexplained'}" for k, v in found.items()))
    out["resonant_code"] = resonant
    for r, values in holds.items():
        out[f"holds: {r}"] = values
    for r, values in explains.items():
        out[f"explains: {r}"] = values
    out["explained"] = explained
    out["explanation"] = explanation
    return out


def reason_statistics(explained):
    """Per reason: its test, the disagreeing and agreeing cells it holds in, the
    disagreeing cells it accounts for (at least one mode) and those it is the first
    reason of (:data:`REASON_ORDER`); a last row counts the disagreeing cells explained
    in full and those left unexplained.

    Examples
    --------
    >>> from saf_core.studies.map_reasons import reason_statistics           # doctest: +SKIP
    >>> reason_statistics(explain_map(*read_map("book/data/maps_sign.parquet")))  # doctest: +SKIP
    """
    import pandas as pd

    agree = explained["agree"].astype(bool)
    rows = []
    for r, test in TESTS.items():
        held = explained[f"holds: {r}"].astype(bool)
        row = {"reason": r, "test": test, "holds where they disagree": int((held & ~agree).sum()),
               "holds where they agree": int((held & agree).sum())}
        if r in REASON_ORDER:
            row["accounts for (cells)"] = int(explained[f"explains: {r}"].sum())
            row["first reason (cells)"] = int(explained["explanation"].str.contains(
                f":{r}", regex=False).sum())
        rows.append(row)
    frame = pd.DataFrame(rows)
    return frame


def explanation_summary(explained) -> dict:
    """Counts: cells, disagreeing cells, those explained in full, the unexplained ones."""
    agree = explained["agree"].astype(bool)
    full = explained["explained"].astype(bool)
    return {"cells": int(len(explained)), "disagree": int((~agree).sum()),
            "explained": int((full & ~agree).sum()), "unexplained": int((~full & ~agree).sum())}
