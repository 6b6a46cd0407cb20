"""The problem data: sites, depot, cost matrix, fleet and budgets.

An :class:`Instance` is immutable and index-based: row ``i`` of :attr:`Instance.cost` is the node
with file id ``node_ids[i]``. Coordinates are optional (an EXPLICIT matrix has none), and a leg's
geometry is optional too (a grid map keeps the shortest path of each leg in :attr:`paths`); nothing
downstream assumes straight-line legs except where :meth:`Instance.leg` says so.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .errors import InstanceError, InternalError, ResourceError
from .objective import ROBOT_COSTS, TASK_TYPES, Objective

Budget = float | Sequence[float] | np.ndarray | None

#: The one budget tolerance: a route of length ``L`` fits budget ``B`` when
#: ``L <= B + BUDGET_RTOL * max(1, B)`` (:func:`budget_limit`). Every solver, model, bound and
#: the validator compare against :attr:`Instance.budget_limits`, never against ``B`` itself.
BUDGET_RTOL = 1e-9


def budget_limit(budget):
    """The largest route length that fits ``budget`` (array or number; ``inf`` stays ``inf``)."""
    b = np.asarray(budget, dtype=float)
    out = b + BUDGET_RTOL * np.maximum(1.0, np.abs(np.where(np.isfinite(b), b, 1.0)))
    return float(out) if out.ndim == 0 else out


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``), or ``None`` where
    the system does not say."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024  # the file says kB and means KiB
    except (OSError, ValueError, IndexError):
        pass
    return None


def _gb(nbytes: float) -> str:
    return f"{nbytes / 1e9:.1f} GB" if nbytes >= 1e8 else f"{nbytes / 1e6:.1f} MB"


def check_matrix_memory(n: int, where: str, per_node: float = 0.0) -> None:
    """Raise :class:`ResourceError` if an ``n x n`` float64 cost matrix would not fit in the
    memory available (:func:`available_memory`), before anything is allocated.

    ``per_node`` adds working memory that grows with ``n`` alone (bytes per node, e.g. a grid
    map's Dijkstra arrays). ``where`` starts the message (a file, or a field). Without a figure
    from the system nothing is checked: the allocation itself will tell.
    """
    need = 8.0 * n * n + per_node * n
    free = available_memory()
    if free is None or need <= free:
        return
    # the largest n with 8 n^2 + per_node n <= free
    fits = int((-per_node + math.sqrt(per_node * per_node + 32.0 * free)) / 16.0)
    extra = f" and {_gb(per_node * n)} of working memory" if per_node else ""
    raise ResourceError(
        f"{where}: {n} nodes need {_gb(need)} of memory (a cost matrix of {n} x {n}, n*n*8 bytes"
        f"{extra}), but only {_gb(free)} is available (MemAvailable); about {fits} nodes fit"
    )


def _is_symmetric(c: np.ndarray, tile: int = 512) -> bool:
    """Whether ``c == c.T`` exactly, compared tile by tile (a whole ``c.T`` read at 10,000 nodes
    took 1.2 s, by strides across the rows; its tiles stay in cache: 0.1 s)."""
    n = c.shape[0]
    for i in range(0, n, tile):
        for j in range(i, n, tile):
            if not np.array_equal(c[i : i + tile, j : j + tile], c[j : j + tile, i : i + tile].T):
                return False
    return True


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Instance:
    """A multi-robot routing instance: the fleet, its costs and budgets, the tasks, the objective.

    Parameters
    ----------
    cost
        ``(n, n)`` travel costs ``c(i, j)`` between nodes, by matrix index. Eq. 1 minimises their
        sum over the arcs the robots use.
    node_ids
        File id of each matrix row (default ``1..n``). Routes are reported in these ids.
    depot
        Matrix index of the depot (start and end of every route).
    n_robots
        Fleet size ``m >= 1``.
    budgets
        Maximum route length per robot: one value for all, one per robot, or ``None`` for
        unlimited. A route's length is its travel cost plus the service time of its sites.
    coords
        ``(n, 2)`` coordinates where the file gives them, else ``None``.
    service_times
        Time spent at each node (CVRPLIB ``SERVICE_TIME``); counts against budgets, not cost.
    speed
        Robot speed (cost units per second), for time-parameterised checks.
    allow_idle
        If false (the default) every robot must serve at least one site.
    paths
        Optional geometry of legs, ``{(i, j): (k, 2) array}`` by matrix index, e.g. grid
        shortest paths. Legs without an entry are straight lines between coordinates.
    objective
        :class:`~mrta_opt.objective.Objective` (or its name): ``"sum"`` (Eq. 1, the default) or
        ``"makespan"`` (the longest route, ties broken by the total).
    robot_costs
        ``(m, n, n)``: robot ``k``'s own cost matrix ``c(i, j, k)`` (Eq. 1 lets costs depend on
        the robot). Its budget and route cost are measured in it.
    robot_speeds
        Per robot, a speed: robot ``k``'s cost is its travel time ``cost / robot_speeds[k]``
        (budgets then are times too). At most one of ``robot_costs`` and ``robot_speeds``.
        Robots whose matrices are equal share one (:attr:`cost_classes`); a fleet that shares
        one matrix is no robot-specific instance, and :attr:`cost` is that matrix.
    site_types
        Per node, the measurement types of the tasks at that site (a set of names; the depot's
        is empty). The tasks of one site are done in one visit, by one robot that carries
        every type the site needs. ``None``: homogeneous tasks, every robot equipped.
    robot_sensors
        Per robot, the set of types it carries. Needs ``site_types``; robot ``k`` may serve site
        ``i`` iff ``site_types[i] <= robot_sensors[k]`` (:attr:`allowed`).
    robot_starts
        Per robot, the matrix index of the node it starts from (default: the depot; every route
        ends at the depot). A robot ``k`` that starts at a site ``s`` owns that site: only it
        may serve it (a task of type :func:`start_type` ``(k)`` that only ``k`` carries, added
        to ``site_types`` and ``robot_sensors``), so every plan gives ``k`` a route through
        ``s``; and ``k`` travels in a matrix of its own whose depot row is the row of ``s``
        (``c(depot, j, k) = c(s, j, k)``, so ``c(depot, s, k) = 0``; the column to the depot
        is unchanged; :meth:`base_costs_of` gives the matrix as it was). A route ``[s, ...]``
        of robot ``k`` then costs exactly the walk ``s -> ... -> depot``, and ``[s]`` alone is
        the trip home, which a robot away from the depot always has to make. Every solver that
        supports robot-specific costs and task types honours it with no change
        (:attr:`requirements`); :func:`mrta_opt.conflicts.trajectory` and the crossings draw
        the first leg from ``s``. What replanning (:func:`mrta_opt.replan`) builds.
    name, edge_weight_type, source
        Provenance: instance name, the TSPLIB edge-weight type, and the file it came from.
    """

    cost: np.ndarray
    node_ids: tuple[int, ...] = ()
    depot: int = 0
    n_robots: int = 1
    budgets: Budget = None
    coords: np.ndarray | None = None
    service_times: np.ndarray | None = None
    speed: float = 1.0
    allow_idle: bool = False
    paths: Mapping[tuple[int, int], np.ndarray] | None = field(default=None, repr=False)
    name: str = "instance"
    edge_weight_type: str = "EXPLICIT"
    source: str | None = None
    objective: Objective | str = Objective.SUM
    robot_costs: np.ndarray | None = field(default=None, repr=False)
    robot_speeds: Sequence[float] | np.ndarray | None = None
    site_types: Sequence[frozenset[str]] | None = field(default=None, repr=False)
    robot_sensors: Sequence[frozenset[str]] | None = None
    robot_starts: Sequence[int] | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        cost = self.cost
        if not _owned_readonly(cost):
            try:
                cost = np.array(cost, dtype=float)  # our own copy: the instance is immutable
            except MemoryError:
                shape = np.shape(self.cost)
                raise ResourceError(
                    f"cost: no memory for a copy of the {shape} cost matrix "
                    f"({_gb(8.0 * math.prod(shape))})"
                ) from None
        if cost.ndim != 2 or cost.shape[0] != cost.shape[1] or cost.shape[0] < 2:
            raise InstanceError(f"cost: need a square matrix of >= 2 nodes, got shape {cost.shape}")
        n = cost.shape[0]
        if np.diagonal(cost).any():  # a node's cost to itself is never used
            if not cost.flags.writeable:
                cost = cost.copy()
            np.fill_diagonal(cost, 0.0)
        # Two reductions and no n x n temporary: min >= 0 and max < inf hold iff every entry is
        # finite and non-negative (a NaN makes both false); only then is an entry looked for.
        if not (cost.min() >= 0 and cost.max() < np.inf):
            bad = ~np.isfinite(cost)
            if bad.any():
                i, j = np.argwhere(bad)[0]
                what = "not a number" if np.isnan(cost[i, j]) else "infinite: unreachable"
                raise InstanceError(f"cost: entry ({i}, {j}) is {what}")
            raise InstanceError("cost: entries must be non-negative")
        set_(self, "cost", _readonly(cost))

        ids = tuple(int(v) for v in self.node_ids) if len(self.node_ids) else tuple(range(1, n + 1))
        if len(ids) != n or len(set(ids)) != n:
            raise InstanceError(f"node_ids: need {n} distinct ids, got {len(set(ids))}")
        set_(self, "node_ids", ids)
        if not 0 <= int(self.depot) < n:
            raise InstanceError(f"depot: index {self.depot} is outside 0..{n - 1}")
        set_(self, "depot", int(self.depot))

        if isinstance(self.n_robots, bool) or int(self.n_robots) != self.n_robots:
            raise InstanceError(f"robots: must be an integer, got {self.n_robots!r}")
        if int(self.n_robots) < 1:
            raise InstanceError(f"robots: must be >= 1, got {self.n_robots}")
        m = int(self.n_robots)
        set_(self, "n_robots", m)
        set_(self, "budgets", _readonly(_budget_array(self.budgets, m)))

        if self.coords is not None:
            coords = np.array(self.coords, dtype=float)
            if coords.shape != (n, 2) or not np.isfinite(coords).all():
                raise InstanceError(f"coords: need {n} finite (x, y) pairs, got {coords.shape}")
            set_(self, "coords", _readonly(coords))
        service = np.zeros(n) if self.service_times is None else np.array(self.service_times, float)
        if service.shape != (n,) or (service < 0).any() or not np.isfinite(service).all():
            raise InstanceError("service_time: need one non-negative value per node")
        service[self.depot] = 0.0
        set_(self, "service_times", _readonly(service))
        if not (np.isfinite(self.speed) and self.speed > 0):
            raise InstanceError(f"speed: must be > 0, got {self.speed}")
        set_(self, "speed", float(self.speed))
        set_(self, "allow_idle", bool(self.allow_idle))
        set_(self, "objective", Objective.parse(self.objective))
        self._set_robot_starts(n, m)
        self._set_robot_costs(n, m)
        self._set_task_types(n, m)

    def _set_robot_starts(self, n: int, m: int) -> None:
        starts = self.robot_starts
        if starts is None:
            return
        try:
            st = np.array(starts, dtype=np.int64).reshape(-1)
        except (TypeError, ValueError):
            raise InstanceError(
                f"robot_starts: need one node index per robot, got {starts!r}"
            ) from None
        if st.size != m or not ((st >= 0) & (st < n)).all():
            raise InstanceError(
                f"robot_starts: need {m} node indices in 0..{n - 1}, got {list(np.ravel(st))}"
            )
        away = st[st != self.depot]
        if len(set(away.tolist())) != away.size:
            raise InstanceError(
                "robot_starts: two robots start at one site; a started robot owns its site"
            )
        object.__setattr__(self, "robot_starts", None if not away.size else _readonly(st))

    def _started(self, classes: np.ndarray, of: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The cost classes with each started robot's depot row replaced by its start's row
        (see ``robot_starts``), equal matrices shared again."""
        d, keep, out = self.depot, [], np.zeros(len(of), dtype=np.int64)
        for k, s in enumerate(self.robot_starts):
            mat = classes[of[k]]
            if s != d:
                mat = mat.copy()
                mat[d] = mat[s]
                mat[d, d] = 0.0
            for c, other in enumerate(keep):
                if np.array_equal(other, mat):
                    out[k] = c
                    break
            else:
                out[k] = len(keep)
                keep.append(mat)
        return np.stack(keep), out

    def _set_robot_costs(self, n: int, m: int) -> None:
        set_ = object.__setattr__
        given, speeds = self.robot_costs, self.robot_speeds
        if given is not None and speeds is not None:
            raise InstanceError("robot_costs: give robot costs or robot speeds, not both")
        if given is None and speeds is None and self.robot_starts is None:
            classes, of = self.cost[None], np.zeros(m, dtype=np.int64)
        elif given is None and speeds is None:
            set_(self, "_unstarted", (self.cost, self.cost[None], np.zeros(m, dtype=np.int64)))
            classes, of = self._started(self.cost[None], np.zeros(m, dtype=np.int64))
            if len(classes) == 1:  # one matrix for the whole fleet: it is the cost
                set_(self, "cost", _readonly(np.ascontiguousarray(classes[0])))
                classes = self.cost[None]
        else:
            if speeds is not None:
                sp = np.array(speeds, dtype=float).reshape(-1)
                if sp.size == 1:
                    sp = np.full(m, sp[0])
                if sp.size != m or not (np.isfinite(sp) & (sp > 0)).all():
                    raise InstanceError(
                        f"robot_speeds: need {m} finite speeds > 0, got {list(np.ravel(speeds))}"
                    )
                set_(self, "robot_speeds", _readonly(sp))
                values, of = np.unique(sp, return_inverse=True)
                classes = np.stack([self.cost / v for v in values])
            else:
                rc = np.array(given, dtype=float)
                if rc.shape != (m, n, n):
                    raise InstanceError(
                        f"robot_costs: need one {n} x {n} matrix per robot ({m}), got {rc.shape}"
                    )
                for k in range(m):
                    np.fill_diagonal(rc[k], 0.0)
                if not np.isfinite(rc).all() or not rc.min() >= 0:
                    k = int(np.argwhere(~(np.isfinite(rc) & (rc >= 0)))[0][0])
                    raise InstanceError(
                        f"robot_costs: robot {k + 1}'s matrix has an entry that is negative, "
                        "not a number or infinite"
                    )
                keep: list[np.ndarray] = []
                of = np.zeros(m, dtype=np.int64)
                for k in range(m):
                    for c, other in enumerate(keep):
                        if np.array_equal(other, rc[k]):
                            of[k] = c
                            break
                    else:
                        of[k] = len(keep)
                        keep.append(rc[k])
                classes = np.stack(keep)
                set_(self, "robot_costs", None)  # kept once, in cost_classes
            of = np.asarray(of, dtype=np.int64)
            if self.robot_starts is not None:
                set_(self, "_unstarted", (self.cost, _readonly(classes), of))
                classes, of = self._started(classes, of)
            if len(classes) == 1:  # one matrix for the whole fleet: it is the cost
                set_(self, "cost", _readonly(np.ascontiguousarray(classes[0])))
                set_(self, "robot_speeds", None)
                classes = self.cost[None]
        set_(self, "_cost_classes", _readonly(np.ascontiguousarray(classes)))
        set_(self, "_robot_class", _readonly(np.asarray(of, dtype=np.int64)))

    def _set_task_types(self, n: int, m: int) -> None:
        set_ = object.__setattr__
        types, sensors = self.site_types, self.robot_sensors
        if types is None:
            if sensors is not None:
                raise InstanceError("robot_sensors: sensors need task types (site_types)")
            if self.robot_starts is None:
                set_(self, "_allowed", None)
                return
            types = [frozenset()] * n
        types = tuple(frozenset(map(str, t)) for t in types)
        if len(types) != n:
            raise InstanceError(
                f"site_types: need one set of types per node ({n}), got {len(types)}"
            )
        if types[self.depot]:
            raise InstanceError(
                f"site_types: the depot {self.node_ids[self.depot]} has tasks "
                f"({', '.join(sorted(types[self.depot]))}); the depot is no site"
            )
        every = frozenset().union(*types)
        if sensors is None:
            sensors = [every] * m
        sensors = tuple(frozenset(map(str, s)) for s in sensors)
        if len(sensors) == 1 and m > 1:
            sensors = sensors * m
        if len(sensors) != m:
            raise InstanceError(f"robot_sensors: need one set per robot ({m}), got {len(sensors)}")
        types, sensors = self._start_types(types, sensors)
        set_(self, "site_types", types)
        set_(self, "robot_sensors", sensors)
        problem = uncovered_task(types, sensors, self.node_ids)
        if problem:
            raise InstanceError(problem)
        allowed = np.array([[t <= s for t in types] for s in sensors], dtype=bool)
        allowed[:, self.depot] = False
        set_(self, "_allowed", None if allowed[:, self.sites].all() else _readonly(allowed))

    def _start_types(self, types, sensors):
        """Each started robot's site as a task of a type only that robot carries
        (:func:`start_type`), so every solver and check that honours task types keeps the
        site for it; the tags of earlier starts (a copy of a started instance) are dropped."""
        types = [frozenset(t for t in ts if not t.startswith(START_TYPE)) for ts in types]
        sensors = [frozenset(t for t in ss if not t.startswith(START_TYPE)) for ss in sensors]
        for k, s in enumerate(() if self.robot_starts is None else self.robot_starts):
            if s != self.depot:
                types[s] = types[s] | {start_type(k)}
                sensors[k] = sensors[k] | {start_type(k)}
        return tuple(types), tuple(sensors)

    # -- derived data ---------------------------------------------------------------------------
    @property
    def cost_classes(self) -> np.ndarray:
        """``(C, n, n)``: the distinct cost matrices of the fleet (``C = 1``: every robot
        travels at :attr:`cost`); robot ``k``'s is ``cost_classes[robot_class[k]]``."""
        return self._cost_classes  # type: ignore[attr-defined]

    @property
    def robot_class(self) -> np.ndarray:
        """Per robot, the index of its matrix in :attr:`cost_classes`."""
        return self._robot_class  # type: ignore[attr-defined]

    @property
    def robot_specific(self) -> bool:
        """True when robots travel at different costs (more than one :attr:`cost_classes`)."""
        return len(self._cost_classes) > 1  # type: ignore[attr-defined]

    def start_of(self, k: int | None = None) -> int:
        """Matrix index of the node robot ``k`` starts from: its :attr:`robot_starts` entry, else
        the depot (``None``: the depot)."""
        if k is None or self.robot_starts is None:
            return self.depot
        return int(self.robot_starts[k])

    def tour(self, route: Sequence[int], k: int | None = None) -> list[int]:
        """The nodes robot ``k`` passes, in order, as drawn and timed: its start
        (:meth:`start_of`), its route's sites, the depot. A route that begins at the robot's
        start site lists that node once; an empty route of a robot at the depot is no tour."""
        start = self.start_of(k)
        if len(route) == 0 and start == self.depot:
            return []
        head = list(route[1:]) if len(route) and route[0] == start else list(route)
        return [start, *(int(v) for v in head), self.depot]

    def speed_of(self, k: int | None = None) -> float:
        """Robot ``k``'s speed in space (distance of :attr:`cost` per second): its own where
        robots have speeds (:attr:`robot_speeds`), else :attr:`speed`."""
        if k is None or self.robot_speeds is None:
            return self.speed
        return float(self.robot_speeds[k])

    @property
    def base_cost(self) -> np.ndarray:
        """:attr:`cost` as it was given, before :attr:`robot_starts` replaced depot rows (the
        same matrix when no robot has a start)."""
        return self.cost if self.robot_starts is None else self._unstarted[0]  # type: ignore[attr-defined]

    def base_costs_of(self, k: int) -> np.ndarray:
        """Robot ``k``'s cost matrix as it was given, its depot row not replaced by its start's
        (:meth:`costs_of` when no robot has a start)."""
        if self.robot_starts is None:
            return self.costs_of(k)
        _, classes, of = self._unstarted  # type: ignore[attr-defined]
        return classes[of[k]]

    def costs_of(self, k: int) -> np.ndarray:
        """Robot ``k``'s cost matrix ``c(., ., k)``."""
        return self._cost_classes[self._robot_class[k]]  # type: ignore[attr-defined]

    def lengths_of(self, k: int) -> np.ndarray:
        """Robot ``k``'s length matrix (its costs plus service times, as its budget counts)."""
        return self.class_lengths[self._robot_class[k]]  # type: ignore[attr-defined]

    @cached_property
    def class_lengths(self) -> np.ndarray:
        """``(C, n, n)``: :attr:`length` of every cost class (service times added)."""
        if not self.robot_specific:
            return self.length[None]
        s = self.service_times
        out = self._cost_classes + (s[:, None] + s[None, :]) / 2  # type: ignore[attr-defined]
        for c in out:
            np.fill_diagonal(c, 0.0)
        return _readonly(out)

    @property
    def allowed(self) -> np.ndarray | None:
        """``(m, n)`` booleans: robot ``k`` may serve node ``i`` (it carries every type the
        site needs); ``None`` when every robot may serve every site (homogeneous tasks)."""
        return self._allowed  # type: ignore[attr-defined]

    def may_serve(self, k: int, i: int) -> bool:
        """Whether robot ``k`` carries every sensor site ``i`` (matrix index) needs."""
        return True if self._allowed is None else bool(self._allowed[k, i])  # type: ignore[attr-defined]

    @property
    def has_task_types(self) -> bool:
        """True when some robot may not serve some site (its sensors do not match; a robot's
        start site, :attr:`robot_starts`, is for that robot alone)."""
        return self._allowed is not None  # type: ignore[attr-defined]

    @property
    def requirements(self) -> frozenset[str]:
        """What a solver must support to solve this instance: its objective's name, plus
        ``"robot-costs"`` and ``"task-types"`` where they apply (see
        :attr:`mrta_opt.solvers.BaseSolver.capabilities`)."""
        need = {self.objective.value}
        if self.robot_specific:
            need.add(ROBOT_COSTS)
        if self.has_task_types:
            need.add(TASK_TYPES)
        return frozenset(need)

    @property
    def n_nodes(self) -> int:
        """Number of nodes, depot included."""
        return self.cost.shape[0]

    @cached_property
    def sites(self) -> np.ndarray:
        """Matrix indices of the sites (every node but the depot), ascending."""
        return _readonly(np.delete(np.arange(self.n_nodes), self.depot))

    @property
    def n_sites(self) -> int:
        return self.n_nodes - 1

    @cached_property
    def length(self) -> np.ndarray:
        """Matrix whose route sums are route lengths as budgets measure them.

        ``length[i, j] = cost[i, j] + (s_i + s_j) / 2``: each site lies on two arcs of its route,
        so a route's length is its cost plus its sites' service times. Equal to :attr:`cost`
        when there is no service time.
        """
        s = self.service_times
        if not s.any():
            return self.cost
        length = self.cost + (s[:, None] + s[None, :]) / 2
        np.fill_diagonal(length, 0.0)
        return _readonly(length)

    @cached_property
    def symmetric(self) -> bool:
        """True when every robot's cost matrix is symmetric."""
        return all(_is_symmetric(c) for c in self.cost_classes)

    @cached_property
    def _index(self) -> dict[int, int]:
        return {nid: i for i, nid in enumerate(self.node_ids)}

    def index_of(self, node_id: int) -> int:
        """Matrix index of a file node id."""
        try:
            return self._index[int(node_id)]
        except (KeyError, ValueError, TypeError):
            raise InstanceError(f"node {node_id!r} is not in instance {self.name}") from None

    @property
    def has_geometry(self) -> bool:
        """True when every leg has a geometry (coordinates or stored paths)."""
        return self.coords is not None

    def leg(self, i: int, j: int) -> np.ndarray | None:
        """Geometry of the leg from node ``i`` to ``j`` as a ``(k, 2)`` polyline, or ``None``."""
        if self.paths is not None:
            path = self.paths.get((i, j))
            if path is None and (j, i) in self.paths:
                path = self.paths[(j, i)][::-1]
            if path is not None:
                return np.asarray(path, dtype=float)
        if self.coords is None:
            return None
        return self.coords[[i, j]]

    @property
    def budgeted(self) -> bool:
        """True when some robot's budget is finite (limits its route)."""
        return bool(np.isfinite(self.budgets).any())

    @cached_property
    def budget_limits(self) -> np.ndarray:
        """Per robot, the largest route length within its budget (budget plus the tolerance)."""
        return _readonly(np.asarray(budget_limit(self.budgets), dtype=float).reshape(-1))

    def fits(self, length, k: int):
        """Whether a route of ``length`` (as budgets measure it) is within robot ``k``'s budget.

        A number gives a ``bool``; an array of lengths gives a boolean array.
        """
        out = np.asarray(length) <= self.budget_limits[k]
        return bool(out) if out.ndim == 0 else out

    @cached_property
    def shortest_lengths(self) -> np.ndarray:
        """All-pairs shortest path lengths over :attr:`length` (``n x n``; zero costs kept).

        A route may pass through other sites (which it then serves), so a proof about the
        length needed to reach a node uses these, never the direct arcs: costs read from files
        need not satisfy the triangle inequality (rounded EUC_2D, FLOOR_2D, EXPLICIT).
        """
        return _readonly(shortest_path_lengths(self.length))

    def shortest_lengths_of(self, k: int) -> np.ndarray:
        """:attr:`shortest_lengths` over robot ``k``'s own length matrix."""
        if not self.robot_specific:
            return self.shortest_lengths
        cache = self.__dict__.setdefault("_shortest_by_class", {})
        c = int(self.robot_class[k])
        if c not in cache:
            cache[c] = _readonly(shortest_path_lengths(self.class_lengths[c]))
        return cache[c]

    def depot_trip_lengths(self, k: int | None = None, limit: float | None = None) -> np.ndarray:
        """Per site, the shortest closed walk depot -> site -> depot over robot ``k``'s length
        matrix (``None``: :attr:`length`, the fleet's when robots travel alike).

        Uses direct arcs where they already fit ``limit`` (default: the largest budget limit;
        what callers then compare against), and a shortest-path search (from and to the depot,
        O(n^2) time, no n^2 temporaries) otherwise.
        """
        length = self.length if k is None else self.lengths_of(k)
        d, s = self.depot, self.sites
        trip = length[d, s] + length[s, d]
        if not (trip > (self.budget_limits.max() if limit is None else limit)).any():
            return trip  # shortest walks are no longer than direct arcs: all fit already
        out = _dijkstra_dense(length, d) + _dijkstra_dense(length.T, d)
        return out[s]

    def robot_trip_fits(self) -> np.ndarray:
        """``(m, n_sites)`` booleans: robot ``k`` may serve site ``sites[j]`` (its sensors) and
        can reach it from the depot and back within its budget, even through other sites."""
        out = np.empty((self.n_robots, self.n_sites), dtype=bool)
        trips: dict[int, np.ndarray] = {}
        limits = self.budget_limits
        for k in range(self.n_robots):
            c = int(self.robot_class[k])
            if c not in trips:
                # shortcuts are checked against the smallest budget of the class's robots
                least = float(limits[self.robot_class == c].min())
                trips[c] = self.depot_trip_lengths(None if not self.robot_specific else k, least)
            out[k] = trips[c] <= limits[k]
        if self.allowed is not None:
            out &= self.allowed[:, self.sites]
        return out

    def unreachable_sites(self) -> np.ndarray:
        """Sites that no robot can serve within its budget, even through other sites (for
        robots with sensors: no robot that carries the site's types).

        Any such site makes the instance provably infeasible. The trip is the shortest closed
        walk through the site (:meth:`depot_trip_lengths`), so it holds for non-metric costs.
        """
        if not self.robot_specific and self.allowed is None:
            trip = self.depot_trip_lengths()
            return self.sites[trip > self.budget_limits.max()]
        return self.sites[~self.robot_trip_fits().any(axis=0)]

    # -- variants -------------------------------------------------------------------------------
    def with_fleet(
        self, robots: int | None = None, budget: Budget = None, allow_idle: bool | None = None
    ) -> Instance:
        """A copy with the fleet changed; arguments left ``None`` keep their values.

        A new robot count without a new budget keeps the budget if all robots share one.
        """
        budgets = self.budgets
        change: dict = {}
        if budget is not None:
            budgets = budget
        elif robots is not None and robots != self.n_robots:
            if np.unique(budgets).size != 1:
                raise InstanceError(
                    "budget: per-robot budgets need a new budget list for a new robot count"
                )
            budgets = float(budgets[0])
        if robots is not None and robots != self.n_robots:
            if self.robot_starts is not None:
                raise InstanceError(
                    "robots: robots with start positions need a new instance for a new robot count"
                )
            if self.robot_specific:
                raise InstanceError(
                    "robots: robots with costs of their own need a new instance for a new "
                    "robot count"
                )
            if self.robot_sensors is not None:
                if len(set(self.robot_sensors)) != 1:
                    raise InstanceError(
                        "robots: robots with different sensors need a new sensor list for a new"
                        " robot count"
                    )
                change["robot_sensors"] = self.robot_sensors[:1]
        return self.replace(
            n_robots=self.n_robots if robots is None else robots,
            budgets=budgets,
            allow_idle=self.allow_idle if allow_idle is None else allow_idle,
            **change,
        )

    def with_objective(self, objective: Objective | str) -> Instance:
        """A copy with another objective."""
        return self.replace(objective=Objective.parse(objective))

    def replace(self, **changes) -> Instance:
        """A copy with the given fields changed (``dataclasses.replace`` that keeps the
        robot-specific costs, which the instance holds once per distinct matrix)."""
        if self.robot_starts is not None and not {"robot_costs", "robot_speeds", "cost"} & set(
            changes
        ):  # the matrices as given: the new instance replaces depot rows by starts again
            base, classes, of = self._unstarted  # type: ignore[attr-defined]
            changes["cost"] = base
            if self.robot_speeds is None and len(classes) > 1:
                changes["robot_costs"] = classes[of]
        elif self.robot_specific and not {"robot_costs", "robot_speeds", "cost"} & set(changes):
            if self.robot_speeds is None:
                changes["robot_costs"] = self.cost_classes[self.robot_class]
        return dataclasses.replace(self, **changes)

    def _matrix(self, robot: int | None) -> np.ndarray:
        if not self.robot_specific:
            return self.cost
        if robot is None:
            raise InternalError(
                f"{self.name}: robots travel at different costs; say which robot's route"
            )
        return self.costs_of(robot)

    def route_cost(self, route: Sequence[int], robot: int | None = None) -> float:
        """Cost of a closed route from and to the depot through the given matrix indices,
        travelled by ``robot`` (needed when robots travel at different costs)."""
        if len(route) == 0:
            return 0.0
        tour = np.concatenate(([self.depot], np.asarray(route, dtype=int), [self.depot]))
        return float(self._matrix(robot)[tour[:-1], tour[1:]].sum())

    def route_length(self, route: Sequence[int], robot: int | None = None) -> float:
        """Length of a closed route as budgets measure it (cost plus service times)."""
        return self.route_cost(route, robot) + float(
            self.service_times[np.asarray(route, dtype=int)].sum()
        )

    def route_costs(self, routes: Sequence[Sequence[int]]) -> list[float]:
        """Each robot's route cost, ``routes[k]`` travelled by robot ``k``."""
        return [self.route_cost(r, k) for k, r in enumerate(routes)]

    def objective_value(self, routes: Sequence[Sequence[int]]) -> float:
        """The objective value of a plan (one route of matrix indices per robot)."""
        return self.objective.evaluate(self.route_costs(routes))


#: The prefix of the task types that keep a started robot's site for it (:func:`start_type`).
START_TYPE = "__start_"


def start_type(k: int) -> str:
    """The task type of robot ``k``'s start site, which only robot ``k`` carries."""
    return f"{START_TYPE}{k}"


def uncovered_task(
    site_types: Sequence[frozenset[str]],
    robot_sensors: Sequence[frozenset[str]],
    node_ids: Sequence[int],
) -> str | None:
    """The first site whose tasks no single robot can do, as a message, or ``None``.

    The one rule of task types: a site's tasks are done in one visit, by a robot that carries
    every type they need. :class:`Instance` refuses such a site, and so do the writers of
    files built from points (``mrta_opt.io.tsplib.write_points``, the generator).
    """
    for nid, types in zip(node_ids, site_types, strict=True):
        if not types or any(types <= s for s in robot_sensors):
            continue
        lone = sorted(t for t in types if not any(t in s for s in robot_sensors))
        if lone:
            return f"task (site {nid}, type {lone[0]}): no robot carries a {lone[0]} sensor"
        return (
            f"site {nid}: its tasks ({', '.join(sorted(types))}) are done in one visit, and no "
            "robot carries all of these sensors"
        )
    return None


def _owned_readonly(a) -> bool:
    # A float64 array that owns its data and is read-only (another instance's matrix, or one the
    # reader built and handed over) can be shared as it is: nobody can write to it, and an
    # n x n copy is what a large instance cannot afford.
    return (
        isinstance(a, np.ndarray)
        and a.dtype == np.float64
        and a.base is None
        and not a.flags.writeable
        and a.flags.c_contiguous
    )


def shortest_path_lengths(weights: np.ndarray) -> np.ndarray:
    """All-pairs shortest paths of a dense, complete, non-negative weight matrix.

    scipy's csgraph reads a zero in a dense array as a missing edge, so the graph is built
    with ``inf`` as the only non-edge marker: zero-cost arcs (sites at the depot, rounded
    distances) stay arcs.
    """
    from scipy.sparse.csgraph import csgraph_from_dense, shortest_path

    w = np.array(weights, dtype=float)
    np.fill_diagonal(w, np.inf)  # no self-loops; the diagonal of the answer is 0
    graph = csgraph_from_dense(w, null_value=np.inf)
    n = w.shape[0]
    method = "FW" if n <= 120 else "D"
    return shortest_path(graph, method=method, directed=True)


def _dijkstra_dense(weights: np.ndarray, source: int) -> np.ndarray:
    """Single-source shortest paths on a dense complete graph, O(n^2), one row at a time."""
    n = weights.shape[0]
    dist = np.array(weights[source], dtype=float)
    dist[source] = 0.0
    done = np.zeros(n, dtype=bool)
    done[source] = True
    for _ in range(n - 1):
        cand = np.where(done, np.inf, dist)
        v = int(np.argmin(cand))
        if done[v] or not np.isfinite(cand[v]):
            break
        done[v] = True
        np.minimum(dist, dist[v] + weights[v], out=dist)
    return dist


def _budget_array(budget: Budget, m: int) -> np.ndarray:
    if budget is None:
        return np.full(m, np.inf)
    try:
        arr = np.array(budget, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InstanceError(
            f"budget: must be a number or one number per robot, got {budget!r}"
        ) from None
    if arr.size == 1:
        arr = np.full(m, arr[0])
    if arr.size != m:
        raise InstanceError(f"budget: got {arr.size} values for {m} robots")
    if np.isnan(arr).any() or (arr < 0).any():
        raise InstanceError(f"budget: must be >= 0, got {budget!r}")
    return arr
