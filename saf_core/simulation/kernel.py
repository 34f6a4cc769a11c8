"""Compiled event loop of the exact simulator (numba).

Between switches the state is ``Xeq_r + Re(V_r z(t))`` with ``z(t) = z(0) exp(mu_r t)``
(see :mod:`saf_core.simulation.switched`).  The loop samples the switching function
``g(t) = geq_r + Re(sum gc z)`` on a grid of an eighth of the fastest period (one
complex multiplication per eigenvalue and sample), brackets its first sign change and
refines the root by a safeguarded Newton iteration on the closed form, to a few ulps.
It then maps the eigen-coefficients into the other region and goes on.

Conventions (documented for users in :func:`saf_core.simulation.simulate.simulate`):

* Region 1 is ``g > 0`` (``s = +1``), region 0 is ``g < 0`` (``s = -1``).  A switch is
  the first time ``s*g`` becomes negative.
* Start on the surface (``g = 0``): the region is chosen from the time derivatives of
  ``g`` under both regions' flows, see :func:`choose_region`.
* Grazing (a double root, ``g`` touches 0 without changing sign) is no switch.  A dip
  of ``s*g`` below zero *between* two samples (two close crossings) is found by
  locating the extremum of ``g`` inside the sample interval.
* Status codes: 0 running/finished, 1 diverged, 2 max_switches, 3 record buffer full.
"""
from __future__ import annotations

import numpy as np
from numba import njit

RUNNING = 0
DIVERGED = 1
MAX_SWITCHES = 2
BUFFER_FULL = 3

#: Relative root tolerance of the switching time (in units of max(tau, step)).
ROOT_RTOL = 4.0 * np.finfo(float).eps
#: Re-anchor the sampled coefficients on the exact closed form every so many steps,
#: so that rounding of the repeated multiplication by exp(mu*step) cannot accumulate.
REANCHOR_EVERY = 128


@njit(cache=True, nogil=True)
def _g(z, gc, geq, k):
    """k-th time derivative of the switching function for coefficients z."""
    acc = 0.0
    for j in range(z.shape[0]):
        acc += (gc[k, j] * z[j]).real
    if k == 0:
        acc += geq
    return acc


@njit(cache=True, nogil=True)
def _state(z, V, Xeq, out):
    for i in range(out.shape[0]):
        acc = 0.0
        for j in range(z.shape[0]):
            acc += (V[i, j] * z[j]).real
        out[i] = Xeq[i] + acc


@njit(cache=True, nogil=True)
def _F(za, mu, gc, geq, s, delta, mode, zt):
    """Target function of the root search at offset delta from the sample za.

    mode 0: s*g; mode 1: s*g/delta; mode 2: s*g/delta**2 (deflated: the segment starts
    on the surface, where g = 0); mode 3: s*g' (extremum search).  Returns (F, F')."""
    for j in range(za.shape[0]):
        zt[j] = za[j] * np.exp(mu[j] * delta)
    if mode == 3:
        return s * _g(zt, gc, geq, 1), s * _g(zt, gc, geq, 2)
    g0 = s * _g(zt, gc, geq, 0)
    g1 = s * _g(zt, gc, geq, 1)
    if mode == 0:
        return g0, g1
    if mode == 1:
        return g0 / delta, (g1 - g0 / delta) / delta
    d2 = delta * delta
    return g0 / d2, (g1 - 2.0 * g0 / delta) / d2


@njit(cache=True, nogil=True)
def _hermite_root(h, Fa, Fb, dFa, dFb):
    """Root in (0, h) of the cubic Hermite interpolant of F (values and slopes at 0, h):
    a start for Newton's method accurate to O(h^4), found without exponentials."""
    # p(x) = Fa + dFa x + c2 x^2 + c3 x^3
    c2 = (3.0 * (Fb - Fa) / h - 2.0 * dFa - dFb) / h
    c3 = (dFa + dFb - 2.0 * (Fb - Fa) / h) / (h * h)
    lo = 0.0
    hi = h
    x = h * Fa / (Fa - Fb)
    for _ in range(8):
        p = Fa + x * (dFa + x * (c2 + x * c3))
        if p > 0.0:
            lo = x
        else:
            hi = x
        dp = dFa + x * (2.0 * c2 + 3.0 * x * c3)
        xn = x - p / dp if dp != 0.0 else 0.5 * (lo + hi)
        if not (lo < xn < hi):
            xn = 0.5 * (lo + hi)
        if abs(xn - x) <= 1e-10 * h:
            return xn
        x = xn
    return x


@njit(cache=True, nogil=True)
def _newton(za, mu, gc, geq, s, lo, hi, Flo, Fhi, mode, tol, zt, x):
    """Root of F in [lo, hi] with F(lo) > 0 >= F(hi) from the start x (NaN: secant):
    Newton kept inside the bracket, bisection when a step leaves it."""
    if Fhi == 0.0:
        return hi
    if not (lo < x < hi):
        x = lo + (hi - lo) * Flo / (Flo - Fhi)
    if not (lo < x < hi):
        x = 0.5 * (lo + hi)
    # Newton converges quadratically, with an error constant of order 1/width (the
    # switching function varies on the sample-step scale): once a Newton step is below
    # `final`, the step after it would be below tol, so it is not computed.
    final = 0.03 * np.sqrt(tol * (hi - lo))
    for _ in range(200):
        F, dF = _F(za, mu, gc, geq, s, x, mode, zt)
        if F == 0.0:
            return x
        if F > 0.0:
            lo = x
        else:
            hi = x
        newton = dF != 0.0
        xn = x - F / dF if newton else 0.5 * (lo + hi)
        if not (lo < xn < hi):
            xn = 0.5 * (lo + hi)
            newton = False
        step = abs(xn - x)
        if step <= tol or hi - lo <= tol or (newton and step <= final):
            return xn
        x = xn
    return x


@njit(cache=True, nogil=True)
def choose_region(X, A, b, gvec, gconst):
    """Region to start in and whether X lies on the surface.

    Off the surface the sign of g decides.  On it (g == 0) the first nonzero one of the
    summed derivatives g'_1 + g'_0, g''_1 + g''_0 (each under its region's flow) decides,
    region 1 on a tie.  For the sign forcing g'_1 - g'_0 = 2 eps/m_n > 0, so the summed
    rule picks the side both flows agree on when they agree and otherwise -- inside
    the repelling sliding band |forcing-free tip acceleration| < eps/m_n -- the side of
    the forcing-free acceleration (the state leaves the surface at once, never slides).
    """
    m = X.shape[0]
    g = gconst
    for i in range(m):
        g += gvec[i] * X[i]
    if g > 0.0:
        return 1, False
    if g < 0.0:
        return 0, False
    d1 = 0.0
    d2 = 0.0
    for r in range(2):
        Xd = A[r] @ X + b[r]
        Xdd = A[r] @ Xd
        for i in range(m):
            d1 += gvec[i] * Xd[i]
            d2 += gvec[i] * Xdd[i]
    if d1 > 0.0:
        return 1, True
    if d1 < 0.0:
        return 0, True
    if d2 < 0.0:
        return 0, True
    return 1, True


@njit(cache=True, nogil=True)
def advance(X, t0, t_end, r, on_surface, arrays, bound, max_switches, n_switches, count_from,
            rec_t, rec_X, rec_r):
    """Advance one trajectory from (X, t0) in region r to t_end.

    ``arrays`` is the :class:`saf_core.simulation.switched.KernelArrays` of the system.
    X is overwritten with the final state.  Switch times/states/new regions go to
    rec_* while there is room (len(rec_t) == 0: record nothing).  Returns
    (status, t_reached, r, on_surface, n_switches, n_rec, n_window, t_first, t_last),
    the last three counting the switches at times >= count_from."""
    mu, V, Vinv, Xeq, gc, geq, TA, TB, shift, same, step, P, vnorm = arrays
    m = X.shape[0]
    mh = mu.shape[1]     # propagated coefficients (half of m when conjugate-paired)
    w = np.empty(mh, dtype=np.complex128)
    za = np.empty(mh, dtype=np.complex128)
    zb = np.empty(mh, dtype=np.complex128)
    zt = np.empty(mh, dtype=np.complex128)
    xb = np.empty(m)
    diff = np.empty(m)
    limit2 = bound * bound / (mh * vnorm * vnorm)
    for i in range(m):
        diff[i] = X[i] - Xeq[r, i]
    for i in range(mh):
        acc = 0.0 + 0.0j
        for j in range(m):
            acc += Vinv[r, i, j] * diff[j]
        w[i] = acc
    ts = t0
    n_rec = 0
    n_window = 0
    t_first = np.nan
    t_last = np.nan
    cap = rec_t.shape[0]
    while True:
        s = 1.0 if r == 1 else -1.0
        mu_r = mu[r]
        gc_r = gc[r]
        geq_r = geq[r]
        for j in range(mh):
            za[j] = w[j]
        a = 0.0
        ga = s * _g(za, gc_r, geq_r, 0)
        ga1 = s * _g(za, gc_r, geq_r, 1)
        found = False
        lo = 0.0
        hi = 0.0
        Flo = 0.0
        Fhi = 0.0
        start = np.nan
        mode = 0
        deflate = 0
        if on_surface:
            # g(0) = 0 up to rounding: search s*g/t**p, p = order of the first
            # non-vanishing derivative, so that the root at t = 0 is divided out.
            deflate = 1 if ga1 != 0.0 else 2
        elif ga < 0.0:
            found = True     # already past the surface by rounding: switch now
        duration = t_end - ts
        k = 0
        decaying = True
        for j in range(mh):
            if mu_r[j].real > 0.0:
                decaying = False
        if decaying and not found and _never_switches(za, gc_r, geq_r, s):
            a = duration                       # exact: jump to the end of the span
            for j in range(mh):
                za[j] = w[j] * np.exp(mu_r[j] * a)
        while not found:
            remaining = duration - a
            if remaining <= 0.0:
                break
            if k == REANCHOR_EVERY - 1 and decaying and _never_switches(za, gc_r, geq_r, s):
                a = duration
                for j in range(mh):
                    za[j] = w[j] * np.exp(mu_r[j] * a)
                break
            k += 1
            if remaining > step:
                h = step
                if k == REANCHOR_EVERY:
                    k = 0
                    for j in range(mh):
                        zb[j] = w[j] * np.exp(mu_r[j] * (a + h))
                else:
                    for j in range(mh):
                        zb[j] = za[j] * P[r, j]
            else:
                h = remaining
                for j in range(mh):
                    zb[j] = za[j] * np.exp(mu_r[j] * h)
            size2 = 0.0
            for j in range(mh):
                size2 += zb[j].real * zb[j].real + zb[j].imag * zb[j].imag
            # vnorm*sum|z| <= vnorm*sqrt(mh * sum|z|^2): no square roots in the hot loop
            if not (size2 <= limit2):
                for j in range(mh):
                    za[j] = zb[j]
                _state(za, V[r], Xeq[r], X)
                return DIVERGED, ts + a + h, r, False, n_switches, n_rec, n_window, t_first, t_last
            gb = s * _g(zb, gc_r, geq_r, 0)
            gb1 = s * _g(zb, gc_r, geq_r, 1)
            if gb < 0.0:
                found = True
                lo = 0.0
                hi = h
                if deflate > 0 and a == 0.0:
                    mode = deflate
                    Flo = ga1 if deflate == 1 else 0.5 * s * _g(za, gc_r, geq_r, 2)
                    Fhi = gb / h if deflate == 1 else gb / (h * h)
                else:
                    Flo = ga
                    Fhi = gb
                    start = _hermite_root(h, ga, gb, ga1, gb1)
            elif gb == 0.0 and gb1 < 0.0:
                found = True
                lo = h
                hi = h
            elif (ga1 < 0.0 and gb1 > 0.0 and not (deflate > 0 and a == 0.0)
                  and ga < h * (abs(ga1) + abs(gb1))):
                # s*g dips between the samples: does its minimum go below zero?
                tm = _extremum(za, mu_r, gc_r, geq_r, s, h, ga1, gb1, zt)
                gm, _unused = _F(za, mu_r, gc_r, geq_r, s, tm, 0, zt)
                if gm < 0.0:
                    found = True
                    lo = 0.0
                    hi = tm
                    Flo = ga
                    Fhi = gm
            if not found:
                for j in range(mh):
                    za[j] = zb[j]
                a += h
                ga = gb
                ga1 = gb1
        if not found:
            _state(za, V[r], Xeq[r], X)
            return RUNNING, t_end, r, False, n_switches, n_rec, n_window, t_first, t_last
        if hi > lo:
            if mode == 0:
                delta = _newton(za, mu_r, gc_r, geq_r, s, lo, hi, Flo, Fhi, 0,
                                ROOT_RTOL * max(a + hi, step), zt, start)
            else:
                delta = _newton(za, mu_r, gc_r, geq_r, s, lo, hi, Flo, Fhi, mode,
                                ROOT_RTOL * max(hi, step), zt, np.nan)
        else:
            delta = lo
        for j in range(mh):
            zt[j] = za[j] * np.exp(mu_r[j] * delta)
        t_sw = ts + a + delta
        n_switches += 1
        if t_sw >= count_from:
            if n_window == 0:
                t_first = t_sw
            t_last = t_sw
            n_window += 1
        # into the other region
        if same:
            for j in range(mh):
                w[j] = zt[j] + shift[r, j]
        else:
            for i in range(mh):
                acc = shift[r, i]
                for j in range(mh):
                    acc += TA[r, i, j] * zt[j] + TB[r, i, j] * np.conj(zt[j])
                w[i] = acc
        r = 1 - r
        ts = t_sw
        on_surface = True
        if n_rec < cap:
            _state(w, V[r], Xeq[r], xb)
            rec_t[n_rec] = t_sw
            for i in range(m):
                rec_X[n_rec, i] = xb[i]
            rec_r[n_rec] = r
            n_rec += 1
        if n_switches >= max_switches or (cap > 0 and n_rec == cap):
            _state(w, V[r], Xeq[r], X)
            status = MAX_SWITCHES if n_switches >= max_switches else BUFFER_FULL
            return status, ts, r, True, n_switches, n_rec, n_window, t_first, t_last


@njit(cache=True, nogil=True)
def _never_switches(z, gc, geq, s):
    """In a region where no coefficient grows, |g - geq| can never exceed its present
    bound sum|gc z|: if that is below s*geq, the switching function keeps its sign."""
    acc = 0.0
    for j in range(z.shape[0]):
        acc += abs(gc[0, j] * z[j])
    return acc < 0.5 * s * geq


@njit(cache=True, nogil=True)
def _extremum(za, mu, gc, geq, s, h, F1a, F1b, zt):
    """Zero of s*g' in (0, h), where s*g' goes from F1a < 0 to F1b > 0 (minimum of s*g)."""
    lo = 0.0
    hi = h
    x = lo + (hi - lo) * (-F1a) / (F1b - F1a)
    for _ in range(100):
        F, dF = _F(za, mu, gc, geq, s, x, 3, zt)
        if F < 0.0:
            lo = x
        else:
            hi = x
        xn = x - F / dF if dF != 0.0 else 0.5 * (lo + hi)
        if not (lo < xn < hi):
            xn = 0.5 * (lo + hi)
        if abs(xn - x) <= 1e-13 * h:
            return xn
        x = xn
    return x


@njit(cache=True, nogil=True)
def advance_batch(X, t, r, surf, status, nsw, nwin, tfirst, tlast, t_end, count_from,
                  arrays, bound, max_switches, idx):
    """advance() for the trajectories idx of a batch, in place; the window counters
    accumulate over calls."""
    m = X.shape[1]
    rec_t = np.empty(0)
    rec_X = np.empty((0, m))
    rec_r = np.empty(0, dtype=np.int64)
    x = np.empty(m)
    for q in range(idx.shape[0]):
        i = idx[q]
        if status[i] != RUNNING:
            continue
        for c in range(m):
            x[c] = X[i, c]
        st, tr, rr, on, ns, _nrec, nw, tf, tl = advance(
            x, t[i], t_end, r[i], surf[i], arrays, bound[i], max_switches, nsw[i], count_from,
            rec_t, rec_X, rec_r)
        for c in range(m):
            X[i, c] = x[c]
        t[i] = tr
        r[i] = rr
        surf[i] = on
        status[i] = st
        nsw[i] = ns
        if nw > 0:
            if nwin[i] == 0:
                tfirst[i] = tf
            tlast[i] = tl
            nwin[i] += nw
