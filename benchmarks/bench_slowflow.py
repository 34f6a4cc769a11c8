"""Slow-flow right-hand side: general phase-average path vs a brute-force phase grid.

The baseline is the direct tensor-product midpoint rule over all ``n`` phases of
eq. 2.  Its error is measured against the general path at several grid sizes in
this run, a power law is fitted, and the grid needed for 1e-8 is timed by scaling
the measured cost (a 1e-8 grid itself would take hours).
"""
from __future__ import annotations

import time

import numpy as np

from saf_core.averaging.slowflow import sign_average, sign_average_two_modes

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


def median_time(fn, repeat=5):
    """Median seconds of ``repeat`` calls (the machine is shared: the median, not the best)."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def run():
    rows = []
    a4 = np.array([1.0, 0.8, 0.6, 0.4])
    exact = sign_average(a4, nodes=40)
    t_general = median_time(lambda: sign_average(a4), repeat=20)
    err_general = np.abs(sign_average(a4) - exact).max()
    sizes = np.array([12, 20, 32, 48])
    errors, costs = [], []
    for m in sizes:
        costs.append(median_time(lambda m=m: grid_average(a4, int(m)), repeat=2))
        errors.append(np.abs(grid_average(a4, int(m)) - exact).max())
    slope, intercept = np.polyfit(np.log(sizes), np.log(errors), 1)
    needed = float(np.exp((np.log(TARGET) - intercept) / slope))
    t_grid = costs[-1] * (needed / sizes[-1]) ** 4
    rows.append(dict(name="rhs n=4 general path", value=t_general, baseline=t_grid, ratio=t_grid / t_general,
                     note=(f"{t_general * 1e3:.2f} ms/eval (error {err_general:.1e}); 4-D grid needs "
                           f"~{needed:.0f}^4 points for {TARGET:g} (error ~ N^{slope:.2f}), "
                           f"~{t_grid:.3g} s -> ratio {t_grid / t_general:.3g}x (goal >= 1000x, < 1 ms)")))
    a3 = np.array([1.0, 0.7, 0.5])
    t3 = median_time(lambda: sign_average(a3), repeat=20)
    rows.append(dict(name="rhs n=3 general path", value=t3, baseline=np.nan, ratio=np.nan,
                     note=f"{t3 * 1e3:.2f} ms/eval"))
    a2 = np.array([1.0, 0.3])
    t2q = median_time(lambda: sign_average(a2), repeat=50)
    t2c = median_time(lambda: sign_average_two_modes(*a2), repeat=50)
    rows.append(dict(name="rhs n=2 closed form vs general", value=t2c, baseline=t2q, ratio=t2q / t2c,
                     note=f"closed form {t2c * 1e6:.1f} us, general {t2q * 1e6:.1f} us, ratio {t2q / t2c:.1f}x"))
    rows += scaling_rows() + jacobian_rows() + critical_rows()
    return rows


# ---------------------------------------------------------------------------
# issue 11: nested quadrature vs Bessel-product integrals, n = 2..20
# ---------------------------------------------------------------------------

def median_time_within(fn, repeat=7, budget=3.0):
    """(median wall time, calls) of ``fn`` over up to ``repeat`` calls, fewer once
    ``budget`` seconds are spent (for slow baselines)."""
    times = []
    start = time.perf_counter()
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
        if time.perf_counter() - start > budget and len(times) >= 1:
            break
    return float(np.median(times)), len(times)


def contributions(n, kind, seed=11):
    rng = np.random.default_rng(seed + n)
    if kind == "comparable":
        return rng.uniform(0.2, 1.0, n)
    return np.r_[1.0, rng.uniform(0.02, 0.1, n - 1)]  # one dominant contribution


def reference_average(a):
    """High-accuracy G(a): Bessel integrals with tightened tolerances, contour and panels."""
    from saf_core.averaging import bessel_average as ba

    saved = ba.TAIL_Z, ba.CONTOUR_STEP, ba.PANEL_PHASE
    ba.TAIL_Z, ba.CONTOUR_STEP, ba.PANEL_PHASE = 30.0, 0.06, 8.0
    try:
        return ba.sign_average(a, tol=1e-14)
    finally:
        ba.TAIL_Z, ba.CONTOUR_STEP, ba.PANEL_PHASE = saved


NESTED_MAX_N = {"comparable": 8, "dominant": 20}


def scaling_rows():
    from saf_core.averaging import bessel_average as ba
    from saf_core.averaging.slowflow import general_path

    rows = []
    for kind in ("comparable", "dominant"):
        for n in list(range(2, 11)) + [12, 14, 16, 20]:
            if kind == "dominant" and n not in (2, 3, 4, 6, 8, 12, 20):
                continue
            a = contributions(n, kind)
            path = general_path(a)
            new = (lambda: ba.sign_average(a)) if path == "bessel" else (lambda: sign_average(a))
            new()
            t_new, _ = median_time_within(new, repeat=15)
            ref = reference_average(a)
            err_new = np.abs(new() - ref).max()
            if n <= NESTED_MAX_N[kind]:
                sign_average(a)
                t_old, reps = median_time_within(lambda: sign_average(a), repeat=5, budget=4.0)
                err_old = np.abs(sign_average(a) - ref).max()
                old = f"nested {t_old * 1e3:.3g} ms (median of {reps}, error {err_old:.1e})"
                ratio = t_old / t_new
            else:
                t_old, ratio = np.nan, np.nan
                old = "nested not timed (grows ~3x per mode)"
            rows.append(dict(name=f"rhs {kind} n={n}", value=t_new, baseline=t_old, ratio=ratio,
                             note=(f"{path} {t_new * 1e3:.3g} ms (error {err_new:.1e}) | {old}"
                                   + (f" | {ratio:.3g}x" if np.isfinite(ratio) else ""))))
    return rows


def jacobian_rows():
    import saf_core as saf

    rows = []
    for n in (4, 8, 20):
        rng = np.random.default_rng(n)
        ch = saf.Chain(rng.uniform(0.3, 2, n), rng.uniform(0.3, 2, n), beta=0.01)
        sf = saf.SlowFlow(ch, saf.SignForcing(0.02))
        A = rng.uniform(0.2, 1.0, n) / (ch.tip * ch.omega)  # comparable contributions
        sf.jacobian(A)
        t_jac, _ = median_time_within(lambda: sf.jacobian(A), repeat=9)
        t_rhs, _ = median_time_within(lambda: sf.rhs(A), repeat=15)
        t_fd = 2 * n * t_rhs  # a central difference costs 2n right-hand sides
        rows.append(dict(name=f"exact Jacobian, sign, n={n}", value=t_jac, baseline=t_fd, ratio=t_fd / t_jac,
                         note=(f"{t_jac * 1e3:.3g} ms vs central differences 2n x rhs = {t_fd * 1e3:.3g} ms "
                               f"({t_fd / t_jac:.2g}x)")))
    return rows


def critical_rows():
    import saf_core as saf
    from saf_core import SlowFlow

    class OldFlow(SlowFlow):
        """The pre-issue-11 path: nested quadrature and a central-difference Jacobian."""

        def jacobian(self, A, tol=None, rel_step=1e-6):
            A = np.asarray(A, float)
            h = rel_step * max(np.abs(A).max(), 1e-300)
            cols = [(self.rhs(A + h * e) - self.rhs(A - h * e)) / (2 * h) for e in np.eye(self.n)]
            return np.array(cols).T

    rows = []
    rng = np.random.default_rng(8)
    ch = saf.Chain(rng.uniform(0.3, 2, 8), rng.uniform(0.3, 2, 8), beta=0.01)
    sign = saf.SignForcing(0.02)
    new = lambda: saf.find_critical_points(SlowFlow(ch, sign))
    pts = new()
    t_new, reps = median_time_within(new, repeat=3, budget=20.0)
    t0 = time.perf_counter()
    old_pts = saf.find_critical_points(OldFlow(ch, sign, method="nested"))
    t_old = time.perf_counter() - t0
    same = len(pts) == len(old_pts) and all(
        p.modes == q.modes and np.allclose(p.amplitudes, q.amplitudes, rtol=1e-6) for p, q in zip(pts, old_pts))
    rows.append(dict(name="find_critical_points, sign, n=8", value=t_new, baseline=t_old, ratio=t_old / t_new,
                     note=(f"{t_new:.2f} s (median of {reps}; goal <= 5 s), {len(pts)} points | nested + "
                           f"finite differences (same solver: face-restricted, snapping) {t_old:.1f} s (one run), "
                           f"same points: {same}")))
    return rows
