"""Benchmarks of the package's solvers, importable so that scripts and the CLI share them.

- :mod:`planner.bench.qp`: the per-step RB/NRB QP, every backend against the closed form
  (:func:`~planner.bench.qp.run_qp_benchmark`).
- :mod:`planner.bench.stats`: qpbenchmark's summary statistics (shifted geometric means).
- :mod:`planner.bench.report`: machine, version and date stamps, result files.
"""

from __future__ import annotations

__all__: list[str] = []
