"""Exact solver ``milp``: the formulations of :mod:`mrta_opt.models` on OR-Tools backends.

Backends:

``scip`` (default)
    SCIP through OR-Tools MathOpt, a branch-and-cut: lazy cuts (subtours, budgets) are added in
    a callback on each new incumbent. Fastest measured here.
``cbc``
    COIN-OR CBC through ``pywraplp``. It offers no callbacks (and ignores hints and
    solver-specific parameters), so lazy cuts mean a re-solve loop: solve, separate the integral
    optimum, add the violated cuts, solve again. The best validated solution so far (warm start
    or a cut-free round) is kept across rounds and enters every round as the row
    ``objective <= incumbent - tolerance``; a round infeasible under it proves the incumbent
    optimal. After each round the LP relaxation with the new cuts is re-separated (GLOP).
    Works with every formulation.
``highs``
    HiGHS through MathOpt, which ignores callbacks: the same re-solve loop as CBC.

Before the MIP, a root loop solves the LP relaxation with GLOP and adds subtour and budget cuts
violated by its fractional optimum (all backends). A heuristic solution (``warm_start``,
default ``"auto"``: ``cluster-ls`` when registered, else ``cluster-2opt``) is given to the
backend as a hint and serves as incumbent until the MIP finds better.

Budget cuts ``x(δ(S)) >= 4`` need a proof that one robot cannot tour ``S`` within the budget:
Held-Karp up to 15 sites, else a 1-tree bound and, when that falls short, an exact
single-robot TSP of ``S`` solved by this solver (same backend, capped at 30 s). Without the
latter the re-solve loops stalled on paper-s1/s2, whose relaxations put 40 sites on one robot.

Measured on a 2-core machine shared with other jobs (load average 1.7-2.1), cluster-ls warm
start, paper-s0..s9 (49 sites, 4 robots, budget 500, every robot used); scip with primal
heuristics off under a warm start (``python benchmarks/bench_exact.py --backend scip
--uniform 200 --uniform-seeds 5 --robots 4 --time-limit 120``), cbc and highs from
``python benchmarks/bench_exact.py --backend scip cbc highs --time-limit 100``:

=======  ======  ======  =======
backend  proved  median  max
=======  ======  ======  =======
scip     10/10   1.0 s   1.9 s
cbc      10/10   2.2 s   4.0 s
highs    10/10   2.9 s   13.3 s
=======  ======  ======  =======

200 uniform sites, 4 robots, no budget (same scip command): all five seeds proved in
6.0-51 s, median 10.6 s (with SCIP's heuristics on: 12-111 s). cbc and highs proved seeds 0
and 1 in 25-47 s and not seed 4 in 120 s (gap about 1.5%).

Formulations: ``two_index`` (symmetric costs, robots alike in budget; the strong one),
``three_index`` (Eq. 1 with per-robot budgets and MTZ, any cost matrix, small instances), or
``auto``: ``two_index`` where it applies, else ``three_index``.
"""

from __future__ import annotations

import datetime
import math
from dataclasses import dataclass

import numpy as np

from ..errors import SolverError
from ..instance import Instance
from ..models import LinearModel, Row, ThreeIndex, TwoIndex
from ..result import Result, Status
from ..solution import Solution
from .base import BaseSolver, Context
from .registry import register

BACKENDS = ("scip", "cbc", "highs")
#: Seconds at most for one exact single-robot TSP that proves a large set needs two robots.
_TSP_ORACLE_LIMIT = 30.0
FORMULATIONS = ("auto", "two_index", "three_index")
#: ``"auto"``: the strongest heuristic registered (``cluster-ls`` if present, else
#: ``cluster-2opt``); any other registered heuristic by name; ``None`` for no warm start.
WARM_START_PREFERENCE = ("cluster-ls", "cluster-2opt")


def _warm_start_name(name: str | None) -> str | None:
    if name != "auto":
        return name
    from . import available

    names = available()
    return next((h for h in WARM_START_PREFERENCE if h in names), None)


@dataclass
class _Outcome:
    """One backend solve: ``kind`` is optimal / feasible / infeasible / limit / error."""

    kind: str
    x: np.ndarray | None = None
    value: float = math.inf
    bound: float = -math.inf


# -- backends ----------------------------------------------------------------------------------
class _Cbc:
    """CBC (or GLOP for LPs) through pywraplp; rows can be added between solves."""

    callbacks = False

    def __init__(
        self,
        model: LinearModel,
        threads: int,
        rel_gap: float,
        lp: bool = False,
        verbose: bool = False,
    ) -> None:
        from ortools.linear_solver import pywraplp

        self.pywraplp = pywraplp
        self.solver = pywraplp.Solver.CreateSolver("GLOP" if lp else "CBC")
        if self.solver is None:
            raise SolverError("backend: OR-Tools was built without CBC")
        s, self.lp, self.rel_gap = self.solver, lp, rel_gap
        if verbose:
            s.EnableOutput()
        if not lp and threads > 1:
            s.SetNumThreads(threads)
        inf = s.infinity()
        self.vars = [
            (s.NumVar if lp or not integer else s.IntVar)(lb, ub, name)
            for lb, ub, integer, name in zip(
                model.lb, model.ub, model.integer, model.var_names, strict=True
            )
        ]
        self._inf = inf
        obj = s.Objective()
        for v, c in zip(self.vars, model.obj, strict=True):
            if c:
                obj.SetCoefficient(v, float(c))
        obj.SetMinimization()
        self._obj = [(v, float(c)) for v, c in zip(self.vars, model.obj, strict=True) if c]
        self._cutoff = None
        self.add_rows(model.rows)

    def set_cutoff(self, value: float) -> None:
        """Add (or move) the row ``objective <= value``: CBC has no cutoff parameter here."""
        if self._cutoff is None:
            self._cutoff = self.solver.RowConstraint(-self._inf, value, "cutoff")
            for v, c in self._obj:
                self._cutoff.SetCoefficient(v, c)
        else:
            self._cutoff.SetUb(value)

    def add_rows(self, rows: list[Row]) -> None:
        inf = self._inf
        for r in rows:
            ct = self.solver.RowConstraint(
                -inf if r.lo == -np.inf else r.lo, inf if r.hi == np.inf else r.hi, ""
            )
            for i, c in zip(r.index.tolist(), r.coef.tolist(), strict=True):
                ct.SetCoefficient(self.vars[i], ct.GetCoefficient(self.vars[i]) + c)

    def solve(self, time_limit: float, hint: np.ndarray | None = None) -> _Outcome:
        pl, s = self.pywraplp, self.solver
        s.SetTimeLimit(max(1, int(min(time_limit, 1e6) * 1000)))
        params = pl.MPSolverParameters()
        if not self.lp:
            params.SetDoubleParam(params.RELATIVE_MIP_GAP, self.rel_gap)
            if hint is not None:
                s.SetHint(self.vars, [float(v) for v in hint])
        status = s.Solve(params)
        if status == pl.Solver.INFEASIBLE:
            return _Outcome("infeasible")
        if status not in (pl.Solver.OPTIMAL, pl.Solver.FEASIBLE):
            bound = -math.inf if self.lp else s.Objective().BestBound()
            return _Outcome("limit" if status == pl.Solver.NOT_SOLVED else "error", bound=bound)
        x = np.array([v.solution_value() for v in self.vars])
        value = s.Objective().Value()
        bound = value if self.lp else s.Objective().BestBound()
        kind = "optimal" if status == pl.Solver.OPTIMAL else "limit"
        return _Outcome(kind, x, value, bound)


class _MathOpt:
    """SCIP or HiGHS through MathOpt; SCIP takes lazy cuts in a callback."""

    def __init__(
        self, model: LinearModel, backend: str, threads: int, rel_gap: float, verbose: bool = False
    ) -> None:
        from ortools.math_opt.python import mathopt

        self.mathopt = mathopt
        types = mathopt.SolverType
        self.solver_type = types.GSCIP if backend == "scip" else types.HIGHS
        self.callbacks = backend == "scip"
        self.threads, self.rel_gap, self.verbose = threads, rel_gap, verbose
        self.model = mo = mathopt.Model(name=model.name)
        self.vars = [
            mo.add_variable(lb=lb, ub=ub, is_integer=integer, name=name)
            for lb, ub, integer, name in zip(
                model.lb, model.ub, model.integer, model.var_names, strict=True
            )
        ]
        for v, c in zip(self.vars, model.obj, strict=True):
            if c:
                mo.objective.set_linear_coefficient(v, float(c))
        mo.objective.is_maximize = False
        self._obj = [(v, float(c)) for v, c in zip(self.vars, model.obj, strict=True) if c]
        self._cutoff = None
        self.add_rows(model.rows)

    def set_cutoff(self, value: float) -> None:
        """Add (or move) the row ``objective <= value`` (the re-solve loop's incumbent)."""
        if self._cutoff is None:
            self._cutoff = self.model.add_linear_constraint(ub=value, name="cutoff")
            for v, c in self._obj:
                self._cutoff.set_coefficient(v, c)
        else:
            self._cutoff.upper_bound = value

    def _terms(self, r: Row) -> dict:
        terms: dict = {}
        for i, c in zip(r.index.tolist(), r.coef.tolist(), strict=True):
            v = self.vars[i]
            terms[v] = terms.get(v, 0.0) + c
        return terms

    def add_rows(self, rows: list[Row]) -> None:
        for r in rows:
            ct = self.model.add_linear_constraint(lb=r.lo, ub=r.hi)
            for v, c in self._terms(r).items():
                ct.set_coefficient(v, c)

    def solve(
        self, time_limit: float, hint: np.ndarray | None = None, lazy=None, user_cuts=None
    ) -> _Outcome:
        mo = self.mathopt
        params = mo.SolveParameters(
            time_limit=datetime.timedelta(seconds=max(time_limit, 0.01)),
            relative_gap_tolerance=self.rel_gap,
            enable_output=self.verbose,
        )
        if self.solver_type != mo.SolverType.GSCIP and self.threads > 1:
            params.threads = self.threads
        if self.solver_type == mo.SolverType.GSCIP and hint is not None:
            # a warm start is near-optimal already; SCIP's primal heuristics then mostly cost
            # time (200 uniform sites, seed 4: 51 s instead of 77 s)
            params.heuristics = mo.Emphasis.OFF
        model_params = mo.ModelSolveParameters()
        if hint is not None:
            model_params.solution_hints.append(
                mo.SolutionHint(
                    variable_values={v: float(h) for v, h in zip(self.vars, hint, strict=True)}
                )
            )
        kwargs = {}
        if lazy is not None:
            position = {v: i for i, v in enumerate(self.vars)}
            n_vars = len(self.vars)

            def dense(values) -> np.ndarray:
                x = np.zeros(n_vars)
                for v, val in values.items():
                    x[position[v]] = val
                return x

            def callback(data):
                res = mo.CallbackResult()
                if data.solution is None:
                    return res
                if data.event == mo.Event.MIP_SOLUTION:
                    rows, is_lazy = lazy(dense(data.solution)), True
                else:
                    rows, is_lazy = user_cuts(dense(data.solution)), False
                for r in rows:
                    res.generated_constraints.append(
                        mo.GeneratedConstraint(
                            terms=self._terms(r),
                            lower_bound=r.lo,
                            upper_bound=r.hi,
                            is_lazy=is_lazy,
                        )
                    )
                return res

            sparse = mo.SparseVectorFilter(skip_zero_values=True)
            events = {mo.Event.MIP_SOLUTION} | ({mo.Event.MIP_NODE} if user_cuts else set())
            kwargs = dict(
                callback_reg=mo.CallbackRegistration(
                    events=events,
                    add_lazy_constraints=True,
                    add_cuts=user_cuts is not None,
                    mip_solution_filter=sparse,
                    mip_node_filter=sparse,
                ),
                cb=callback,
            )
        result = mo.solve(
            self.model, self.solver_type, params=params, model_params=model_params, **kwargs
        )
        reason = result.termination.reason
        bound = result.termination.objective_bounds.dual_bound
        if reason in (mo.TerminationReason.INFEASIBLE,):
            return _Outcome("infeasible")
        if not result.has_primal_feasible_solution():
            kind = "limit" if reason == mo.TerminationReason.NO_SOLUTION_FOUND else "error"
            return _Outcome(kind, bound=bound)
        values = result.variable_values()
        x = np.array([values[v] for v in self.vars])
        kind = "optimal" if reason == mo.TerminationReason.OPTIMAL else "limit"
        return _Outcome(kind, x, result.objective_value(), bound)


def _backend(model: LinearModel, backend: str, threads: int, rel_gap: float, verbose: bool):
    if backend == "cbc":
        return _Cbc(model, threads, rel_gap, verbose=verbose)
    return _MathOpt(model, backend, threads, rel_gap, verbose=verbose)


def _is_int(v) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool)


# -- the solver --------------------------------------------------------------------------------
@register("milp")
@dataclass
class MilpSolver(BaseSolver):
    """Exact MILP (branch-and-cut on OR-Tools): proves optima or reports a bound and gap.

    Parameters
    ----------
    backend
        ``"scip"`` (default, branch-and-cut with lazy-cut callbacks; fastest here), ``"cbc"`` or
        ``"highs"`` (re-solve loops for lazy cuts).
    formulation
        ``"auto"``, ``"two_index"`` (symmetric costs, one budget for all robots) or
        ``"three_index"`` (Eq. 1, per-robot budgets, small instances). Robots with different
        budgets need ``three_index``.
    threads
        Threads for CBC and HiGHS (SCIP runs single-threaded).
    rel_gap
        Stop when ``(value - bound) / value <= rel_gap``; the result is then ``OPTIMAL``
        within that gap. ``0`` proves optimality.
    warm_start
        Heuristic solver whose solution starts the search and, with CBC and HiGHS, is the
        objective cutoff: ``"auto"`` (default: ``cluster-ls`` if registered, else
        ``cluster-2opt``), any registered heuristic by name (``"cluster-2opt"``,
        ``"greedy"``, ...), or ``None``.
    root_cuts
        Cut rounds on the LP relaxation before branching (0 disables).
    node_cuts
        With SCIP, also separate subtour and budget cuts at fractional branch-and-bound nodes.
    max_vars
        Largest model (number of variables) to build; bigger raises :class:`SolverError`.
    verbose
        Print the backend's log.
    """

    name = "milp"
    description = "exact MILP on OR-Tools (SCIP / CBC / HiGHS): optimum or bound with gap"

    backend: str = "scip"
    formulation: str = "auto"
    threads: int = 1
    rel_gap: float = 0.0
    warm_start: str | None = "auto"
    root_cuts: int = 50
    node_cuts: bool = False
    max_vars: int = 200_000
    verbose: bool = False

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise SolverError(
                f"backend: unknown backend {self.backend!r}; choose from {', '.join(BACKENDS)}"
            )
        if self.formulation not in FORMULATIONS:
            raise SolverError(
                f"formulation: unknown formulation {self.formulation!r}; choose "
                f"from {', '.join(FORMULATIONS)}"
            )
        if not _is_int(self.threads) or self.threads < 1:
            raise SolverError(f"threads: must be an integer >= 1, got {self.threads!r}")
        if (
            isinstance(self.rel_gap, bool)
            or not isinstance(self.rel_gap, int | float)
            or not (0 <= self.rel_gap < 1)
        ):
            raise SolverError(f"rel_gap: must be a number in [0, 1), got {self.rel_gap!r}")
        if self.warm_start is not None and self.warm_start != "auto":
            from . import available

            names = sorted(set(available()) - {self.name})
            if self.warm_start not in names:
                raise SolverError(
                    f"warm_start: must be 'auto', None or a heuristic "
                    f"({', '.join(names)}), got {self.warm_start!r}"
                )
        if not _is_int(self.root_cuts) or self.root_cuts < 0:
            raise SolverError(f"root_cuts: must be an integer >= 0, got {self.root_cuts!r}")
        if not _is_int(self.max_vars) or self.max_vars < 1:
            raise SolverError(f"max_vars: must be an integer >= 1, got {self.max_vars!r}")

    # -- formulation ----------------------------------------------------------------------------
    def build(self, instance: Instance):
        """The formulation this solver would use for ``instance`` (raises on a misfit)."""
        n, m = instance.n_nodes, instance.n_robots
        two_ok = instance.symmetric and np.unique(instance.budgets).size == 1
        name = self.formulation
        if name == "auto":
            name = "two_index" if two_ok else "three_index"
        if name == "two_index":
            if not instance.symmetric:
                raise SolverError(
                    "formulation: two_index needs a symmetric cost matrix; use three_index"
                )
            if np.unique(instance.budgets).size != 1:
                raise SolverError(
                    "formulation: two_index needs one budget for all robots; "
                    "robots with different budgets need three_index"
                )
            size = n * (n + 1) // 2
        else:
            size = n * (n - 1) * m + n
        if size > self.max_vars:
            raise SolverError(
                f"formulation: {name} of {instance.name} needs about {size} "
                f"variables, over the limit max_vars={self.max_vars}"
                + ("; use two_index" if name == "three_index" and two_ok else "")
            )
        return TwoIndex(instance) if name == "two_index" else ThreeIndex(instance)

    # -- solve ----------------------------------------------------------------------------------
    def _solve(self, instance: Instance, ctx: Context) -> Result:
        form = self.build(instance)
        if isinstance(form, TwoIndex) and form.bounded:
            form.tsp_bound = self._tsp_bound(instance, ctx)
        model = form.model
        integral = bool(np.all(instance.cost == np.round(instance.cost)))
        self._integral = integral
        messages: list[str] = []

        incumbent: list[list[int]] | None = None
        best = math.inf
        if self.warm_start is not None:
            incumbent = self._warm_start(instance, ctx, messages)
            if incumbent is not None:
                best = sum(instance.route_cost(r) for r in incumbent)
                ctx.report(best_cost=best, stage="warm start")
        hint = None if incumbent is None else form.encode(incumbent)

        bound = -math.inf
        if form.has_lazy and self.root_cuts:
            bound = max(bound, self._root_cuts(form, ctx))
            ctx.report(bound=bound, stage="root cuts")

        backend = _backend(model, self.backend, self.threads, self.rel_gap, self.verbose)
        # rows added after the build (root cuts) are in model.rows already
        state = {"best": best, "routes": incumbent, "bound": bound}
        timed_out = False
        if backend.callbacks and form.has_lazy:
            timed_out = self._branch_and_cut(form, backend, hint, state, ctx)
        else:
            timed_out = self._resolve_loop(form, backend, hint, state, ctx)
        if state.get("infeasible"):
            return Result(
                None,
                Status.INFEASIBLE,
                message="budget: the MILP proved that no "
                "assignment of sites to robots meets the budgets",
            )

        bound = state["bound"]
        if integral and math.isfinite(bound):
            bound = math.ceil(bound - 1e-6)
        routes, best = state["routes"], state["best"]
        if routes is not None:
            bound = min(bound, best)
        lower = None if not math.isfinite(bound) else float(bound)
        if routes is None:
            status = Status.TIME_LIMIT if timed_out else Status.NO_SOLUTION
            return Result(
                None, status, lower_bound=lower, message="; ".join(messages + ["no solution found"])
            )
        proved = best - bound <= max(self.rel_gap * abs(best), 1e-6 * max(1.0, abs(best)))
        status = Status.OPTIMAL if proved else (Status.TIME_LIMIT if timed_out else Status.FEASIBLE)
        return Result(
            Solution.from_indices(instance, self._robot_order(instance, routes)),
            status,
            lower_bound=lower,
            message="; ".join(messages),
        )

    def _warm_start(self, instance, ctx, messages) -> list[list[int]] | None:
        from . import make

        name = _warm_start_name(self.warm_start)
        if name is None:
            return None
        try:
            heuristic = make(name)
        except SolverError as exc:
            messages.append(f"warm start unavailable: {exc}")
            return None
        left = ctx.time_left()
        limit = None if math.isinf(left) else max(0.1, 0.1 * left)
        if name == "cluster-ls" and instance.n_sites <= 300:
            # under a time limit cluster-ls anneals until the limit; without one it stops by
            # its stall rule, which is better and takes well under a second at this size
            limit = None
        res = heuristic.solve(instance, seed=ctx.seed, time_limit=limit)
        value = f"{res.total_cost:.6g}" if res.solution is not None else "none"
        messages.append(f"warm start {name}: {value}")
        if res.solution is None:
            return None
        return res.solution.index_routes(instance)

    def _tsp_bound(self, instance: Instance, ctx: Context):
        """For :attr:`TwoIndex.tsp_bound`: prove a large site set's tour exceeds the budget.

        Solves the set's single-robot TSP (length metric, no budget) with this solver's
        backend and returns its lower bound (the optimum when proved). Budget cuts on sets too
        large for Held-Karp are what the re-solve loops need on instances where one robot takes
        most sites and the 1-tree bound falls just short of the budget.
        """
        from . import available

        warm = "cluster-ls" if "cluster-ls" in available() else None

        def bound(nodes, limit: float) -> float:
            left = ctx.time_left()
            if left < 0.5:
                return -math.inf
            nodes = np.asarray(nodes, dtype=int)
            coords = None if instance.coords is None else np.asarray(instance.coords)[nodes]
            sub = Instance(
                cost=np.array(instance.length[np.ix_(nodes, nodes)]),
                coords=coords,
                n_robots=1,
                name=f"{instance.name}:tsp{len(nodes) - 1}",
            )
            solver = MilpSolver(
                backend=self.backend,
                threads=self.threads,
                warm_start=warm,
                root_cuts=max(self.root_cuts, 20),
                verbose=False,
            )
            # capped: a timed-out sub-solve still returns a valid (weaker) bound
            res = solver.solve(sub, seed=ctx.seed, time_limit=min(left, _TSP_ORACLE_LIMIT))
            if res.lower_bound is None:
                return -math.inf
            return res.lower_bound - 1e-6 * max(1.0, abs(res.lower_bound))

        return bound

    def _robot_order(self, instance: Instance, routes: list[list[int]]) -> list[list[int]]:
        """Routes in robot order; with equal budgets any order fits."""
        return [list(r) for r in routes]

    def _root_cuts(self, form, ctx: Context) -> float:
        """Cut rounds on the LP relaxation; adds the cuts to ``form.model``; returns its bound."""
        lp = _Cbc(form.model, 1, 0.0, lp=True)
        bound = -math.inf
        for _ in range(self.root_cuts):
            if ctx.time_left() < 1:
                break
            out = lp.solve(self._limit(ctx))
            if out.x is None:
                break
            bound = max(bound, out.value)
            found = form.fractional_cuts(out.x)
            if not found:
                break
            form.model.rows.extend(found)
            lp.add_rows(found)
        return bound

    def _branch_and_cut(self, form, backend, hint, state, ctx: Context) -> bool:
        added: list[Row] = []

        def lazy(x: np.ndarray) -> list[Row]:
            found = form.lazy_cuts(np.rint(x))
            added.extend(found)
            return found

        cut = None
        if self.node_cuts:

            def cut(x: np.ndarray) -> list[Row]:
                return form.fractional_cuts(x, limit=20, min_cut=False)

        out = backend.solve(self._limit(ctx), hint, lazy=lazy, user_cuts=cut)
        if out.kind == "infeasible":
            if state["routes"] is None:
                state["infeasible"] = True
            return False
        state["bound"] = max(state["bound"], out.bound)
        if out.x is not None:
            x = np.rint(out.x)
            if not form.lazy_cuts(x) and out.value < state["best"]:
                state["best"], state["routes"] = out.value, form.routes(x)
        if out.kind == "error":
            raise SolverError(f"backend: {self.backend} stopped with an error")
        return out.kind == "limit"

    def _resolve_loop(self, form, backend, hint, state, ctx: Context) -> bool:
        """Lazy cuts without callbacks: solve, separate, add the cuts, solve again.

        The incumbent (warm start or the best cut-free integral solution of any round) is kept
        across rounds and enters each solve as the row ``objective <= incumbent - delta``, so
        the backend prunes with it from the first node; a round that is infeasible under that
        row proves the incumbent optimal. After each round the LP relaxation with the new cuts
        is re-separated (GLOP), so the next round starts from a stronger model.
        """
        lp = _Cbc(form.model, 1, 0.0, lp=True) if self.root_cuts and form.has_lazy else None
        rounds = 0
        while True:
            if ctx.time_left() <= 0.05:
                return True
            cutoff = self._cutoff(state["best"])
            if math.isfinite(cutoff):
                backend.set_cutoff(cutoff)
            out = backend.solve(self._limit(ctx), hint)
            rounds += 1
            state["rounds"] = rounds
            if out.kind == "infeasible":
                if state["routes"] is None:
                    state["infeasible"] = True
                else:  # nothing better than the incumbent by more than the tolerance
                    state["bound"] = max(state["bound"], state["best"])
                return False
            if out.kind == "error":
                raise SolverError(f"backend: {self.backend} stopped with an error")
            if out.x is None:
                state["bound"] = max(state["bound"], out.bound)
                return True
            x = np.rint(out.x)
            found = form.lazy_cuts(x)
            if not found and out.value < state["best"]:
                state["best"], state["routes"] = out.value, form.routes(x)
                hint = x
            # the round's bound holds for every solution under the cutoff, so with the
            # incumbent it bounds the optimum (the final bound is min(bound, best))
            state["bound"] = max(state["bound"], out.bound)
            if out.kind == "limit":
                return True
            if not found:
                return False
            if self._closed(state):
                return False
            form.model.rows.extend(found)
            backend.add_rows(found)
            if lp is not None:
                lp.add_rows(found)
                more = self._lp_rounds(form, lp, ctx, rounds=5)
                if more:
                    backend.add_rows(more)
            ctx.report(
                bound=state["bound"],
                best_cost=state["best"],
                cuts=len(found),
                round=rounds,
                kinds=sorted({r.name for r in found}),
            )

    def _lp_rounds(self, form, lp, ctx: Context, rounds: int) -> list[Row]:
        """A few separation rounds on the LP relaxation; the cuts go into ``form.model``."""
        added: list[Row] = []
        for _ in range(rounds):
            if ctx.time_left() < 1:
                break
            out = lp.solve(self._limit(ctx))
            if out.x is None:
                break
            found = form.fractional_cuts(out.x)
            if not found:
                break
            form.model.rows.extend(found)
            lp.add_rows(found)
            added.extend(found)
        return added

    def _tolerance(self, best: float) -> float:
        return max(self.rel_gap * abs(best), 1e-6 * max(1.0, abs(best)))

    def _closed(self, state) -> bool:
        return state["best"] - state["bound"] <= self._tolerance(state["best"])

    def _cutoff(self, best: float) -> float:
        """Upper bound on the objective of any solution still worth finding."""
        if not math.isfinite(best):
            return math.inf
        if self._integral:  # integral costs: the next better value is at most best - 1
            return best - 1 + 1e-6
        return best - self._tolerance(best)

    def _limit(self, ctx: Context) -> float:
        left = ctx.time_left()
        return 1e6 if math.isinf(left) else max(left, 0.05)


__all__ = ["MilpSolver"]
