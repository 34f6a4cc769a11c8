"""Closed-form phase averages of a 1:1 pair along its resonant curve, and the evaluation of
the switching function's trigonometric polynomial (see :mod:`saf_core.resonance.flow`)."""
from __future__ import annotations

import math

import numpy as np


def laurent_eval(coef, u):
    """Real trigonometric polynomial ``sum_k coef[k+K] e^{iku}`` and its derivative at ``u``."""
    K = (coef.size - 1) // 2
    k = np.arange(-K, K + 1)
    e = np.exp(1j * np.multiply.outer(u, k))
    return np.real(e @ coef), np.real(e @ (1j * k * coef))


def heaviside_alone(P: float, x0: float):
    """``<H>`` and ``<H sin^2 u>`` for one sinusoid of amplitude ``P > 0`` under the offset
    ``x0`` (the closed forms behind eq. 18)."""
    z = min(max(x0 / P, -1.0), 1.0)
    arc = math.acos(-z)
    return arc / math.pi, (arc + z * math.sqrt(1 - z * z)) / (2 * math.pi)


def sign_pair_averages(b_i: float, b_j: float, psi: float, g: float):
    """``G_i, G_j, C_i, C_j`` of a 1:1 pair under sign forcing, whose tip velocity
    contributions ``b_i``, ``b_j`` add to one sinusoid of amplitude ``R`` and phase ``chi``
    (``z = b_i + b_j e^{i psi}``); ``g`` is the sign average of that sinusoid among the
    other modes' contributions."""
    chi = math.atan2(b_j * math.sin(psi), b_i + b_j * math.cos(psi))
    return (math.cos(chi) * g, math.cos(psi - chi) * g,
            math.sin(chi) * g, math.sin(chi - psi) * g)


def heaviside_pair_averages(p_i: float, p_j: float, b_i: float, b_j: float, psi: float,
                             h0: float, h2: float):
    """``G_i, G_j, C_i, C_j`` of a 1:1 pair under Heaviside forcing: tip displacement
    contributions ``p`` (they set the switching phase ``chi`` of
    ``z = p_i + p_j e^{i psi}``), velocity contributions ``b``, and ``h0 = <H>``,
    ``h2 = <H> - 2 <H sin^2 u>`` of the combined sinusoid."""
    chi = math.atan2(p_j * math.sin(psi), p_i + p_j * math.cos(psi))
    alpha = (-chi, psi - chi)                   # theta_k = u + alpha_k
    out = []
    for a_k in alpha:
        ss = [0.5 * math.cos(a - a_k) * h0 - 0.5 * math.cos(a + a_k) * h2 for a in alpha]
        sc = [0.5 * math.sin(a + a_k) * h2 + 0.5 * math.sin(a - a_k) * h0 for a in alpha]
        out.append((b_i * ss[0] + b_j * ss[1], b_i * sc[0] + b_j * sc[1]))
    (G_i, C_i), (G_j, C_j) = out
    return G_i, G_j, C_i, C_j
