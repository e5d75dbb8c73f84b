"""``ember report``: error against run time for every integrator, and stability.

Writes into the output folder:

- ``runs.csv``: one row per (problem, integrator, precision, dt) with the
  columns ``problem,integrator,precision,dt,steps,copies,force_evaluations,
  error,seconds,seconds_per_copy_step,in_fit`` (:mod:`engine.report.sweep`);
- ``summary.md``: the launch floor and the time per copy-step, measured
  orders of convergence over the asymptotic range (the points used and why
  an order misses the theory), long-run energy drift, the stability table on
  stiff and extreme cases, and the largest stable step by bisection against
  the theory;
- ``PROBLEM.png``: one work-precision plot per problem, float64 and float32
  together: error against the time one copy takes, and against force
  evaluations (log-log);
- ``gravitation.csv`` and ``gravitation.png``: the Barnes-Hut tree's force
  error against its time per substep for each opening angle and size, beside
  the direct sum (:mod:`engine.report.gravitation`), also a section of the
  summary.
"""

from engine.report.write import write_report

__all__ = ["write_report"]
