"""Reference critical points from the pre-issue-11 implementation (nested quadrature,
finite-difference Jacobian).  Regenerate with that checkout first on sys.path:
``cd <checkout of e1081fe> && python <this file> tests/critical_points_reference.json``.

A script, not a test module: it lives in tools/ so that pytest never imports it.
"""
import json, sys, time, subprocess
import numpy as np
import saf_core as saf


def main(out_path):
    print(saf.__file__, file=sys.stderr)
    BETA = 0.02
    cases = []
    def add(name, chain, forcing, fdesc, **kw):
        t0 = time.perf_counter()
        pts = saf.find_critical_points(saf.SlowFlow(chain, forcing), **kw)
        dt = time.perf_counter() - t0
        cases.append(dict(name=name, masses=list(map(float, chain.masses)), stiffnesses=list(map(float, chain.stiffnesses)),
                          beta=float(chain.beta), forcing=fdesc, kwargs=kw, seconds=dt,
                          points=[dict(modes=list(p.modes), kind=p.kind, amplitudes=list(map(float, p.amplitudes)),
                                       eigenvalues_real=list(map(float, np.real(p.eigenvalues)))) for p in pts]))
        print(name, len(pts), f"{dt:.1f}s", file=sys.stderr, flush=True)
    sign = saf.SignForcing(eps=0.02)
    add("2dof_sign", saf.Chain([1, 0.05], [1, 0.79], beta=BETA), sign, {"kind": "sign", "eps": 0.02})
    add("3dof_sign_SSS", saf.design_for_q([1.14, 1.19], beta=BETA), sign, {"kind": "sign", "eps": 0.02})
    add("3dof_sign_SUS", saf.design_for_q([0.8, 1.61], beta=BETA), sign, {"kind": "sign", "eps": 0.02})
    for n, seed in [(4, 1), (5, 2)]:
        rng = np.random.default_rng(seed)
        ch = saf.Chain(rng.uniform(0.3, 2, n), rng.uniform(0.3, 2, n), beta=0.01)
        add(f"{n}dof_sign_random{seed}", ch, sign, {"kind": "sign", "eps": 0.02})
    heav = saf.HeavisideForcing(eps=0.03, x0=0.01)
    ch = saf.design_for_q_tilde([1.5, 0.5, 1.6], eps=0.03, beta=BETA)
    add("3dof_heaviside", ch, heav, {"kind": "heaviside", "eps": 0.03, "x0": 0.01})
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    json.dump(dict(source_commit=commit, note="find_critical_points outputs of the nested-quadrature / finite-difference implementation",
                   cases=cases), open(out_path, "w"), indent=1)


if __name__ == "__main__":
    main(sys.argv[1])
