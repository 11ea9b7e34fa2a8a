"""Decisions: BFS distances, Q-learning (dense tables and the on-demand route
table), congestion-aware re-learning, the reservation tables, the schedulers
(one-shot and lifelong, with PIBT and LaCAM) and the plan validator."""

from fleet.planners.bfs import distance_table, optimal_fraction
from fleet.planners.congestion import CongestionLearner
from fleet.planners.flat_reservations import FlatReservations
from fleet.planners.intervals import IntervalTable
from fleet.planners.qlearning import Hyperparameters, QTable, QTableError, RouteError, auto_precision, train
from fleet.planners.routes import RouteMemoryError, RouteTable, load_table
from fleet.planners.scheduler import (
    LifelongScheduler,
    OperationScheduler,
    Plan,
    Scheduler,
    SchedulerError,
    UnsolvableError,
)
from fleet.planners.validate import PlanError, validate_paths

__all__ = [
    "CongestionLearner",
    "FlatReservations",
    "Hyperparameters",
    "IntervalTable",
    "LifelongScheduler",
    "OperationScheduler",
    "Plan",
    "PlanError",
    "QTable",
    "QTableError",
    "RouteError",
    "RouteMemoryError",
    "RouteTable",
    "Scheduler",
    "SchedulerError",
    "UnsolvableError",
    "auto_precision",
    "distance_table",
    "optimal_fraction",
    "load_table",
    "train",
    "validate_paths",
]
