"""Monodromy matrices and Floquet multipliers of switched periodic orbits.

A periodic orbit of the switched chain is a closed chain of ``N`` segments: segment
``i`` runs in region ``r_i`` for a time ``tau_i`` from the switch state ``z_{i-1}`` to the
switch state ``z_i`` (``z_N = z_0``), and the region flips at every switch.  A
perturbation ``dz`` of the start propagates linearly along a segment by the segment's
matrix exponential ``E_i = e^{A_{r_i} tau_i}`` (:mod:`.flow`).  At a switch the vector
field jumps from ``f-`` to ``f+``; a perturbed trajectory reaches the surface
``g(z) = gvec.z + gconst = 0`` a time ``-gvec.dz/(gvec.f-)`` early or late, and during
that time it moves with the wrong field.  To first order this is the *saltation matrix*

    S = I + (f+ - f-) gvec^T / (gvec . f-),

the standard correction for transversal crossings of a switching surface (Aizerman &
Gantmakher; di Bernardo, Budd, Champneys & Kowalczyk, *Piecewise-smooth Dynamical
Systems*, Springer 2008; Leine & Nijmeijer,
*Dynamics and Bifurcations of Non-Smooth Mechanical Systems*, Springer 2004).  With the start just after
the switch into ``r_1`` the monodromy matrix is

    M = S_N E_N ... S_2 E_2 S_1 E_1,

and ``M f_{r_1}(z_0) = f_{r_1}(z_0)``: one multiplier is 1 (the phase along the orbit),
the *trivial* one.  The others are the eigenvalues of the Poincare map on the surface,
whose Jacobian is ``Pi M`` restricted to the surface's tangent space, with
``Pi = I - f gvec^T/(gvec . f)`` projecting along the flow: since ``gvec`` is a
coordinate vector (``v_n`` or ``x_n``), that restriction is ``Pi M`` with the surface
coordinate's row and column deleted.  Its ``2n - 1`` eigenvalues are the non-trivial
multipliers; the orbit is asymptotically (orbitally) stable when all lie inside the
unit circle.  The eigenvalue of ``M`` nearest 1 is reported too: its distance from 1
measures how exactly the orbit closes.

When a parameter moves, a cycle loses stability where the largest multipliers leave the
unit circle: through ``+1`` (a fold or a branching of cycles), through ``-1`` (period
doubling), or as a complex pair ``e^{+-i theta}`` (a torus, or Neimark-Sacker,
bifurcation, out of which quasi-periodic motion can be born) -- :func:`crossing_kind`.
"""
from __future__ import annotations

import numpy as np

#: A critical multiplier whose argument is within this of 0 or pi counts as real.
REAL_ANGLE_TOL = 1e-6


def saltation(f_minus, f_plus, gvec) -> np.ndarray:
    """``I + (f+ - f-) gvec^T / (gvec . f-)`` for a transversal crossing."""
    f_minus, f_plus = np.asarray(f_minus, float), np.asarray(f_plus, float)
    return np.eye(f_minus.size) + np.outer(f_plus - f_minus, gvec) / float(gvec @ f_minus)


def monodromy(flow, states, taus, regions) -> np.ndarray:
    """``M = S_N E_N ... S_1 E_1`` of the orbit with switch states ``states[0..N-1]``
    (``states[i]`` starts segment ``i`` in ``regions[i]`` for ``taus[i]``)."""
    N = len(taus)
    M = np.eye(flow.dim)
    for i in range(N):
        r, r_next = regions[i], regions[(i + 1) % N]
        z_end = states[(i + 1) % N]
        S = saltation(flow.field(r, z_end), flow.field(r_next, z_end), flow.gvec)
        M = S @ (flow.expm(r, taus[i]) @ M)
    return M


def poincare_jacobian(flow, M, z0, r0) -> np.ndarray:
    """Jacobian of the Poincare map on the switching surface, in the coordinates of the
    state without the surface coordinate."""
    f = flow.field(r0, z0)
    Pi = np.eye(flow.dim) - np.outer(f, flow.gvec) / float(flow.gvec @ f)
    keep = np.delete(np.arange(flow.dim), flow.surface_index)
    return (Pi @ M)[np.ix_(keep, keep)]


def split_multipliers(flow, M, z0, r0):
    """``(trivial, nontrivial)``: the eigenvalue of ``M`` nearest 1, and the ``2n - 1``
    eigenvalues of the Poincare map sorted by modulus (largest first; ties by argument)."""
    mu = np.linalg.eigvals(poincare_jacobian(flow, M, z0, r0))
    order = np.lexsort((-np.abs(np.angle(mu)), -np.abs(mu)))
    full = np.linalg.eigvals(M)
    trivial = complex(full[np.argmin(np.abs(full - 1))])
    return trivial, mu[order]


def crossing_kind(multipliers) -> str:
    """How the largest multipliers sit on/near the unit circle: ``"+1"``, ``"-1"`` or
    ``"complex pair"`` (judged from the multiplier of largest modulus)."""
    mu = np.asarray(multipliers, complex)
    lead = mu[np.argmax(np.abs(mu))]
    angle = abs(float(np.angle(lead)))
    if angle < REAL_ANGLE_TOL or abs(lead.imag) < REAL_ANGLE_TOL * abs(lead):
        return "+1" if lead.real > 0 else "-1"
    if abs(angle - np.pi) < REAL_ANGLE_TOL:
        return "-1"
    return "complex pair"
