"""Exact stability maps: the exact counterpart of :func:`saf_core.stability_map_q` and
:func:`saf_core.stability_map_q_tilde`.

The averaged maps depend on the ``q`` (or ``q~``) values alone.  The exact cycles
depend on the whole chain -- its frequencies, hence the odd-harmonic resonances and the
distance between neighbouring modes -- and on ``beta``.  So an exact map is a map *of
chains*: each cell gets the chain of a simulated map's cell (``chains``) or a chain
designed for its centre, and its code is :func:`saf_core.exact_stability_code` (``S``,
``U``, or ``N`` where a mode has no admissible cycle).  Finer boundaries should come from
continuation through the designer (:func:`saf_core.exact_threshold`), not from a design
per pixel.
"""
from __future__ import annotations

import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from .._util.executor import executor_for
from .._util.threads import single_threaded_blas
from .._util.validation import as_choice, as_count, as_finite_scalar, as_positive_scalar, as_positive_vector
from ..model.chain import AveragingValidityWarning, Chain
from ..model.forcing import HeavisideForcing, SignForcing
from ..averaging.maps import StabilityMap, stability_code_from_q, stability_code_from_q_tilde
from . import floquet
from .orbit import NO_CYCLE, NoOrbitError, periodic_orbit

#: Names of the two planes' axes (those of the averaged maps) and their forcing's eps.
PLANES = {"sign": (("q1", "q2"), 0.02), "heaviside": (("q_tilde2", "q_tilde4"), 0.05)}


def _design(plane, point, beta, eps, design):
    from ..design.targets import design_for_q, design_for_q_tilde

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AveragingValidityWarning)
        if plane == "sign":
            return design_for_q(list(point), beta=beta, **design)
        return design_for_q_tilde([None, point[0], None, point[1]], eps=eps, beta=beta,
                                  **design)


def cell_record(chain, forcing) -> dict:
    """Exact code and per-mode data of one chain: ``code``, ``averaged`` (Table 1 or 3
    from the chain's ``q``/``q~``), and per mode ``mu<k>`` (leading ``|mu|``, NaN without
    a cycle), ``kind<k>``, ``switches<k>``; ``grazing_margin`` (smallest over the modes)."""
    letters, row, margins = [], {}, []
    for k in range(1, chain.n + 1):
        try:
            orbit = periodic_orbit(chain, forcing, k)
        except NoOrbitError:
            letters.append(NO_CYCLE)
            row.update({f"mu{k}": np.nan, f"kind{k}": "", f"switches{k}": 0})
            continue
        letters.append("S" if orbit.stable else "U")
        row.update({f"mu{k}": orbit.max_multiplier,
                    f"kind{k}": floquet.crossing_kind(orbit.multipliers),
                    f"switches{k}": orbit.n_switches})
        margins.append(orbit.grazing_margin)
    row["code"] = "".join(letters)
    if isinstance(forcing, SignForcing):
        row["averaged"] = stability_code_from_q(chain.q)
    else:
        row["averaged"] = stability_code_from_q_tilde(chain.q_tilde(forcing.eps))
    row["grazing_margin"] = min(margins) if margins else np.nan
    return row


@single_threaded_blas()
def _cells(tasks):
    out = []
    for plane, point, chain, beta, forcing, design in tasks:
        try:
            if chain is None:
                chain = _design(plane, point, beta, forcing.eps, design)
            row = cell_record(chain, forcing)
            row["error"] = ""
        except ValueError as exc:            # a cell no chain reaches (DesignError)
            row = {"code": "", "error": " ".join(str(exc).split())[:200]}
        out.append(row)
    return out


@single_threaded_blas()
def exact_stability_map(x, y, *, plane: str = "sign", beta: float = 0.02, eps: float | None = None,
                        x0: float = 0.03, chains=None, design: dict | None = None,
                        n_workers: int = 1, executor=None) -> StabilityMap:
    """Exact stability codes over a grid of chains.

    Parameters
    ----------
    x, y : sequence of float
        Grid values: ``q1, q2`` (``plane="sign"``, 3-DOF) or ``q~2, q~4``
        (``plane="heaviside"``, 4-DOF with ``q~1, q~3`` free, as in Fig. 8(d)).
    plane : {"sign", "heaviside"}
    beta : float
        Damping of the designed chains (ignored for given ``chains``).
    eps : float, optional
        Forcing strength (0.02 sign, 0.05 Heaviside by default).
    x0 : float
        Heaviside offset.
    chains : array_like of Chain, shape (len(y), len(x)), optional
        The cells' chains (e.g. those of a simulated map); ``None`` entries are cells
        without a chain.  By default each cell's chain is designed for its centre
        (:func:`saf_core.design_for_q` / :func:`saf_core.design_for_q_tilde` with
        ``design`` options).
    n_workers : int
        Worker processes (or pass a ``concurrent.futures`` ``executor`` / dask Client).

    Returns
    -------
    StabilityMap
        ``code``: the exact code per cell (``""`` where no chain); layers ``averaged``
        (Table 1/3 from the chain's ratios), ``mu1..``, ``kind1..``, ``switches1..``,
        ``grazing_margin``, ``error``.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain([1.0, 2.1209271638258964, 0.11968222857311243],
    ...                [1.0, 1.361685745523224, 0.29716585256607686], beta=0.02)
    >>> m = saf.exact_stability_map([1.067], [0.422], chains=[[ch]])
    >>> cell = m.at(1.067, 0.422)
    >>> cell["code"], cell["averaged"]
    ('SSN', 'SSU')
    """
    plane = as_choice(plane, "plane", tuple(PLANES))
    names, eps_default = PLANES[plane]
    xs = as_positive_vector(x, names[0])
    ys = as_positive_vector(y, names[1])
    beta = as_positive_scalar(beta, "beta")
    eps = eps_default if eps is None else as_positive_scalar(eps, "eps")
    forcing = SignForcing(eps) if plane == "sign" else HeavisideForcing(eps, as_finite_scalar(x0, "x0"))
    n_workers = as_count(n_workers, "n_workers")
    design = dict(design or {})
    if chains is not None:
        grid = np.empty((ys.size, xs.size), dtype=object)
        try:
            rows = list(chains)
            for r in range(ys.size):
                row = list(rows[r])
                if len(row) != xs.size:
                    raise IndexError
                grid[r] = row
            if len(rows) != ys.size:
                raise IndexError
        except (TypeError, IndexError):
            raise ValueError(f"`chains` must have shape ({ys.size}, {xs.size}) (rows: "
                             f"{names[1]}, columns: {names[0]})") from None
        n_expected = 3 if plane == "sign" else 4
        for ch in grid.ravel():
            if ch is not None and (not isinstance(ch, Chain) or ch.n != n_expected):
                raise TypeError(f"`chains` must hold saf_core.Chain objects with {n_expected} "
                                f"masses (or None), got {ch!r}")
    tasks = [(plane, (float(a), float(b)), None if chains is None else grid[r, c], beta,
              forcing, design)
             for r, b in enumerate(ys) for c, a in enumerate(xs)]
    if chains is not None:
        tasks = [t if t[2] is not None else None for t in tasks]
    rows = _run(tasks, n_workers, executor)
    return _assemble(xs, ys, names, rows)


def _run(tasks, n_workers, executor):
    todo = [t for t in tasks if t is not None]
    if executor is None and n_workers == 1:
        done = _cells(todo)
    else:
        size = max(1, len(todo) // (8 * n_workers))
        chunks = [todo[i:i + size] for i in range(0, len(todo), size)]
        with executor_for(executor, ProcessPoolExecutor, n_workers) as pool:
            futures = [pool.submit(_cells, chunk) for chunk in chunks]
            done = [row for f in futures for row in f.result()]
    it = iter(done)
    return [next(it) if t is not None else {"code": "", "error": "no chain"} for t in tasks]


def _assemble(xs, ys, names, rows):
    shape = (ys.size, xs.size)
    keys = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    layers = {}
    for key in keys:
        if key == "code":
            continue
        values = [row.get(key, np.nan if key.startswith(("mu", "grazing")) else "") for row in rows]
        kind = float if key.startswith(("mu", "grazing")) else (
            int if key.startswith("switches") else object)
        if kind is int:
            values = [0 if v == "" else v for v in values]
        layers[key] = np.array(values, dtype=kind).reshape(shape)
    code = np.array([row["code"] for row in rows], dtype=object).reshape(shape)
    return StabilityMap(xs, ys, names, code, layers)
