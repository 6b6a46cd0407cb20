"""An instance too large for a cost matrix: sites given by coordinates, every leg's cost
computed when it is needed.

A :class:`~mrta_opt.Instance` holds its ``n x n`` cost matrix: 8 bytes per pair, 80 GB at
100,000 sites. A :class:`PointInstance` holds the coordinates and the TSPLIB distance type
instead, and computes a leg's cost from them on the fly, by the very operations
:func:`~mrta_opt.io.distances.distance_matrix` uses (so its costs are the matrix's, bit for
bit). It answers what the validator (:func:`mrta_opt.validate`), the metrics
(:func:`mrta_opt.evaluate`, crossings included), the JSON and ``.sol`` writers and the route plot
ask of an instance, so a plan on it is checked and reported by the same code as any other.
Solvers that need no matrix (``capabilities`` has :data:`NO_MATRIX`, e.g. ``sweep``) solve it;
the others are refused in one line.

Kept simple on purpose: identical robots, no service times, no task types, no robot starts (a
file with any of those needs the matrix); one budget for all robots or one per robot.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .errors import InstanceError
from .instance import Budget, Instance, _readonly
from .io.distances import PAIR_TYPES
from .objective import NO_MATRIX, Objective

__all__ = ["NO_MATRIX", "PointInstance"]


@dataclass(frozen=True, eq=False)
class PointInstance:
    """Sites by coordinates, costs by TSPLIB distance type, computed leg by leg.

    Parameters
    ----------
    coords
        ``(n, 2)`` coordinates of every node, the depot included (row ``i`` is node
        ``node_ids[i]``; for ``GEO``, latitude and longitude as DDD.MM).
    edge_weight_type
        A coordinate type of :data:`~mrta_opt.io.distances.PAIR_TYPES` (``EUC_2D``, ...).
    node_ids, depot, n_robots, budgets, allow_idle, objective, name, source
        As for :class:`~mrta_opt.Instance`.
    """

    coords: np.ndarray
    edge_weight_type: str = "EUC_2D"
    node_ids: tuple[int, ...] = ()
    depot: int = 0
    n_robots: int = 1
    budgets: Budget = None
    allow_idle: bool = False
    objective: Objective | str = Objective.SUM
    name: str = "instance"
    source: str | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.edge_weight_type not in PAIR_TYPES:
            known = ", ".join(PAIR_TYPES)
            raise InstanceError(
                f"edge_weight_type: {self.edge_weight_type!r} cannot be computed from "
                f"coordinates (known: {known})"
            )
        xy = np.array(self.coords, dtype=np.float64)
        if xy.ndim != 2 or xy.shape[1] != 2 or xy.shape[0] < 2:
            raise InstanceError(f"coords: need (n, 2) coordinates of >= 2 nodes, got {xy.shape}")
        if not np.isfinite(xy).all():
            i = int(np.flatnonzero(~np.isfinite(xy).all(axis=1))[0])
            raise InstanceError(f"coords: node {i} has a coordinate that is not finite")
        set_(self, "coords", _readonly(xy))
        n = xy.shape[0]
        ids = tuple(int(v) for v in self.node_ids) or tuple(range(1, n + 1))
        if len(ids) != n or len(set(ids)) != n:
            raise InstanceError(f"node_ids: need {n} distinct ids, got {len(ids)}")
        set_(self, "node_ids", ids)
        if isinstance(self.depot, bool) or not 0 <= int(self.depot) < n:
            raise InstanceError(f"depot: need a node index in 0..{n - 1}, got {self.depot!r}")
        set_(self, "depot", int(self.depot))
        m = self.n_robots
        if isinstance(m, bool) or not isinstance(m, int | np.integer) or m < 1:
            raise InstanceError(f"robots: need at least 1 robot, got {m!r}")
        set_(self, "n_robots", int(m))
        set_(self, "budgets", _readonly(_budgets(self.budgets, int(m))))
        set_(self, "objective", Objective.parse(self.objective))
        set_(self, "allow_idle", bool(self.allow_idle))

    # -- what the validator, the metrics and the writers ask of an instance -------------------
    @property
    def n_nodes(self) -> int:
        """Number of nodes, depot included."""
        return self.coords.shape[0]

    @property
    def n_sites(self) -> int:
        return self.n_nodes - 1

    # one home for these rules: the Instance's own methods (they ask only what both have)
    sites = Instance.__dict__["sites"]
    budget_limits = Instance.__dict__["budget_limits"]
    fits = Instance.fits
    route_costs = Instance.route_costs
    objective_value = Instance.objective_value
    _index = Instance.__dict__["_index"]
    index_of = Instance.index_of

    @cached_property
    def service_times(self) -> np.ndarray:
        """Zero at every node: a route's length is its cost."""
        return _readonly(np.zeros(self.n_nodes))

    #: no robot-specific costs, task types, robot starts, grid paths
    allowed = None
    site_types = None
    robot_sensors = None
    robot_starts = None
    paths = None
    robot_specific = False
    has_task_types = False
    has_geometry = True
    speed = 1.0

    @property
    def requirements(self) -> frozenset[str]:
        """What a solver must support: the objective, and solving without a matrix."""
        return frozenset({self.objective.value, NO_MATRIX})

    def unreachable_sites(self) -> np.ndarray:
        """Sites no robot can reach: none is claimed. Rounded distance types break the triangle
        inequality, so a direct round trip over the budget proves nothing without shortest
        paths (which need the matrix); a solver then finds no plan and says why."""
        return np.zeros(0, dtype=np.int64)

    def start_of(self, k: int | None = None) -> int:
        return self.depot

    def tour(self, route: Sequence[int], k: int | None = None) -> list[int]:
        """The nodes robot ``k`` passes: the depot, the route's sites, the depot."""
        if len(route) == 0:
            return []
        return [self.depot, *(int(v) for v in route), self.depot]

    def leg(self, i: int, j: int) -> np.ndarray:
        """A leg is the straight segment between its nodes."""
        return self.coords[[i, j]]

    def distances(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Costs of the legs ``a[i] -> b[i]`` (node index arrays), from the coordinates."""
        a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
        d = PAIR_TYPES[self.edge_weight_type](self.coords[a], self.coords[b])
        d[a == b] = 0.0  # as the matrix's diagonal (GEO gives a node 1 km from itself)
        return d

    def submatrix(self, nodes: Sequence[int]) -> np.ndarray:
        """The ``(len(nodes), len(nodes))`` cost matrix of some nodes, for a solver that routes
        them apart (a robot's share of the sites)."""
        from .io.distances import distance_matrix

        return distance_matrix(
            self.coords[np.asarray(nodes, dtype=np.int64)], self.edge_weight_type
        )

    def route_cost(self, route: Sequence[int], robot: int | None = None) -> float:
        """Cost of a closed route from and to the depot (summed as ``Instance.route_cost``
        sums its matrix entries, so both give the same number)."""
        if len(route) == 0:
            return 0.0
        tour = np.concatenate(([self.depot], np.asarray(route, dtype=np.int64), [self.depot]))
        return float(self.distances(tour[:-1], tour[1:]).sum())

    def route_length(self, route: Sequence[int], robot: int | None = None) -> float:
        """Length of a closed route as budgets measure it (its cost: no service times)."""
        return self.route_cost(route, robot)

    def to_instance(self) -> Instance:
        """The same instance with its cost matrix (:class:`~mrta_opt.Instance`), where it fits."""
        from .io.distances import distance_matrix

        return Instance(
            cost=distance_matrix(self.coords, self.edge_weight_type),
            node_ids=self.node_ids,
            depot=self.depot,
            n_robots=self.n_robots,
            budgets=self.budgets,
            coords=self.coords,
            allow_idle=self.allow_idle,
            objective=self.objective,
            name=self.name,
            edge_weight_type=self.edge_weight_type,
            source=self.source,
        )


def _budgets(budgets: Budget, m: int) -> np.ndarray:
    if budgets is None:
        return np.full(m, np.inf)
    b = np.array(budgets, dtype=float).reshape(-1)
    if b.size == 1:
        b = np.full(m, b[0])
    if b.size != m:
        raise InstanceError(f"budget: need one budget or one per robot ({m}), got {b.size}")
    if np.isnan(b).any() or (b < 0).any():
        bad = b[np.isnan(b) | (b < 0)][0]
        raise InstanceError(f"budget: must be a number >= 0, got {bad}")
    return b
