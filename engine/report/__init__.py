"""``ember report``: error against run time for every integrator, and stability.

Writes into the output folder:

- ``runs.csv``: one row per (problem, integrator, dt) with the columns
  ``problem,integrator,dt,steps,force_evaluations,error,seconds``;
- ``summary.md``: measured orders of convergence, long-run energy drift,
  the stability table on stiff and extreme cases, and the largest stable
  step by bisection against the theory;
- ``PROBLEM.png``: one work-precision plot per problem (error against
  seconds, log-log);
- ``gravitation.csv`` and ``gravitation.png``: the Barnes-Hut tree's force
  error against its time per substep for each opening angle and size, beside
  the direct sum (:mod:`engine.report.gravitation`), also a section of the
  summary.
"""

from engine.report.write import write_report

__all__ = ["write_report"]
