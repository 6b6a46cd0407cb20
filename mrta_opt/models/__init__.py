"""Optimisation formulations of Eq. 1 as solver-neutral linear models (no solving loop).

A formulation builds a :class:`LinearModel` (variables, rows, objective) from an
:class:`~mrta_opt.instance.Instance` and knows how to read routes back from a solution vector,
how to write a heuristic's routes as a vector (a warm start), and which lazy constraints an
integral vector violates. Solvers (``mrta_opt.solvers.milp``) turn the model into a backend's
model and run the branch-and-cut or re-solve loop.

Which formulation handles what:

``three_index`` (:class:`ThreeIndex`)
    Eq. 1 as the paper writes it: ``x[i, j, k]`` for robot ``k`` on arc ``i -> j`` at robot
    ``k``'s own cost, per-robot budgets, MTZ order variables, arcs of sites a robot may not
    serve fixed to zero, and for the makespan objective a variable ``z`` above every route's
    cost. Any cost matrix (asymmetric too), any fleet, both objectives. ``n^2 m`` binaries:
    small instances only.
``two_index`` (:class:`TwoIndex`)
    Edge variables of a symmetric matrix, min-sum on robots alike in costs, sensors and
    budget, depot degree ``2m``; subtour, budget (``x(δ(S)) >= 4``) and infeasible-path cuts
    are lazy. Proves the paper's instances.
``union_tsp`` (:class:`~mrta_opt.models.union_tsp.UnionTSP`)
    Not Eq. 1, a part of a heuristic: the TSP on the union of a few tours' edges (tour
    merging), for :func:`mrta_opt.search.tsp.merge_tours`.

Eq. 1 leaves the toolkit two ways: :func:`export.write_model` writes the three-index model as
an ``.lp`` or ``.mps`` file, and :func:`cvxpy_form.cvxpy_problem` builds it as a
``cvxpy.Problem`` (cvxpy imported there only).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Row:
    """A linear constraint ``lo <= sum(coef * x[index]) <= hi``."""

    index: np.ndarray
    coef: np.ndarray
    lo: float = -np.inf
    hi: float = np.inf
    name: str = ""

    def activity(self, x: np.ndarray) -> float:
        return float(np.dot(self.coef, x[self.index]))

    def violation(self, x: np.ndarray) -> float:
        a = self.activity(x)
        return max(self.lo - a, a - self.hi, 0.0)


@dataclass
class LinearModel:
    """Variables with bounds, integrality and objective coefficients, and rows over them."""

    name: str = "model"
    lb: list[float] = field(default_factory=list)
    ub: list[float] = field(default_factory=list)
    integer: list[bool] = field(default_factory=list)
    obj: list[float] = field(default_factory=list)
    var_names: list[str] = field(default_factory=list)
    rows: list[Row] = field(default_factory=list)

    @property
    def n_vars(self) -> int:
        return len(self.lb)

    def add_vars(
        self, count: int, lb: float, ub: float, integer: bool, obj, prefix: str
    ) -> np.ndarray:
        """Add ``count`` variables; returns their indices."""
        start = self.n_vars
        obj = np.broadcast_to(np.asarray(obj, dtype=float), (count,))
        self.lb += [float(lb)] * count
        self.ub += [float(ub)] * count
        self.integer += [bool(integer)] * count
        self.obj += obj.tolist()
        self.var_names += [f"{prefix}{i}" for i in range(count)]
        return np.arange(start, start + count)

    def add_row(
        self, index: Sequence[int], coef, lo: float = -np.inf, hi: float = np.inf, name: str = ""
    ) -> Row:
        index = np.asarray(index, dtype=int)
        coef = np.broadcast_to(np.asarray(coef, dtype=float), index.shape).copy()
        row = Row(index, coef, float(lo), float(hi), name)
        self.rows.append(row)
        return row

    def objective(self, x: np.ndarray) -> float:
        return float(np.dot(self.obj, x))


class Formulation(Protocol):
    """What a solver needs from a formulation."""

    model: LinearModel
    #: ``"two_index"`` or ``"three_index"``.
    name: str
    #: True when integral points of ``model`` may still violate lazy constraints.
    has_lazy: bool

    def lazy_cuts(self, x: np.ndarray) -> list[Row]:
        """Violated lazy constraints of an integral ``x``; empty means ``x`` is a solution."""
        ...

    def fractional_cuts(self, x: np.ndarray) -> list[Row]:
        """Violated valid inequalities for a fractional ``x`` (may be incomplete)."""
        ...

    def routes(self, x: np.ndarray) -> list[list[int]]:
        """Routes (matrix indices, one per robot) of an integral ``x`` without violated cuts."""
        ...

    def encode(self, routes: Sequence[Sequence[int]]) -> np.ndarray | None:
        """The vector of a solution given as routes, or ``None`` if it cannot be expressed."""
        ...


from .export import write_model  # noqa: E402
from .three_index import ThreeIndex  # noqa: E402
from .two_index import TwoIndex  # noqa: E402

__all__ = ["Formulation", "LinearModel", "Row", "ThreeIndex", "TwoIndex", "write_model"]
