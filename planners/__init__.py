"""Decisions: BFS distances, Q-learning (and, later, reservations and the scheduler)."""

from planners.bfs import distance_table, optimal_fraction
from planners.qlearning import Hyperparameters, QTable, QTableError, RouteError, auto_precision, train

__all__ = [
    "Hyperparameters",
    "QTable",
    "QTableError",
    "RouteError",
    "auto_precision",
    "distance_table",
    "optimal_fraction",
    "train",
]
