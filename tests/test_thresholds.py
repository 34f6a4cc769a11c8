"""Thresholds decided one way on every path (issue 10, part 2).

Reference: the paper's strict inequalities evaluated in exact rational arithmetic
(:class:`fractions.Fraction` of the given floats), independent of saf_core.  Sign
forcing: mode k's cycle is stable iff ``q_kj < 2`` for every ``j != k`` (Table 1); the
planar saddle of a pair exists iff ``0.5 < q_ij < 2`` (Table 2).  Heaviside forcing
(``x0 > 0``): mode k has a (stable) cycle iff ``1 < q~_k < 2`` (Table 4); the origin is
stable iff every ``q~ < 1``.  On a threshold the strict inequality fails.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest

import saf_core as saf
from saf_core import ChainFromQ, ChainFromQTilde, CodeStudy, sweep

OFFSET = 1e-6
SIGN_2DOF = [t * f for t in (0.5, 1.0, 2.0) for f in (1 - OFFSET, 1.0, 1 + OFFSET)]
SIGN_3DOF = [(1.0, 0.5), (0.5, 0.5), (0.5, 1.0), (2.0, 1.0), (1.0, 2.0), (1.0, 0.5 + 1e-6),
             (0.3, 0.6), (1.2, 0.6)]
HEAVISIDE = [t * f for t in (1.0, 2.0) for f in (1 - OFFSET, 1.0, 1 + OFFSET)]


def sign_code_exact(q):
    full = [Fraction(1)] + [Fraction(v) for v in q]
    n = len(full)
    return "".join("S" if all(full[j] / full[k] < 2 for j in range(n) if j != k) else "U"
                   for k in range(n))


def heaviside_mode_exact(qt):
    return Fraction(1) < Fraction(qt) < Fraction(2)


def test_ulps_from_a_threshold_count_as_on_it():
    on = np.nextafter(0.5, 1.0)
    assert saf.stability_code_from_q([on]) == saf.stability_code_from_q([0.5]) == "SU"
    assert np.isnan(saf.mixed_mode_ratio(np.nextafter(2.0, 0.0)))
    assert saf.stability_code_from_q([0.5 * (1 + 1e-12)]) == "SS"      # beyond a few ulps


@pytest.mark.parametrize("q", SIGN_2DOF)
def test_sign_2dof_chain_and_q_paths_agree_with_the_strict_inequalities(q):
    expected = sign_code_exact([q])
    assert saf.stability_code_from_q([q]) == expected
    ch = saf.design_for_q([q], beta=0.02)
    assert ch.q[0] == q                                   # a designed chain reports its q
    forcing = saf.SignForcing(0.02)
    assert saf.stability_code(ch, forcing) == expected
    saddle = Fraction(1, 2) < Fraction(q) < 2
    assert len(saf.mixed_points(ch, forcing)) == int(saddle)


@pytest.mark.parametrize("q", SIGN_3DOF)
def test_sign_3dof_q_map_and_chain_paths_agree(q):
    expected = sign_code_exact(q)
    assert saf.stability_code_from_q(q) == expected
    assert saf.stability_map_q([q[0]], [q[1]]).code[0, 0] == expected
    ch = saf.design_for_q(list(q), beta=0.02, resonance_tol=0.0)
    assert saf.stability_code(ch, saf.SignForcing(0.02)) == expected


def test_sign_sweep_local_process_pool_and_dask_agree_with_the_strict_inequalities(tmp_path):
    points = [(q,) for q in SIGN_2DOF]
    expected = [sign_code_exact(p) for p in points]
    local = sweep(points, ChainFromQ(), CodeStudy(), n_workers=2, store=None, progress=False)
    assert local["code"].tolist() == expected
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        on_dask = sweep(points, ChainFromQ(), CodeStudy(), executor=client, store=None,
                        progress=False)
    assert on_dask["code"].tolist() == expected


@pytest.mark.parametrize("qt", HEAVISIDE)
def test_heaviside_paths_agree_with_the_strict_inequalities(qt):
    exists = heaviside_mode_exact(qt)
    expected = ("S" if exists else "U") + "U"
    assert saf.stability_code_from_q_tilde([qt, 0.5]) == expected
    assert np.isnan(saf.heaviside_delta_hat(qt, 0.03)) == (not exists)
    ch = saf.design_for_q_tilde([qt, None], eps=0.05, beta=0.02)
    forcing = saf.HeavisideForcing(0.05, 0.03)
    assert ch.q_tilde(0.05)[0] == qt
    assert saf.stability_code(ch, forcing)[0] == expected[0]
    cell = saf.stability_map_q_tilde([qt], [0.5]).code[0, 0]
    assert cell[1] == expected[0]
    origin_stable = all(Fraction(v) < 1 for v in ch.q_tilde(0.05))
    assert saf.trivial_point(ch, forcing).stable == origin_stable


def test_heaviside_sweep_agrees(tmp_path):
    points = [(qt,) for qt in HEAVISIDE]
    df = sweep(points, ChainFromQTilde(n=2, modes=(1,)), CodeStudy(), n_workers=2, store=None,
               progress=False)
    assert [c[0] for c in df["code"]] == ["S" if heaviside_mode_exact(p[0]) else "U"
                                          for p in points]


CHILD = r"""
import json, sys
from concurrent.futures import ThreadPoolExecutor
from saf_core.studies.sweeps import ChainFromQ, CodeStudy, sweep
pts = [(0.5, 0.5), (1.0, 0.5), (0.5, 1.0), (1.0, 2.0)]
with ThreadPoolExecutor(1) as pool:
    df = sweep(pts, ChainFromQ(design={"resonance_tol": 0.0}), CodeStudy(), executor=pool,
               store=None, progress=False)
print(json.dumps(df["code"].tolist()))
"""


def test_codes_do_not_depend_on_blas_threads():
    codes = []
    for threads in (None, "1"):
        env = dict(os.environ)
        if threads:
            env.update(OMP_NUM_THREADS=threads, OPENBLAS_NUM_THREADS=threads,
                       MKL_NUM_THREADS=threads)
        out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                             env=env, timeout=600, check=True)
        codes.append(json.loads(out.stdout.strip().splitlines()[-1]))
    expected = [sign_code_exact(p) for p in [(0.5, 0.5), (1.0, 0.5), (0.5, 1.0), (1.0, 2.0)]]
    assert codes[0] == codes[1] == expected
