"""Resonant slow-flow right-hand side next to :meth:`SlowFlow.rhs`, same chain, same run.

The 2-DOF near-1:1 chain of tests/test_resonant_simulation.py (omega_2/omega_1 = 1.05,
q = 1.5): the sign-forcing 1:1 closed form, the general root-based p:r path (3:1 on a
chain with omega_2/omega_1 = 3.05) and the Heaviside 1:1 path, each per call (median of
repeats), with the ratio to ``SlowFlow.rhs`` of the same chain and forcing.
"""
from __future__ import annotations

import numpy as np

import saf_core as saf
from benchmarks.bench_slowflow import median_time


def _row(name, chain, forcing, ratio, A):
    flow = saf.ResonantSlowFlow(chain, forcing, (1, 2), ratio)
    slow = saf.SlowFlow(chain, forcing)
    t_res = median_time(lambda: flow.rhs(A, 1.3), repeat=200)
    t_sf = median_time(lambda: slow.rhs(A), repeat=200)
    return dict(name=name, value=t_res, baseline=t_sf, ratio=t_sf / t_res,
                note=(f"{t_res * 1e6:.1f} us/eval ({flow.method}); SlowFlow.rhs {t_sf * 1e6:.1f} us "
                      f"({slow.method}); resonant/independent {t_res / t_sf:.2f}x"))


def run():
    near = saf.two_dof_chain(1.05, 1.5, beta=0.02)
    sign = saf.SignForcing(0.02)
    A = saf.axial_amplitudes(near, sign) * np.array([1.0, 0.3])
    rows = [_row("resonant rhs 1:1 sign, n=2", near, sign, (1, 1), A)]
    third = saf.two_dof_chain(3.05, 1.0, beta=0.02)
    A3 = saf.axial_amplitudes(third, sign) * np.array([1.0, 0.3])
    rows.append(_row("resonant rhs 3:1 sign, n=2 (general)", third, sign, (3, 1), A3))
    eps = 1.4 * near.beta * near.omega[0] ** 2 / near.tip[0] ** 2
    heavi = saf.HeavisideForcing(eps, 0.003 * near.tip[-1])
    Ah = saf.axial_amplitudes(near, heavi)[0] * np.array([1.0, 0.3])  # q~_1 = 1.4 sets the scale
    rows.append(_row("resonant rhs 1:1 Heaviside, n=2", near, heavi, (1, 1), Ah))
    return rows
