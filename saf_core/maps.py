"""Stability maps in parameter planes: they need only the q values, not a chain.

* :func:`stability_map_q` -- 3-DOF sign forcing in the ``q1``-``q2`` plane: the S/U
  category of each mode (Table 1, Fig. 4) and the planar saddles with their
  out-of-plane character (Table 2, eqs. 9-10, Fig. 5).
* :func:`stability_map_q_tilde` -- 4-DOF Heaviside forcing in the ``q~2``-``q~4`` plane
  with ``q~1, q~3 < 1`` (Table 3, eqs. 13-14, Fig. 8(d)).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validation import as_positive_vector
from .critical import (
    PLANE_LETTERS,
    code_from_growth,
    heaviside_axial_growth,
    planar_saddle_growth,
    sign_axial_growth,
)


def q_matrix_from_q(q) -> np.ndarray:
    """``q_ij`` from the paper's ``q_j = q_{1,j+1}``: ``q_ij = q_{1j}/q_{1i}`` (``q_11 = 1``)."""
    q = as_positive_vector(q, "q")
    full = np.r_[1.0, q]
    return full[None, :] / full[:, None]


def stability_code_from_q(q) -> str:
    """Sign-forcing stability code (``"SSU"``...) from the ``n-1`` values ``q`` alone.

    Examples
    --------
    >>> stability_code_from_q([1.067, 0.422])
    'SSU'
    >>> stability_code_from_q([0.39])
    'SU'
    """
    return code_from_growth(sign_axial_growth(q_matrix_from_q(q)))


def stability_code_from_q_tilde(q_tilde) -> str:
    """Heaviside-forcing stability code (``x0 > 0``) from the ``q~`` values alone.

    Examples
    --------
    >>> stability_code_from_q_tilde([0.5, 1.55, 0.5, 1.55])
    'USUS'
    """
    return code_from_growth(heaviside_axial_growth(as_positive_vector(q_tilde, "q_tilde")))


@dataclass
class StabilityMap:
    """A labelled 2-D stability map.

    Attributes
    ----------
    x, y : ndarray
        Grid values of the two parameters (``x`` varies along columns).
    names : tuple of str
        Parameter names, e.g. ``("q1", "q2")``.
    code : ndarray of str, shape (len(y), len(x))
        Stability code at each grid point.
    layers : dict of str -> ndarray
        Further per-point fields (planar saddle labels, eigenvalue ratios).
    """

    x: np.ndarray
    y: np.ndarray
    names: tuple
    code: np.ndarray
    layers: dict

    @property
    def n_stable(self) -> np.ndarray:
        return np.vectorize(lambda c: c.count("S"))(self.code)

    def to_frame(self):
        """Long table: one row per grid point."""
        import pandas as pd

        X, Y = np.meshgrid(self.x, self.y)
        data = {self.names[0]: X.ravel(), self.names[1]: Y.ravel(), "code": self.code.ravel(),
                "n_stable": self.n_stable.ravel()}
        data.update({k: v.ravel() for k, v in self.layers.items()})
        return pd.DataFrame(data)


def stability_map_q(q1, q2) -> StabilityMap:
    """3-DOF sign-forcing map on the grid ``q1 x q2`` (Fig. 4, Table 2, Fig. 5).

    Layers: ``alpha``/``beta``/``gamma`` hold ``"-"`` (attracting planar saddle),
    ``"+"`` (repelling) or ``""`` (no saddle in that plane); ``growth_alpha`` etc. hold
    the out-of-plane eigenvalue in units of the out-of-plane decay rate.

    Examples
    --------
    >>> m = stability_map_q([0.1, 1.14], [0.1, 1.19])
    >>> m.code.tolist()
    [['SUU', 'SSU'], ['SUS', 'SSS']]
    """
    x, y = as_positive_vector(q1, "q1"), as_positive_vector(q2, "q2")
    code = np.empty((y.size, x.size), dtype=object)
    layers = {name: np.empty((y.size, x.size), dtype=object) for name in ("alpha", "beta", "gamma")}
    layers.update({f"growth_{name}": np.full((y.size, x.size), np.nan) for name in ("alpha", "beta", "gamma")})
    for r, b in enumerate(y):
        for c, a in enumerate(x):
            qm = q_matrix_from_q([a, b])
            code[r, c] = code_from_growth(sign_axial_growth(qm))
            for pair, name in PLANE_LETTERS.items():
                out_mode = ({1, 2, 3} - set(pair)).pop()
                g = planar_saddle_growth(qm, pair, out_mode)
                layers[f"growth_{name}"][r, c] = g
                layers[name][r, c] = "" if np.isnan(g) else ("-" if g < 0 else "+")
    return StabilityMap(x, y, ("q1", "q2"), code, layers)


def stability_map_q_tilde(q2, q4, q_tilde_other=0.5) -> StabilityMap:
    """4-DOF Heaviside map on the grid ``q~2 x q~4`` with ``q~1 = q~3 = q_tilde_other < 1`` (Fig. 8(d)).

    Layer ``category``: ``"mode 2"``, ``"mode 4"``, ``"bistable"`` or ``"none"``.

    Examples
    --------
    >>> stability_map_q_tilde([1.66, 1.23], [1.23, 1.77]).layers["category"].tolist()
    [['mode 2', 'bistable'], ['bistable', 'mode 4']]
    """
    x, y = as_positive_vector(q2, "q2"), as_positive_vector(q4, "q4")
    other = float(q_tilde_other)
    if not 0 < other < 1:
        raise ValueError("`q_tilde_other` must lie in (0, 1): modes 1 and 3 stay below threshold")
    code = np.empty((y.size, x.size), dtype=object)
    category = np.empty((y.size, x.size), dtype=object)
    names = {"SS": "bistable", "SU": "mode 2", "US": "mode 4", "UU": "none"}
    for r, b in enumerate(y):
        for c, a in enumerate(x):
            full = code_from_growth(heaviside_axial_growth([other, a, other, b]))
            code[r, c] = full
            category[r, c] = names[full[1] + full[3]]
    return StabilityMap(x, y, ("q2", "q4"), code, {"category": category})
