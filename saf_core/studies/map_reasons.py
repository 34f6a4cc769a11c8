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
    extra mode.  As tests on the cell: ``"slow transient"`` holds when a mode that
    Table 1 calls unstable grows by fewer than :data:`~saf_core.studies.simulated_maps.SLOW_EFOLDS`
    e-foldings within the time limit; ``"amplitude off"`` when some runs of the cell
    sit on a cycle more than 10 % from ``A_k*``.

The old *near resonance* reason (a frequency ratio within
:data:`~saf_core.studies.simulated_maps.NEAR_RESONANCE` of a harmonic) is reported by
:func:`reason_statistics` for comparison only: it holds in most agreeing cells too.
"""
from __future__ import annotations

import warnings

import numpy as np

from ..averaging.axial import axial_eigenvalues
from ..model.chain import AveragingValidityWarning
from ..simulation.basins import slowest_decay_time
from .simulated_maps import NEAR_RESONANCE, SLOW_EFOLDS, MapSettings, cell_chain

#: Order in which a disagreeing mode is attributed to the reasons that explain it.
REASON_ORDER = ("exact threshold", "locked pair", "tiny basin", "mixed-mode attractor",
                "amplitude off", "slow transient")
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


def exact_codes(frame, settings: MapSettings, *, progress: bool = False) -> list:
    """The exact stability code (:func:`saf_core.exact_stability_code`) of every cell's
    stored chain under the map's forcing, in the frame's row order."""
    from ..orbits.orbit import exact_stability_code

    forcing = settings.forcing()
    codes = []
    rows = frame.itertuples(index=False)
    if progress:
        from tqdm.auto import tqdm
        rows = tqdm(rows, total=len(frame), desc="exact codes")
    for row in rows:
        codes.append(exact_stability_code(cell_chain(row._asdict(), settings), forcing))
    return codes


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
    exact : sequence of str, optional
        Exact codes in the frame's order (default: :func:`exact_codes`).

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

    codes = list(exact_codes(frame, settings) if exact is None else exact)
    if len(codes) != len(frame):
        raise ValueError(f"`exact` must hold one code per row of `frame` ({len(frame)}), "
                         f"got {len(codes)}")
    out = frame.copy()
    out["exact_code"] = [str(c) for c in codes]
    forcing = settings.forcing()
    t_max = settings.study().settings()["t_max"]
    holds = {r: [] for r in REASON_ORDER}
    holds["near resonance (old)"] = []
    explains = {r: [] for r in REASON_ORDER}
    explained, explanation, resonant = [], [], []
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
        differing = sorted((stable_modes(table) ^ reached))
        found = {}
        for k in differing:
            sim_stable = k in reached
            candidates = {
                "exact threshold": (k in stable_modes(exact_code)) == sim_stable,
                "locked pair": locked and (k in stable_modes(res_code)) == sim_stable,
            }
            for r in ("tiny basin", "mixed-mode attractor", "amplitude off", "slow transient"):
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
