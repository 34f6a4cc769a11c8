"""Exact simulator, basin study and sweep scaling, each against a baseline timed here.

Rows (``python -m benchmarks bench_simulate``):

* one trajectory (2-DOF, 3-DOF, sign forcing, 1000 time units): exact simulator vs
  scipy ``solve_ivp`` (DOP853, rtol 1e-12, atol 1e-14) restarted at every switch with
  the event direction set (median of 5 and 3 runs).  Both final states are compared
  with a 40-digit solution of the same piecewise-linear system
  (:mod:`benchmarks.exact_reference`: mpmath eigen-decomposition of the first-order
  matrix, switch times root-solved at 40 digits), and so is the tightest DOP853 run
  (rtol 2.3e-14, atol 1e-16) that served as the reference before: it is itself about
  1e-11 off.  Goal: ratio >= 1000 at equal or better accuracy.
* the compiled kernel vs the same code run as plain Python (``NUMBA_DISABLE_JIT=1``):
  the measurement that justifies the numba dependency.
* a 1000-IC basin study of a 3-DOF chain run for the full 40 slowest decay times
  (no early stop), on this machine's cores; baseline: the event-restart solve_ivp
  cost per unit of simulated time, measured on two short runs and extrapolated.
  Goal: the whole study in under 5 s.
* chapter 7's early stop: a 4-DOF chain of that chapter (UUSS, runs linger on its
  slowly unstable mode-1 cycle), 100 ICs, early stop only on the modes whose exact cycle
  is stable (``BasinSettings.settle_modes``) against every run to the time limit (the
  baseline), CPU time, median of 3 runs; the note counts the labels that differ from
  the full-length ones under this rule and under the plain early stop.
* sweep scaling: the same 4-point basin sweep (300 ICs per point, 40 decay times)
  with 1 and 2 worker processes, ``ROUNDS`` rounds; the row gives the median ratio and
  its range.  Goal: >= 1.7x.  A control row measures the same 2-vs-1 ratio for a plain
  CPU loop in the same rounds: the machine is shared, and the sweep cannot scale
  beyond what the control shows.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from scipy import integrate

import saf_core as saf
from saf_core.studies.map_reasons import stable_modes
from benchmarks.exact_reference import DIGITS, exact_sign_run
from benchmarks.results import row
from saf_core import BasinStudy, ChainFromQ, sweep
from saf_core.simulation.basins import slowest_decay_time


def _event_restart(ch, forcing, X0, t_span, rtol, atol):
    """solve_ivp restarted at every switch of the sign forcing (direction set)."""
    n = ch.n
    minv = 1 / ch.masses

    def rhs(s):
        def f(t, X):
            a = -(ch.K @ X[:n] + ch.C @ X[n:])
            a[-1] += s * forcing.eps
            return np.concatenate([X[n:], minv * a])
        return f

    t, t1 = t_span
    X = np.array(X0, float)
    s = 1.0 if X[-1] > 0 else -1.0
    n_sw = 0
    while True:
        def event(t, X):
            return X[2 * n - 1]
        event.terminal = True
        event.direction = -s
        sol = integrate.solve_ivp(rhs(s), (t, t1), X, method="DOP853", rtol=rtol, atol=atol,
                                  events=event)
        if sol.status != 1:
            return sol.y[:, -1], n_sw
        t, X, s = sol.t_events[0][0], sol.y_events[0][0], -s
        n_sw += 1


#: Rounds of the sweep-scaling and control measurements.
ROUNDS = 3


def _median_of(fn, repeat):
    """(median seconds, (fastest, slowest), last result) of ``repeat`` calls."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), (min(times), max(times)), out


def _trajectory_rows():
    rows = []
    cases = {
        "2-DOF": (saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02),
                  [0.1, 0.05, 0.0, 0.2]),
        "3-DOF": (saf.design_for_q((1.14, 1.19), beta=0.02), [0.1, 0.05, 0.0, 0.0, 0.2, 0.1]),
    }
    forcing = saf.SignForcing(0.02)
    T = 1000.0
    for label, (ch, X0) in cases.items():
        n = ch.n
        saf.simulate(ch, forcing, X0[:n], X0[n:], (0.0, 1.0))      # compile / warm up
        t_exact, spread, res = _median_of(
            lambda: saf.simulate(ch, forcing, X0[:n], X0[n:], (0.0, T)), 5)
        t_base, spread_base, (X_base, n_base) = _median_of(
            lambda: _event_restart(ch, forcing, X0, (0.0, T), 1e-12, 1e-14), 3)
        X_ref, n_ref = exact_sign_run(ch, forcing.eps, X0, T)
        X_tight, _ = _event_restart(ch, forcing, X0, (0.0, T), 2.3e-14, 1e-16)
        X_exact = np.concatenate([res.x_final, res.v_final])
        scale = np.max(np.abs(X_ref))
        err_exact, err_base, err_tight = (float(np.max(np.abs(X - X_ref)) / scale)
                                          for X in (X_exact, X_base, X_tight))
        ratio = t_base / t_exact
        rows.append(dict(
            row(f"trajectory {label} exact vs solve_ivp", t_exact, baseline=t_base, runs=5,
                spread=spread,
                note=(f"{ratio:7.0f}x  exact {t_exact * 1e3:.2f} ms "
                      f"({spread[0] * 1e3:.2f}-{spread[1] * 1e3:.2f}) vs solve_ivp "
                      f"{t_base:.2f} s ({spread_base[0]:.2f}-{spread_base[1]:.2f}), "
                      f"{res.n_switches} switches ({n_ref} in the {DIGITS}-digit reference); "
                      f"end-state error vs that reference: exact {err_exact:.1e}, solve_ivp "
                      f"{err_base:.1e}, tightest DOP853 {err_tight:.1e} (goal >= 1000x)")),
            baseline_spread=spread_base, error=err_exact, baseline_error=err_base,
            tight_dop853_error=err_tight, switches=res.n_switches, reference_switches=n_ref))
    return rows


_PY_SNIPPET = """
import time, saf_core as saf
ch = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)
t0 = time.perf_counter()
res = saf.simulate(ch, saf.SignForcing(0.02), [0.1, 0.05], [0.0, 0.2], (0.0, 1000.0))
print(time.perf_counter() - t0, res.n_switches)
"""


def _jit_row():
    ch = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)
    F = saf.SignForcing(0.02)
    saf.simulate(ch, F, [0.1, 0.05], [0.0, 0.2], (0.0, 1.0))
    t_jit, spread, _ = _median_of(
        lambda: saf.simulate(ch, F, [0.1, 0.05], [0.0, 0.2], (0.0, 1000.0)), 5)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", _PY_SNIPPET], capture_output=True, text=True,
                         env=env, timeout=600, check=True).stdout.split()
    t_py = float(out[0])
    ratio = t_py / t_jit
    return row("kernel numba vs plain Python", t_jit, baseline=t_py, runs=5, spread=spread,
               note=f"{ratio:7.0f}x  compiled {t_jit * 1e3:.2f} ms vs NUMBA_DISABLE_JIT "
                    f"{t_py:.2f} s (one run; {out[1]} switches, 2-DOF, 1000 time units)")


def _basin_row():
    ch = saf.design_for_q((1.14, 1.19), beta=0.02)
    F = saf.SignForcing(0.02)
    saf.basin_fractions(ch, F, settings=saf.BasinSettings(n_ics=4, t_max=1.0),
                        progress=False)     # warm up
    t0 = time.perf_counter()
    settings = saf.BasinSettings(n_ics=1000, seed=0, settle=False, t_max=40.0)
    bf = saf.basin_fractions(ch, F, settings=settings, progress=False)
    t_study = time.perf_counter() - t0
    tau = slowest_decay_time(ch)
    # baseline: event-restart solve_ivp on two of the same initial conditions, 2 decay
    # times each, scaled to 1000 ICs x 40 decay times
    ics = bf.initial
    t0 = time.perf_counter()
    for i in (0, 999):
        _event_restart(ch, F, np.concatenate([ics.x[i], ics.v[i]]), (0.0, 2 * tau),
                       1e-12, 1e-14)
    t_base = (time.perf_counter() - t0) / 2 * 1000 * 20
    fr = ", ".join(f"{k}: {bf.fractions[k]:.3f}" for k in sorted(bf.fractions))
    return row(
        "basin study 1000 ICs 3-DOF, 40 decay times", t_study, baseline=t_base,
        note=(f"{t_study:.2f} s = {1000 / t_study:.0f} ICs/s on {os.cpu_count()} cores, "
              f"{bf.n_switches.sum() / 1e6:.1f}M switches, fractions {{{fr}}}; "
              f"solve_ivp extrapolated {t_base / 3600:.1f} h ({t_base / t_study:.0f}x); "
              "goal < 5 s"))


def _early_stop_row():
    # the chain of tests/test_basins.py's early-stop test (chapter 7's fourth 4-DOF chain)
    chain = saf.Chain([1.0, 3.8390768812910134, 1.3735572741900808, 0.030344938790450894],
                      [1.0, 1.5968268787034579, 2.315399785135123, 0.0901722390996996],
                      beta=0.02)
    F = saf.SignForcing(0.02)
    exact = saf.exact_stability_code(chain, F)
    stable = stable_modes(exact)
    ways = {"full": {"settle": False}, "plain": {}, "gated": {"settle_modes": stable}}
    cpu, labels = {w: [] for w in ways}, {}
    for _ in range(3):
        for way, options in ways.items():
            t0 = time.process_time()
            settings = saf.BasinSettings(n_ics=100, seed=4, **options)
            labels[way] = saf.basin_fractions(chain, F, settings, progress=False,
                                              n_workers=1).labels
            cpu[way].append(time.process_time() - t0)
    gated, full = float(np.median(cpu["gated"])), float(np.median(cpu["full"]))
    differ = {w: int(np.sum(labels[w] != labels["full"])) for w in ("plain", "gated")}
    return row("basin study, early stop on exact-stable modes", gated, baseline=full, runs=3,
               spread=[min(cpu["gated"]), max(cpu["gated"])],
               note=(f"CPU; 4-DOF chain {exact} (exact), 100 ICs; baseline every run to 40 "
                     f"decay times; labels differing from full length: {differ['gated']} "
                     f"(plain early stop: {differ['plain']}, {np.median(cpu['plain']):.2f} s)"))


def _burn(n):
    acc = 0
    for i in range(n):
        acc += i * i
    return acc


def _pool_ratio(job, items):
    """(seconds with 1 worker, seconds with 2 workers) for ``job`` over ``items``."""
    times = {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        with ProcessPoolExecutor(max_workers=workers) as pool:
            job(pool, items)
        times[workers] = time.perf_counter() - t0
    return times[1], times[2]


def _burn_all(pool, items):
    list(pool.map(_burn, items))


def _sweep_all(pool, points):
    sweep(points, ChainFromQ(beta=0.02, eps=0.02),
          BasinStudy(n_ics=300, options={"settle": False, "t_max": 40.0}),
          executor=pool, store=None, progress=False)


def _scaling_row(name, rounds, goal):
    one, two = (np.array(v) for v in zip(*rounds))
    ratios = one / two
    k = int(np.argsort(ratios)[len(ratios) // 2])
    return row(name, float(two[k]), baseline=float(one[k]), ratio=float(np.median(ratios)),
               runs=len(ratios), spread=(float(ratios.min()), float(ratios.max())),
               note=(f"{np.median(ratios):5.2f}x median of {len(ratios)} rounds "
                     f"({ratios.min():.2f}-{ratios.max():.2f}); 1 worker "
                     f"{np.median(one):.2f} s, 2 workers {np.median(two):.2f} s{goal}"))


def _scaling_rows():
    """Sweep and control, alternated in each round so that both see the same load.
    The spread is that of the ratio (baseline/value) over the rounds."""
    # points of similar cost, so that two workers can share them evenly
    points = [(1.14, 1.19), (1.0, 1.2), (1.2, 1.0), (1.1, 1.1)]
    sweeps, controls = [], []
    for _ in range(ROUNDS):
        sweeps.append(_pool_ratio(_sweep_all, points))
        controls.append(_pool_ratio(_burn_all, [4_000_000] * 4))
    return [_scaling_row("sweep 4 points, 2 workers vs 1", sweeps, " (goal >= 1.7x)"),
            _scaling_row("control: CPU loop, 2 processes vs 1", controls,
                         " (the machine's free parallelism during these rounds)")]


def run():
    rows = _trajectory_rows()
    rows.append(_jit_row())
    rows.append(_basin_row())
    rows.append(_early_stop_row())
    rows += _scaling_rows()
    return rows


if __name__ == "__main__":
    for r in run():
        print(f"{r['name']:<48} {r['note']}")
