"""Decisions: BFS distances, Q-learning (dense tables and the on-demand route
table), congestion-aware re-learning, the reservation table, the scheduler
(one-shot and lifelong) and the plan validator."""

from planners.bfs import distance_table, optimal_fraction
from planners.congestion import CongestionLearner
from planners.qlearning import Hyperparameters, QTable, QTableError, RouteError, auto_precision, train
from planners.reservations import ReservationTable
from planners.routes import RouteMemoryError, RouteTable, load_table
from planners.scheduler import LifelongScheduler, Plan, Scheduler, SchedulerError, UnsolvableError
from planners.validate import PlanError, validate_paths

__all__ = [
    "CongestionLearner",
    "Hyperparameters",
    "LifelongScheduler",
    "Plan",
    "PlanError",
    "QTable",
    "QTableError",
    "ReservationTable",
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
