"""Independent references for the phase averages, by adaptive scipy quadrature.

These evaluate the averages of eqs. 2 and 12 directly from their definitions with
nested ``scipy.integrate.quad`` (breakpoints at the discontinuities), sharing no
code with ``saf_core.averaging.phase_average``.
"""
import numpy as np
from scipy import integrate, special

QUAD = dict(epsabs=1e-13, epsrel=1e-12, limit=200)


def sign_average_3(a):
    """E[sign(sum a_j sin t_j) sin t_i] for three non-negative a: t_i done exactly
    (E over t_i of sign(a_i sin t_i + c) sin t_i = (2/pi) sqrt(1 - c^2/a_i^2)_+),
    the other two phases by nested adaptive quadrature split at the kinks."""
    a = np.asarray(a, float)
    out = []
    for i in range(3):
        j, k = [m for m in range(3) if m != i]

        def inner(f1):
            c1 = a[j] * np.cos(f1)
            pts = [np.arccos(np.clip((s * a[i] - c1) / a[k], -1, 1)) for s in (-1, 1)]
            pts = sorted(p for p in pts if 1e-12 < p < np.pi - 1e-12)
            g = lambda f2: np.sqrt(max(0.0, 1 - ((c1 + a[k] * np.cos(f2)) / a[i]) ** 2))
            return integrate.quad(g, 0, np.pi, points=pts or None, **QUAD)[0] / np.pi

        pts = sorted(np.arccos(x) for s in (-1, 1) for t in (-1, 1)
                     if -1 < (x := (s * a[i] + t * a[k]) / a[j]) < 1)
        out.append(2 / np.pi * integrate.quad(inner, 0, np.pi, points=pts or None, **QUAD)[0] / np.pi)
    return np.array(out)


def mean_abs_tip_velocity(a):
    """E|sum a_j sin t_j| = (2/pi) int_0^inf (1 - prod J0(a_j t)) / t^2 dt.

    Since sum_i a_i G_i = E|X| (G = gradient of E|X|), this checks a combination of
    all components for any n through Bessel functions instead of phase integrals.
    """
    a = np.asarray(a, float)
    f = lambda t: (1 - np.prod(special.j0(a * t))) / t**2
    T = 400.0 / a.max()
    head = sum(integrate.quad(f, lo, lo + 1.0 / a.max(), **QUAD)[0]
               for lo in np.arange(0, T, 1.0 / a.max()))
    # tail: 1/t^2 exactly; the Bessel product decays like t^(-2-n/2) and oscillates
    tail = 1 / T - integrate.quad(lambda t: np.prod(special.j0(a * t)) / t**2, T, 50 * T, limit=2000)[0]
    return 2 / np.pi * (head + tail)


def heaviside_fraction_2(p, x0):
    """E[sin^2 t_i H(x0 + p1 cos t1 + p2 cos t2)] for both i, by 2-D adaptive quadrature
    of the step function (inner breakpoint at the switching phase)."""
    p = np.asarray(p, float)
    out = []
    for i in range(2):
        def inner(t1):
            c = x0 + p[0] * np.cos(t1)
            pt = np.arccos(np.clip(-c / p[1], -1, 1)) if p[1] > 0 else None
            w1 = np.sin(t1) ** 2 if i == 0 else 1.0
            g = lambda t2: w1 * (np.sin(t2) ** 2 if i == 1 else 1.0) * (c + p[1] * np.cos(t2) >= 0)
            pts = [pt] if pt is not None and 1e-12 < pt < np.pi - 1e-12 else None
            return integrate.quad(g, 0, np.pi, points=pts, **QUAD)[0] / np.pi

        pts = sorted(np.arccos(x) for s in (-1, 1) if -1 < (x := (-x0 + s * p[1]) / p[0]) < 1)
        out.append(integrate.quad(inner, 0, np.pi, points=pts or None, **QUAD)[0] / np.pi)
    return np.array(out)


def monte_carlo_averages(a, x0=None, samples=400_000, seed=0, chunk=50_000):
    """Monte Carlo ``G_i`` (``x0 is None``: sign, eq. 2) or ``P_i`` (Heaviside, eq. 12)
    with independent uniform phases; returns (mean, standard error) per component."""
    a = np.asarray(a, float)
    rng = np.random.default_rng(seed)
    total = np.zeros(a.size)
    total_sq = np.zeros(a.size)
    for start in range(0, samples, chunk):
        theta = rng.uniform(0, 2 * np.pi, (min(chunk, samples - start), a.size))
        if x0 is None:
            s = np.sin(theta)
            values = np.sign(s @ a)[:, None] * s
        else:
            values = (x0 + np.cos(theta) @ a >= 0)[:, None] * np.sin(theta) ** 2
        total += values.sum(axis=0)
        total_sq += (values**2).sum(axis=0)
    mean = total / samples
    return mean, np.sqrt((total_sq / samples - mean**2) / samples)


def bessel_quad_sign_average(a, i):
    """``G_i = (2/pi) int J1(a_i t) prod_{j!=i} J0(a_j t) dt/t`` by adaptive ``quad`` on
    unit-period pieces up to a cut-off where the product's envelope is below 1e-13
    (for n >= 8 only; the slowly decaying tail of fewer modes is not attempted)."""
    a = np.asarray(a, float)
    others = np.delete(a, i)
    f = lambda t: special.j1(a[i] * t) * np.prod(special.j0(others * t)) / t
    env = lambda T: np.prod(np.sqrt(2 / (np.pi * a * T))) / T
    T = 1.0
    while env(T) * T > 1e-13:
        T *= 1.25
    step = np.pi / a.sum()
    edges = np.append(np.arange(0, T, step), T)
    return 2 / np.pi * sum(integrate.quad(f, lo, hi, **QUAD)[0] for lo, hi in zip(edges[:-1], edges[1:]))
