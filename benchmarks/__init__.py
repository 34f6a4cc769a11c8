"""Benchmarks, run with ``make bench`` (``python -m benchmarks``); not part of ``make test``.

Each ``bench_*.py`` module defines ``run() -> list[dict]``; every dict has at least
``name``, ``value``, ``unit``, ``baseline``, ``ratio`` (baseline/value, timed in the same run),
``runs``, ``spread`` (the range of the runs whose median is ``value``)
and ``note``; the rows are recorded in ``benchmarks/results/latest.json`` (:mod:`benchmarks.results`).
Speed goals are stated as ratios, never as absolute timings in tests.
"""
