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

from .._util.validation import as_positive_vector, as_scalar_in
from ..model.chain import q_matrix_from_ratios
from .axial import (code_from_eigenvalues, heaviside_axial_eigenvalue_ratios,
                    sign_axial_eigenvalue_ratios, stable_modes)
from .critical import PLANE_LETTERS, planar_saddle_eigenvalue_ratio


def q_matrix_from_q(q) -> np.ndarray:
    """``q_ij`` from the paper's ``q_j = q_{1,j+1}``: ``q_ij = q_{1j}/q_{1i}`` (``q_11 = 1``)."""
    return q_matrix_from_ratios(as_positive_vector(q, "q"))


def stability_code_from_q(q) -> str:
    """Sign-forcing stability code (``"SSU"``...) from the ``n-1`` values ``q`` alone.

    Examples
    --------
    >>> stability_code_from_q([1.067, 0.422])
    'SSU'
    >>> stability_code_from_q([0.39])
    'SU'
    """
    return code_from_eigenvalues(sign_axial_eigenvalue_ratios(q_matrix_from_q(q)))


def stability_code_from_q_tilde(q_tilde) -> str:
    """Heaviside-forcing stability code (``x0 > 0``) from the ``q~`` values alone.

    Examples
    --------
    >>> stability_code_from_q_tilde([0.5, 1.55, 0.5, 1.55])
    'USUS'
    """
    return code_from_eigenvalues(heaviside_axial_eigenvalue_ratios(as_positive_vector(q_tilde, "q_tilde")))


@dataclass(frozen=True, eq=False)
class StabilityMap:
    """A labelled 2-D stability map.

    Attributes
    ----------
    x, y : ndarray
        Grid values of the two parameters (``x`` varies along columns).
    names : tuple of str
        Parameter names: ``("q1", "q2")`` for sign forcing, ``("q_tilde2", "q_tilde4")``
        for Heaviside forcing.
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
        """Number of stable single-mode cycles (letters ``S``) in each cell's code."""
        return np.vectorize(lambda c: c.count("S"))(self.code)

    def at(self, x: float, y: float) -> dict:
        """The grid cell nearest to ``(x, y)``: its grid values, code and every layer.

        Nearest in each parameter separately (the grid is a product); a point on the grid
        is looked up exactly.  Values outside the grid's range raise ``ValueError``
        rather than returning an edge cell.

        Examples
        --------
        >>> m = stability_map_q([0.1, 1.14], [0.1, 1.19])
        >>> cell = m.at(1.14, 0.1)
        >>> cell["code"], cell["q1"], cell["q2"]
        ('SSU', 1.14, 0.1)
        """
        index = []
        for value, grid, name in ((x, self.x, self.names[0]), (y, self.y, self.names[1])):
            value = float(value)
            lo, hi = float(np.min(grid)), float(np.max(grid))
            if not lo <= value <= hi:
                raise ValueError(f"`{name}` = {value!r} lies outside the map's range [{lo}, {hi}]")
            index.append(int(np.abs(np.asarray(grid) - value).argmin()))
        c, r = index
        cell = {self.names[0]: float(self.x[c]), self.names[1]: float(self.y[r]),
                "code": self.code[r, c]}
        cell.update({k: v[r, c] for k, v in self.layers.items()})
        return cell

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
    ``"+"`` (repelling) or ``""`` (no saddle in that plane); ``ratio_alpha`` etc. hold
    the out-of-plane eigenvalue in units of the out-of-plane decay rate.

    Examples
    --------
    >>> m = stability_map_q([0.1, 1.14], [0.1, 1.19])
    >>> m.code.tolist()
    [['SUU', 'SSU'], ['SUS', 'SSS']]
    """
    x, y = as_positive_vector(q1, "q1"), as_positive_vector(q2, "q2")
    # every grid point at once: q matrices of shape (3, 3, len(y), len(x))
    qm = q_matrix_from_ratios(np.stack(np.meshgrid(x, y)))
    stable = stable_modes(sign_axial_eigenvalue_ratios(qm))          # (mode, row, column)
    code = np.array(["".join(letters) for letters in
                     np.where(stable, "S", "U").reshape(3, -1).T], dtype=object)
    code = code.reshape(y.size, x.size)
    layers = {}
    for pair, name in PLANE_LETTERS.items():
        out_mode = ({1, 2, 3} - set(pair)).pop()
        g = planar_saddle_eigenvalue_ratio(qm, pair, out_mode)
        layers[f"ratio_{name}"] = g
        layers[name] = np.where(np.isnan(g), "", np.where(g < 0, "-", "+")).astype(object)
    return StabilityMap(x, y, ("q1", "q2"), code, layers)


def stability_map_q_tilde(q_tilde2, q_tilde4, q_tilde_other=0.5) -> StabilityMap:
    """4-DOF Heaviside map on the grid ``q~2 x q~4`` with ``q~1 = q~3 = q_tilde_other < 1`` (Fig. 8(d)).

    Layer ``category``: ``"mode 2"``, ``"mode 4"``, ``"bistable"`` or ``"none"``.

    Examples
    --------
    >>> stability_map_q_tilde([1.66, 1.23], [1.23, 1.77]).layers["category"].tolist()
    [['mode 2', 'bistable'], ['bistable', 'mode 4']]
    """
    x, y = as_positive_vector(q_tilde2, "q_tilde2"), as_positive_vector(q_tilde4, "q_tilde4")
    other = as_scalar_in(q_tilde_other, "q_tilde_other", 0.0, 1.0)   # modes 1, 3 below threshold
    code = np.empty((y.size, x.size), dtype=object)
    category = np.empty((y.size, x.size), dtype=object)
    names = {"SS": "bistable", "SU": "mode 2", "US": "mode 4", "UU": "none"}
    for r, b in enumerate(y):
        for c, a in enumerate(x):
            full = code_from_eigenvalues(heaviside_axial_eigenvalue_ratios([other, a, other, b]))
            code[r, c] = full
            category[r, c] = names[full[1] + full[3]]
    return StabilityMap(x, y, ("q_tilde2", "q_tilde4"), code, {"category": category})
