"""Route improvement shared by the solvers (local search operators)."""

from .two_opt import nearest_neighbour_tour, two_opt

__all__ = ["nearest_neighbour_tour", "two_opt"]
