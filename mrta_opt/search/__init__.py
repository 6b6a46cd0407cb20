"""Route improvement shared by the solvers (local search operators)."""

from .local_search import LocalSearch, local_search, neighbour_lists
from .two_opt import nearest_neighbour_tour, two_opt
from .uncross import uncross, uncross_result

__all__ = [
    "LocalSearch",
    "local_search",
    "nearest_neighbour_tour",
    "neighbour_lists",
    "two_opt",
    "uncross",
    "uncross_result",
]
