"""Design sweeps: many candidates of one design, each built for real, on Dask.

    >>> from scissorfab.sweep import design_data, parse_vary, grid_candidates, run_sweep
    >>> data = design_data("designs/line-chair.toml")                       # doctest: +SKIP
    >>> cands = grid_candidates(data, [parse_vary("fabrication.arm_width=20,30")])  # +SKIP
    >>> run = run_sweep(cands, workers=2)                                   # doctest: +SKIP

The candidates run :func:`~scissorfab.sweep.evaluate.evaluate_candidate`, which calls
:func:`scissorfab.pipeline.build`, on an embedded ``dask.distributed`` local cluster or on
the cluster of a given scheduler; :func:`~scissorfab.sweep.report.write_sweep` writes what
a person reads.
"""

from .evaluate import RECORD_FIELDS, evaluate_candidate
from .grid import (MAX_CANDIDATES, Candidate, Vary, design_data, grid_candidates,
                   parse_vary, random_candidates)
from .report import pareto_front, write_sweep
from .run import SweepError, SweepRun, run_sweep

__all__ = ["RECORD_FIELDS", "evaluate_candidate", "MAX_CANDIDATES", "Candidate", "Vary",
           "design_data", "grid_candidates", "parse_vary", "random_candidates",
           "pareto_front", "write_sweep", "SweepError", "SweepRun", "run_sweep"]
