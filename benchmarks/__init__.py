"""Benchmarks, run with ``make bench`` (``python -m benchmarks``); not part of ``make test``.

Each ``bench_*.py`` module defines ``run() -> list[dict]``; every dict has at least
``name``, ``value``, ``baseline``, ``ratio`` (baseline/value, timed in the same run)
and ``note``.  Speed goals are stated as ratios, never as absolute timings in tests.
"""
