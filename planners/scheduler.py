"""The reservation scheduler: conflict-free space-time plans from the shared Q-routes.

Two modes, each in its own module, both planning robots by space-time search
against the reservations of robots that planned before them (cooperative A*,
Silver 2005; prioritised planning), with the shared route table's cost-to-go
as the heuristic, exact because the table is certified optimal:

* **One-shot** (``fleet.planners.oneshot.Scheduler``): every robot to its own goal,
  then parked there; safe interval path planning (``fleet.planners.sipp``) against
  occupied intervals (``fleet.planners.intervals``), local repair, large-neighbourhood
  search, and LaCAM (``fleet.planners.lacam``) as the complete fallback.
* **Lifelong** (``fleet.planners.lifelong.LifelongScheduler``): goals keep coming;
  robots are planned ``window`` steps ahead (WHCA*, Silver 2005; RHCR, Li et
  al. 2021) by ``fleet.planners.astar`` against ``fleet.planners.flat_reservations``, when
  their plan broke, their goal changed or their plan is oldest, and PIBT
  (``fleet.planners.pibt``, Okumura et al. 2022) executes one step. Its anytime
  form (``fleet.planners.operations.OperationScheduler``, a step budget) executes
  the same plans by EPIBT over short operations and improves them by
  windowed LNS.

This module keeps the names importable from one place.
"""

from fleet.planners.errors import SchedulerError
from fleet.planners.lifelong import LifelongScheduler
from fleet.planners.oneshot import Plan, Scheduler, UnsolvableError
from fleet.planners.operations import OperationScheduler

__all__ = ["LifelongScheduler", "OperationScheduler", "Plan", "Scheduler", "SchedulerError", "UnsolvableError"]
