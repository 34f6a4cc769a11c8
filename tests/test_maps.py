"""Stability maps (Figs. 4, 5, 8(d)) against chain-level computations."""
import numpy as np
import pytest

import saf_core as saf
from saf_core import stability_code_from_q, stability_map_q, stability_map_q_tilde

SIGN = saf.SignForcing(eps=0.02)


def test_q_map_agrees_with_designed_chains_and_table_1():
    q1 = np.array([0.1, 0.422, 1.067, 1.14, 1.711, 2.678])
    q2 = np.array([0.1, 0.744, 1.389, 3.0])
    m = stability_map_q(q1, q2)
    for r, b in enumerate(q2):
        for c, a in enumerate(q1):
            table_1 = "".join([
                "S" if (a < 2 and b < 2) else "U",
                "S" if (a > 0.5 and b / a < 2) else "U",
                "S" if (b > 0.5 and b / a > 0.5) else "U",
            ])
            assert m.code[r, c] == table_1
    for q, code in [((0.1, 0.1), "SUU"), ((1.067, 0.422), "SSU"), ((1.14, 1.19), "SSS"),
                    ((2.678, 0.744), "USU"), ((0.1, 1.389), "SUS"), ((0.422, 3), "UUS"),
                    ((1.711, 3), "USS")]:  # the paper's seven cases (Figs. 6, 9)
        ch = saf.design_for_q(q, beta=0.02)
        assert stability_code_from_q(q) == code
        assert saf.stability_code(ch, SIGN) == code == numerical_code(ch)
        assert stability_map_q([q[0]], [q[1]]).code[0, 0] == code


def numerical_jacobian(sf, A):
    """Finite-difference Jacobian of the slow flow's right-hand side at ``A``: central
    differences along active modes, one-sided into ``A_j > 0`` along inactive ones
    (amplitudes are non-negative)."""
    h = 1e-6 * np.max(A)
    J = np.empty((A.size, A.size))
    for j in range(A.size):
        up, down = A.copy(), A.copy()
        up[j] += h
        if A[j] > 0:
            down[j] -= h
            J[:, j] = (sf.rhs(up) - sf.rhs(down)) / (2 * h)
        else:
            J[:, j] = (sf.rhs(up) - sf.rhs(A)) / h
    return J


def numerical_code(ch):
    """Stability code from the eigenvalues of the numerical Jacobian at each axial point."""
    sf = saf.SlowFlow(ch, SIGN)
    letters = []
    for k, a_star in enumerate(saf.axial_amplitudes(ch, SIGN)):
        A = np.zeros(ch.n)
        A[k] = a_star
        lam = np.real(np.linalg.eigvals(numerical_jacobian(sf, A)))
        letters.append("S" if np.all(lam < 0) else "U")
    return "".join(letters)


def test_planar_saddle_layers_follow_table_2_and_chain_eigenvalues():
    q1, q2 = np.array([0.4, 0.8, 1.14, 2.2]), np.array([0.3, 1.19, 2.5])
    m = stability_map_q(q1, q2)
    for r, b in enumerate(q2):
        for c, a in enumerate(q1):
            assert (m.layers["alpha"][r, c] != "") == (0.5 < a < 2)
            assert (m.layers["beta"][r, c] != "") == (0.5 < b < 2)
            assert (m.layers["gamma"][r, c] != "") == (0.5 < b / a < 2)
    ch = saf.design_for_q([1.14, 1.19], beta=0.02)
    labels = {p.label for pair in [(1, 2), (1, 3), (2, 3)] for p in saf.mixed_points(ch, SIGN, modes=pair)}
    layer = {f"{name}{m.layers[name][1, 2]}" for name in ("alpha", "beta", "gamma")}
    assert labels == layer


def test_q_tilde_map_matches_heaviside_chains_at_fig_8_points():
    m = stability_map_q_tilde([1.66, 1.55, 1.23], [1.23, 1.55, 1.77])
    forcing = saf.HeavisideForcing(eps=0.05, x0=0.03)
    for r, c in [(0, 0), (1, 1), (2, 2)]:
        qt = [0.5, m.x[c], 0.5, m.y[r]]
        ch = saf.design_for_q_tilde(qt, eps=0.05, beta=0.02, screen="off")   # averaged flow only
        assert saf.stability_code(ch, forcing) == m.code[r, c]
    assert m.layers["category"][0, 0] == "mode 2" and m.layers["category"][2, 2] == "mode 4"
    assert m.layers["category"][1, 1] == "bistable"


def test_at_looks_up_the_nearest_cell_and_refuses_points_outside():
    q1, q2 = np.array([0.1, 1.067, 2.678]), np.array([0.1, 0.422, 0.744])
    m = stability_map_q(q1, q2)
    assert m.at(1.067, 0.422)["code"] == m.code[1, 1] == "SSU"
    cell = m.at(1.0, 0.7)                              # nearest: (1.067, 0.744)
    assert (cell["q1"], cell["q2"], cell["code"]) == (1.067, 0.744, m.code[2, 1])
    assert cell["alpha"] == m.layers["alpha"][2, 1]
    t = stability_map_q_tilde([1.23, 1.66], [1.23, 1.77])
    assert t.names == ("q_tilde2", "q_tilde4") and t.at(1.66, 1.23)["category"] == "mode 2"
    with pytest.raises(ValueError, match="`q1`"):
        m.at(3.0, 0.2)
    with pytest.raises(ValueError, match="`q_tilde4`"):
        t.at(1.5, 1.0)


def test_to_frame_is_long_format():
    df = stability_map_q(np.linspace(0.2, 3, 5), np.linspace(0.2, 3, 4)).to_frame()
    assert len(df) == 20 and {"q1", "q2", "code", "n_stable", "alpha"} <= set(df.columns)
    assert df["n_stable"].min() >= 1  # at least one stable mode everywhere


def test_bad_arguments():
    with pytest.raises(ValueError, match="`q1` must be positive and finite"):
        stability_map_q([0.0, 1.0], [1.0])
    with pytest.raises(ValueError, match="`q_tilde_other` must lie in"):
        stability_map_q_tilde([1.5], [1.5], q_tilde_other=1.2)
    with pytest.raises(ValueError, match="`q` must be positive and finite"):
        stability_code_from_q([np.nan])
