"""Slow-flow right-hand side: general phase-average path vs a brute-force phase grid.

The baseline is the direct tensor-product midpoint rule over all ``n`` phases of
eq. 2.  Its error is measured against the general path at several grid sizes in
this run, a power law is fitted, and the grid needed for 1e-8 is timed by scaling
the measured cost (a 1e-8 grid itself would take hours).
"""
from __future__ import annotations

import time

import numpy as np

from saf_core.slowflow import sign_average, sign_average_two_modes

TARGET = 1e-8


def grid_average(a, points):
    theta = 2 * np.pi * (np.arange(points) + 0.5) / points
    s = np.sin(theta)
    n = a.size
    total = np.zeros(n)
    # sum over the first n-1 phases by broadcasting, the last one in a loop (memory)
    head = np.zeros((points,) * (n - 1))
    for j in range(n - 1):
        shape = [1] * (n - 1)
        shape[j] = points
        head = head + a[j] * s.reshape(shape)
    for k in range(points):
        sign = np.sign(head + a[-1] * s[k])
        for i in range(n - 1):
            shape = [1] * (n - 1)
            shape[i] = points
            total[i] += np.sum(sign * s.reshape(shape))
        total[-1] += np.sum(sign) * s[k]
    return total / points**n


def best_time(fn, repeat=5):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run():
    rows = []
    a4 = np.array([1.0, 0.8, 0.6, 0.4])
    exact = sign_average(a4, nodes=40)
    t_general = best_time(lambda: sign_average(a4), repeat=20)
    err_general = np.abs(sign_average(a4) - exact).max()
    sizes = np.array([12, 20, 32, 48])
    errors, costs = [], []
    for m in sizes:
        costs.append(best_time(lambda m=m: grid_average(a4, int(m)), repeat=2))
        errors.append(np.abs(grid_average(a4, int(m)) - exact).max())
    slope, intercept = np.polyfit(np.log(sizes), np.log(errors), 1)
    needed = float(np.exp((np.log(TARGET) - intercept) / slope))
    t_grid = costs[-1] * (needed / sizes[-1]) ** 4
    rows.append(dict(name="rhs n=4 general path", value=t_general, baseline=t_grid, ratio=t_grid / t_general,
                     note=(f"{t_general * 1e3:.2f} ms/eval (error {err_general:.1e}); 4-D grid needs "
                           f"~{needed:.0f}^4 points for {TARGET:g} (error ~ N^{slope:.2f}), "
                           f"~{t_grid:.3g} s -> ratio {t_grid / t_general:.3g}x (goal >= 1000x, < 1 ms)")))
    a3 = np.array([1.0, 0.7, 0.5])
    t3 = best_time(lambda: sign_average(a3), repeat=20)
    rows.append(dict(name="rhs n=3 general path", value=t3, baseline=np.nan, ratio=np.nan,
                     note=f"{t3 * 1e3:.2f} ms/eval"))
    a2 = np.array([1.0, 0.3])
    t2q = best_time(lambda: sign_average(a2), repeat=50)
    t2c = best_time(lambda: sign_average_two_modes(*a2), repeat=50)
    rows.append(dict(name="rhs n=2 closed form vs general", value=t2c, baseline=t2q, ratio=t2q / t2c,
                     note=f"closed form {t2c * 1e6:.1f} us, general {t2q * 1e6:.1f} us, ratio {t2q / t2c:.1f}x"))
    return rows
