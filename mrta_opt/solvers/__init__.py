"""Solvers behind one interface, and their registry.

>>> from mrta_opt import solvers
>>> sorted(solvers.available())  # doctest: +SKIP
['cluster-2opt', 'greedy', ...]
"""

from .base import BaseSolver, Context, Progress, Solver, finalize
from .registry import (
    ENTRY_POINT_GROUP,
    available,
    get,
    make,
    option_names,
    register,
    run,
    unregister,
)

# Built-in solvers register themselves on import.
from . import cluster_2opt, cluster_ls, ga, greedy, milp, ortools_routing, pyvrp_solver, subset_dp  # noqa: E402, F401  isort: skip

__all__ = [
    "ENTRY_POINT_GROUP",
    "BaseSolver",
    "Context",
    "Progress",
    "Solver",
    "available",
    "finalize",
    "get",
    "make",
    "option_names",
    "register",
    "run",
    "unregister",
]
