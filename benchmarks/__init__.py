"""Benchmark suite of gammaswarm (issue 5): ``python -m benchmarks [--quick]``.

- ``baselines.py``: the DMMD model written per tick, in NumPy and in pure Python.
- ``suite.py``: the measurements (batch, paper grid, scaling, compilation, baselines).
- ``report.py``: ``RESULTS.md``, ``results.json`` and the log-log ``scaling.png``.
"""
