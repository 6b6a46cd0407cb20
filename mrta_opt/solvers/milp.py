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
    Works with every formulation. CBC's time limit counts CPU seconds: on a machine with
    more jobs than cores it is cut to this process's share of a core (:func:`_cpu_share`), so
    that the answer still comes within the limit on the clock.
``highs``
    HiGHS through MathOpt, which ignores callbacks: the same re-solve loop as CBC.

The steps of a solve, each within the time limit:

1. Instances of at most ``dp_sites`` (default 15) sites go to the exact subset DP
   (:mod:`.subset_dp`): a verdict, optimal or infeasible, in well under a second. Up to
   ``dp_hard_sites`` (20) sites, so do those that the MIP proves slowly (the three-index
   model, budgets) when the DP's estimated time fits half the time left (``_DP_SHARE``) and
   its arrays fit 2 GiB: a verdict in at most a few seconds (20 sites x 4 robots alike 6.4 s).
2. A Held-Karp bound (:func:`mrta_opt.bounds.held_karp_bound`, a few hundredths of a second):
   if the robots' budgets together cannot cover it, the answer is infeasible at once.
3. A heuristic solution (``warm_start``, default ``"auto"``: ``cluster-ls`` when registered,
   else ``cluster-2opt``) is given to the backend as a hint and serves as incumbent until the
   MIP finds better. Up to 100 sites it stops by its own stall rule; above, under a time limit,
   it gets half of the limit (nine tenths when the MIP cannot be built in time), so the answer
   is never far behind the heuristic's alone under the same limit.
4. A root loop solves the LP relaxation with GLOP and adds the cuts violated by its fractional
   optimum (subtour, budget and, in the two-index model, blossom cuts; all backends), until
   three rounds close less than 2% of the gap to the incumbent or three quarters of the limit
   have passed. The LP runs over a core of the columns that the formulation names (the
   two-index model: each site's ten nearest edges and the depot's) and prices in the others
   (:class:`_CoreLP`). Only an LP solved to optimality over every column is a bound: a
   simplex stopped by the clock bounds nothing.
5. Reduced-cost fixing: the last root LP's duals, with the bound they prove recomputed from the
   rows (:func:`lagrangian`), fix at zero every variable that no solution better than the
   incumbent can use (:func:`dual_fixing`); the incumbent's own variables stay free. At 200
   sites this leaves about a tenth of the 20,300 edges.
6. The MIP, if building it fits the time left (the backends' model building is not
   interruptible; its time is estimated from GLOP's). Its bound holds for the solutions that
   the fixing left; the others cost at least the fixing's floor, and the smaller of the two is
   the bound reported.

**Proofs are checked against what is in hand.** Every cut is checked against the best
validated solution so far, and every bound against its cost: a cut that excludes a validated
solution, a bound above it, or "infeasible" from a backend while one exists raise
:class:`~mrta_opt.errors.InternalError`, never a reported optimum. A reference that is wrong is
worse than none.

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

Formulations: ``two_index`` (min-sum, symmetric costs, robots alike in costs, sensors and
budget; the strong one), ``three_index`` (Eq. 1 with per-robot costs and budgets, task types,
both objectives, MTZ, any cost matrix; small instances), or ``auto``: ``two_index`` where it
applies, else ``three_index``. Robot-specific costs, task types and the makespan always take
``three_index``; asking for ``two_index`` on them is a :class:`SolverError`. With one robot the
makespan is the total cost: such an instance is solved as its min-sum copy (two-index where it
applies), with the same optimum and bound, unless ``three_index`` is asked for by name.

**The objective** (:attr:`Instance.objective`). Every value this solver compares, bounds and
reports is the objective's: the incumbent is ranked by ``(value, total cost)``, and for the
makespan the bound is :func:`mrta_opt.bounds.makespan_bound` (the farthest round trip, or the
min-sum bound over the robots, whichever is larger), raised by the MIP's dual bound on ``z``.
Infeasibility by budgets (:func:`mrta_opt.bounds.fleet_budget_proof`) is always judged on the
Held-Karp bound of the total. Once the makespan is proven, a second solve holds every route
within it and minimises the total (the tie-break); its message says whether that total is
proven least among the plans of that makespan or only the best found in time. On robots
alike without service times that second solve is the min-sum instance whose budget is the
makespan (the subset DP or the two-index model, from the makespan's plan); otherwise the
three-index model with ``z`` fixed. A makespan not
proven leaves the total unminimised too, and the message says so.

The warm start comes only from a heuristic that declares what the instance requires
(:attr:`~mrta_opt.solvers.BaseSolver.capabilities`; ``"auto"``: the first such of
:data:`WARM_START_PREFERENCE`); otherwise the MIP starts without one.

Measured on mTSPLib eil51 min-max (EXACT_2D, depot node 1; ``make("milp").solve(inst,
seed=0, time_limit=60)`` on ``load_instance(path, robots=m, objective="makespan")``, warm start
ga, the first heuristic of the preference list that declared the makespan at the time):

===  =========  =========  ======================================================
m    makespan   bound      note
===  =========  =========  ======================================================
2    222.733    214.914    sum bound / 2; best known 222.73 (proven by CPLEX)
3    159.572    147.197    sum bound / 3; published interval [150.70, 159.57]
5    118.134    112.071    farthest round trip; published [96.91, 123.96]
7    112.071    112.071    proven by the farthest round trip, no MIP needed
===  =========  =========  ======================================================

The MIP adds nothing to those bounds: the three-index MTZ relaxation of the makespan is far
weaker than the Held-Karp bound over the robots (eil51, m = 3, 600 s: still 147.197). So the
open interval of m = 3 is not closed here; a makespan model with a strong relaxation (two-index
routes with a per-route length, or column generation) would be needed.
"""

from __future__ import annotations

import contextlib
import datetime
import math
import os
import threading
import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..bounds import fleet_budget_proof, held_karp_bound, makespan_bound
from ..errors import InternalError, SolverError
from ..instance import Instance
from ..models import LinearModel, Row, ThreeIndex, TwoIndex
from ..objective import ROBOT_COSTS, TASK_TYPES, Objective
from ..result import Result, Status
from ..search.subsets import (
    DP_MAX_SITES,
    estimated_seconds_for,
    fits_memory,
    load_kernels,
    solve_subsets,
)
from ..solution import Solution
from .base import BaseSolver, Context, capabilities_of, missing_capabilities
from .common import check_int, check_number
from .registry import register

BACKENDS = ("scip", "cbc", "highs")
#: Seconds at most for one exact single-robot TSP that proves a large set needs two robots.
_TSP_ORACLE_LIMIT = 30.0
FORMULATIONS = ("auto", "two_index", "three_index")
#: Up to this many sites the warm start stops by its own stall rule (fast, and the MIP usually
#: proves such instances); above, under a time limit, it gets :data:`_WARM_SHARE` of the limit.
_SMALL_SITES = 300
_WARM_SHARE = 0.5
#: Root cut rounds stop once this share of the time limit has passed, or when the last
#: ``_TAIL_ROUNDS`` rounds raised the bound by less than ``_TAIL_SHARE`` of the gap left.
_ROOT_SHARE = 0.75
#: The subset DP (which no clock can stop) takes an instance under a time limit only if its
#: estimated time is at most this share of the time left: the estimate is of a quiet machine,
#: and with 19-20 sites an overrun is seconds (20 x 4 with robot costs: 30 s against an
#: estimate of 15 s while both cores ran other jobs)
_DP_SHARE = 0.5
_TAIL_ROUNDS = 3
_TAIL_SHARE = 0.02
#: ``"auto"``: the strongest heuristic registered that declares what the instance requires
#: (for min-sum on identical robots ``cluster-ls`` if present, else ``cluster-2opt``; for the
#: other objectives and fleets the first of these that supports them); any other registered
#: heuristic by name (used only if it supports the instance); ``None`` for no warm start.
WARM_START_PREFERENCE = ("cluster-ls", "cluster-2opt", "ga", "greedy")
#: Heuristics whose stall rule stops them well under a second up to :data:`_SMALL_SITES`
#: sites; any other gets its share of a time limit (ga's stall rule takes ~10 s on eil51).
_QUICK_STALL = ("cluster-ls", "cluster-2opt", "greedy")


def _warm_start_name(name: str | None, instance: Instance | None = None) -> str | None:
    """The heuristic a warm start ``name`` means; ``"auto"`` for ``instance``: the first of
    :data:`WARM_START_PREFERENCE` registered that declares what the instance requires."""
    if name != "auto":
        return name
    from . import available, get

    names = available()
    for h in WARM_START_PREFERENCE:
        if h not in names:
            continue
        if instance is None or instance.requirements <= capabilities_of(get(h)):
            return h
    return None


#: What OR-Tools' SCIP event handler prints on every solve with a callback: SCIP rejects the
#: event mask it asks for (variable and row events) and the solve goes on unharmed.
_SCIP_NOISE = ("SCIPcatchEvent does not support variable or row", "gscip_event_handler.cc")


class _OutputFilter:
    """The process-wide redirection behind :func:`_backend_output`.

    File descriptors belong to the process, so concurrent solves (threads of a sweep) share
    one redirection: the first to enter installs it, the last to leave restores fd 1 and 2.
    """

    lock = threading.Lock()
    users = 0
    saved: tuple[int, int] | None = None
    reader: threading.Thread | None = None

    @classmethod
    def enter(cls, verbose: bool) -> bool:
        import sys

        with cls.lock:
            if cls.users:
                cls.users += 1
                return True
            try:
                os.fstat(2)
            except OSError:  # no stderr to filter (e.g. a daemon): leave everything as it is
                return False
            for stream in (sys.stdout, sys.stderr):
                with contextlib.suppress(Exception):
                    stream.flush()
            real_err, real_out = os.dup(2), os.dup(1)
            read_end, write_end = os.pipe()

            def copy() -> None:
                with os.fdopen(read_end, "rb") as pipe:
                    for line in pipe:
                        if not any(n.encode() in line for n in _SCIP_NOISE):
                            os.write(real_err, line)

            cls.reader = threading.Thread(target=copy, daemon=True)
            cls.reader.start()
            os.dup2(write_end, 2)
            os.close(write_end)
            if verbose:
                os.dup2(2, 1)  # the log goes with stderr, through the same filter
            cls.saved, cls.users = (real_out, real_err), 1
            return True

    @classmethod
    def leave(cls) -> None:
        with cls.lock:
            cls.users -= 1
            if cls.users or cls.saved is None:
                return
            real_out, real_err = cls.saved
            os.dup2(real_out, 1)
            os.dup2(real_err, 2)  # closes the pipe's last write end: the reader sees EOF
            if cls.reader is not None:
                cls.reader.join(timeout=5)
            os.close(real_out)
            os.close(real_err)
            cls.saved = cls.reader = None


@contextlib.contextmanager
def _backend_output(verbose: bool):
    """Route a backend's native output while it solves: its log (``verbose``) to stderr, never
    into the summary on stdout, and OR-Tools' two harmless SCIP event-handler lines dropped.

    Works on the file descriptors (the backends are C++): fd 2 goes through a pipe whose reader
    thread copies every other line to the real stderr as it comes. Solves running at the same
    time in other threads share the one redirection (the first one's ``verbose`` decides
    where stdout goes).
    """
    entered = _OutputFilter.enter(verbose)
    try:
        yield
    finally:
        if entered:
            _OutputFilter.leave()


@dataclass
class _Outcome:
    """One backend solve: ``kind`` is optimal / feasible / infeasible / limit / error."""

    kind: str
    x: np.ndarray | None = None
    value: float = math.inf
    bound: float = -math.inf


# -- backends ----------------------------------------------------------------------------------
#: A CBC verdict "infeasible" counts only from a solve that ended before this share of its
#: time limit: CBC stopped by its clock can report infeasible (a known CBC 2.10 bug,
#: or-tools#2480), and CI saw milp with CBC call a 150-site warm start optimal within 4 s
#: whose bound elsewhere is 15% below it. Conservative: a true verdict at the very end is lost.
CBC_TRUSTED_SHARE = 0.9


def _live(model: LinearModel) -> np.ndarray:
    """Which variables rows must mention: all but those fixed at zero (reduced-cost fixing
    fixes most edges of a large model, and rows over them cost time to build)."""
    lb, ub = np.asarray(model.lb, dtype=float), np.asarray(model.ub, dtype=float)
    return (lb != 0) | (ub != 0)


def _add_terms(ct, r: Row, mask: np.ndarray, var) -> None:
    """Add the terms of ``r`` where ``mask`` holds to the pywraplp row ``ct`` (``var[i]`` is the
    solver's variable ``i``)."""
    for i, c in zip(r.index[mask].tolist(), r.coef[mask].tolist(), strict=True):
        v = var[i]
        ct.SetCoefficient(v, ct.GetCoefficient(v) + c)


def _pywraplp_row(solver, r: Row, mask: np.ndarray, var):
    """The pywraplp row of ``r`` over its terms where ``mask`` holds."""
    inf = solver.infinity()
    ct = solver.RowConstraint(
        -inf if r.lo == -np.inf else r.lo, inf if r.hi == np.inf else r.hi, ""
    )
    _add_terms(ct, r, mask, var)
    return ct


def _cpu_share() -> float:
    """The share of a core this process can expect now (1 on a machine with a core to spare).

    CBC's time limit counts the process's CPU seconds, not seconds on the clock: on a machine
    running more jobs than it has cores, a limit of ``t`` takes ``t / share`` on the clock (a
    28-site makespan instance, 2 cores, load 2.97: 19.2 CPU seconds took 29.4 s). The share is
    the cores over the one-minute load average, which counts this process too; ``1`` where
    the system does not tell."""
    try:
        load = os.getloadavg()[0]
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return 1.0
    return 1.0 if load <= cores else max(0.1, cores / load)


class _Cbc:
    """CBC (or GLOP for LPs) through pywraplp; rows can be added between solves."""

    callbacks = False

    def __init__(
        self,
        model: LinearModel,
        rel_gap: float,
        lp: bool = False,
        verbose: bool = False,
    ) -> None:
        from ortools.linear_solver import pywraplp

        self.pywraplp = pywraplp
        self.solver = pywraplp.Solver.CreateSolver("GLOP" if lp else "CBC")
        if self.solver is None:
            raise SolverError("backend: OR-Tools was built without CBC")
        s, self.lp, self.rel_gap, self.verbose = self.solver, lp, rel_gap, verbose
        if verbose:
            s.EnableOutput()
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
        self._live = _live(model)
        self.add_rows(model.rows)

    @property
    def has_cutoff(self) -> bool:
        return self._cutoff is not None

    def set_cutoff(self, value: float) -> None:
        """Add (or move) the row ``objective <= value``: CBC has no cutoff parameter here."""
        value = min(value, self._inf)
        if self._cutoff is None:
            self._cutoff = self.solver.RowConstraint(-self._inf, value, "cutoff")
            for v, c in self._obj:
                self._cutoff.SetCoefficient(v, c)
        else:
            self._cutoff.SetUb(value)

    def add_rows(self, rows: list[Row]) -> None:
        for r in rows:
            _pywraplp_row(self.solver, r, self._live[r.index], self.vars)

    def solve(self, time_limit: float, hint: np.ndarray | None = None) -> _Outcome:
        """One solve. For an LP, only a solve proved optimal carries a bound (its value): the
        primal value of a simplex stopped by its time limit bounds nothing."""
        pl, s = self.pywraplp, self.solver
        if not self.lp:  # CBC's clock is CPU time; GLOP's is the wall clock
            time_limit *= _cpu_share()
        limit_ms = max(1, int(min(time_limit, 1e6) * 1000))
        s.SetTimeLimit(limit_ms)
        params = pl.MPSolverParameters()
        if not self.lp:
            params.SetDoubleParam(params.RELATIVE_MIP_GAP, self.rel_gap)
            if hint is not None:
                s.SetHint(self.vars, [float(v) for v in hint])
        start = time.perf_counter()
        with _backend_output(self.verbose):
            status = s.Solve(params)
        if status == pl.Solver.INFEASIBLE:
            if time.perf_counter() - start >= CBC_TRUSTED_SHARE * limit_ms / 1000:
                # CBC stopped by its clock may say "infeasible" (CBC 2.10, or-tools#2480): with
                # the re-solve loop's cutoff row that would "prove" the incumbent optimal
                return _Outcome("limit", bound=-math.inf)
            return _Outcome("infeasible")
        if status not in (pl.Solver.OPTIMAL, pl.Solver.FEASIBLE):
            bound = -math.inf if self.lp else s.Objective().BestBound()
            return _Outcome("limit" if status == pl.Solver.NOT_SOLVED else "error", bound=bound)
        x = np.array([v.solution_value() for v in self.vars])
        value = s.Objective().Value()
        kind = "optimal" if status == pl.Solver.OPTIMAL else "limit"
        if self.lp:
            bound = value if kind == "optimal" else -math.inf
        else:
            bound = s.Objective().BestBound()
        return _Outcome(kind, x, value, bound)


class _MathOpt:
    """SCIP or HiGHS through MathOpt; SCIP takes lazy cuts in a callback."""

    def __init__(
        self,
        model: LinearModel,
        backend: str,
        rel_gap: float,
        verbose: bool = False,
        sparsify: bool = True,
        restarts: bool = True,
    ) -> None:
        from ortools.math_opt.python import mathopt

        self.mathopt = mathopt
        self.sparsify = sparsify
        self.restarts = restarts
        types = mathopt.SolverType
        self.solver_type = types.GSCIP if backend == "scip" else types.HIGHS
        self.callbacks = backend == "scip"
        self.rel_gap, self.verbose = rel_gap, verbose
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
        self._live = _live(model)
        self._cutoff = None
        self.add_rows(model.rows)

    @property
    def has_cutoff(self) -> bool:
        return self._cutoff is not None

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
        live = self._live[r.index]
        for i, c in zip(r.index[live].tolist(), r.coef[live].tolist(), strict=True):
            v = self.vars[i]
            terms[v] = terms.get(v, 0.0) + c
        return terms

    def add_rows(self, rows: list[Row]) -> None:
        for r in rows:
            ct = self.model.add_linear_constraint(lb=r.lo, ub=r.hi)
            for v, c in self._terms(r).items():
                ct.set_coefficient(v, c)

    def parameters(self, time_limit: float, hint: bool = False):
        """The backend's ``SolveParameters`` for a solve of ``time_limit`` seconds (``hint``:
        with a warm start)."""
        mo = self.mathopt
        params = mo.SolveParameters(
            time_limit=datetime.timedelta(seconds=max(time_limit, 0.01)),
            relative_gap_tolerance=self.rel_gap,
            enable_output=self.verbose,
        )
        if self.solver_type == mo.SolverType.GSCIP and not self.sparsify:
            # SCIP's sparsify presolver cycles without end on some route-cost rows (6 sites,
            # 3 robots, rows cost_k <= 90.5: presolve rounds for ever, no bound)
            params.gscip.int_params["presolving/sparsify/maxrounds"] = 0
        if self.solver_type == mo.SolverType.GSCIP and not self.restarts:
            # after our own root (cut rounds, reduced-cost fixing) SCIP's restarts mostly
            # repeat its presolve and root cut loop (200 uniform sites x 4, seed 2: four runs
            # of the root took 12 of 16 s, for 46 nodes; seeds 0-9 without restarts: median
            # 4.2 s instead of 6.5 s, though seed 4 took 35 s instead of 28-30 s)
            params.gscip.int_params["presolving/maxrestarts"] = 0
        if self.solver_type == mo.SolverType.GSCIP and hint:
            # a warm start is near-optimal already; SCIP's primal heuristics then mostly cost
            # time (200 uniform sites, seed 4: 51 s instead of 77 s)
            params.heuristics = mo.Emphasis.OFF
        return params

    def solve(
        self, time_limit: float, hint: np.ndarray | None = None, lazy=None, user_cuts=None
    ) -> _Outcome:
        mo = self.mathopt
        params = self.parameters(time_limit, hint is not None)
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
        try:
            with _backend_output(self.verbose):
                result = mo.solve(
                    self.model, self.solver_type, params=params, model_params=model_params, **kwargs
                )
        except InternalError:  # raised by our own callback: a proof contradicted
            raise
        except Exception as exc:  # the backend's own failure, e.g. HiGHS "kError [INTERNAL]"
            raise SolverError(f"backend: {self.solver_type.name.lower()} failed: {exc}") from None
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


def lagrangian(model: LinearModel, rows: list[Row], duals: np.ndarray) -> tuple[float, np.ndarray]:
    """The bound that row multipliers ``duals`` prove, and the reduced costs they leave.

    For ``rows`` (``lo <= A x <= hi``) and the bounds ``lb <= x <= ub`` of ``model``, any
    multipliers ``y`` that take a row's lower side only where it is finite (``y > 0``) and its
    upper side only where that is (``y < 0``) give, with the reduced costs ``d = c - A'y``,
    ``c x >= L = sum(y lo or y hi) + sum(d lb or d ub)`` for every ``x`` in the model,
    integral or not. ``y`` is clipped to those signs and everything is recomputed here, so
    the bound does not rest on the LP solver's tolerances: ``y`` may come from any LP, even
    one over some of the columns only.
    """
    y = np.asarray(duals, dtype=float)
    lo = np.array([r.lo for r in rows], dtype=float)
    hi = np.array([r.hi for r in rows], dtype=float)
    y = np.where(((y > 0) & ~np.isfinite(lo)) | ((y < 0) & ~np.isfinite(hi)), 0.0, y)
    term = np.where(y > 0, y * np.where(np.isfinite(lo), lo, 0.0), 0.0) + np.where(
        y < 0, y * np.where(np.isfinite(hi), hi, 0.0), 0.0
    )
    c = np.asarray(model.obj, dtype=float)
    lb, ub = np.asarray(model.lb, dtype=float), np.asarray(model.ub, dtype=float)
    d = c.copy()
    if rows:
        index = np.concatenate([r.index for r in rows])
        weight = np.concatenate([r.coef * y[k] for k, r in enumerate(rows)])
        d -= np.bincount(index, weights=weight, minlength=len(c))
    with np.errstate(invalid="ignore"):  # 0 * inf where a reduced cost is zero
        at = np.where(d > 0, d * lb, np.where(d < 0, d * ub, 0.0))
    return float(term.sum() + at.sum()), d


def dual_fixing(
    model: LinearModel,
    rows: list[Row],
    duals: np.ndarray,
    cutoff: float,
    keep: np.ndarray | None = None,
) -> tuple[float, np.ndarray, float]:
    """Reduced-cost fixing with the bound of :func:`lagrangian`.

    An integer variable with ``lb = 0`` and reduced cost ``d_j > 0`` adds at least ``d_j`` to
    the bound ``L`` once it is 1, so every solution using it costs ``L + d_j`` or more: where
    that exceeds ``cutoff`` it can be fixed at zero, unless ``keep`` (a mask) says otherwise
    (the incumbent's variables, which must stay in the model it is a solution of). Returns
    ``(L, fixed, floor)``, ``floor`` the least cost of a solution using a fixed variable
    (``inf`` when none is).
    """
    bound, d = lagrangian(model, rows, duals)
    if not math.isfinite(bound) or not math.isfinite(cutoff):
        return bound, np.zeros(0, dtype=int), math.inf
    lb, ub = np.asarray(model.lb, dtype=float), np.asarray(model.ub, dtype=float)
    free = np.asarray(model.integer, dtype=bool) & (lb == 0) & (ub > 0)
    if keep is not None:
        free &= ~keep
    margin = 1e-7 * (1.0 + abs(cutoff))
    fixed = np.flatnonzero(free & (bound + d > cutoff + margin))
    floor = float((bound + d[fixed]).min()) if fixed.size else math.inf
    return bound, fixed, floor


class _CoreLP:
    """GLOP on a core of the columns, priced against all of them (column generation).

    :meth:`solve` solves the LP over the core, prices every other column with the duals
    (:func:`lagrangian`), adds those of negative reduced cost and solves again, until none is
    left: the point is then optimal for the whole LP, and its bound is the duals' own bound
    over all columns. A large edge model (20,000 columns at 200 sites) solves on a tenth of
    them in a fraction of the time.
    """

    def __init__(self, model: LinearModel, core: np.ndarray) -> None:
        from ortools.linear_solver import pywraplp

        self.pywraplp = pywraplp
        self.model = model
        self.solver = pywraplp.Solver.CreateSolver("GLOP")
        self.rows: list[Row] = []
        self._cts: list = []
        self.cols: dict[int, object] = {}
        self._lb = np.asarray(model.lb, dtype=float)
        self._ub = np.asarray(model.ub, dtype=float)
        self._obj = self.solver.Objective()
        self._obj.SetMinimization()
        self.active = np.zeros(model.n_vars, dtype=bool)
        self._add_columns(np.asarray(core, dtype=int))
        self.add_rows(model.rows)

    def _add_columns(self, cols: np.ndarray) -> None:
        cols = cols[~self.active[cols] & (self._ub[cols] > self._lb[cols])]
        if not cols.size:
            return
        new = {}
        for j in cols.tolist():
            v = self.solver.NumVar(float(self._lb[j]), float(self._ub[j]), "")
            self._obj.SetCoefficient(v, float(self.model.obj[j]))
            new[j] = v
        self.cols.update(new)
        fresh = np.zeros(len(self.active), dtype=bool)
        fresh[cols] = True
        self.active |= fresh
        for r, ct in zip(self.rows, self._cts, strict=True):
            _add_terms(ct, r, fresh[r.index], new)

    def add_rows(self, rows: list[Row]) -> None:
        for r in rows:
            self._cts.append(_pywraplp_row(self.solver, r, self.active[r.index], self.cols))
            self.rows.append(r)

    def duals(self) -> np.ndarray:
        """The last LP solve's dual value of each row, in the order the rows were added."""
        return np.array([ct.dual_value() for ct in self._cts])

    def solve(self, time_limit: float) -> _Outcome:
        """The LP over all columns: optimal (with the duals' bound) or ``limit``."""
        pl, s = self.pywraplp, self.solver
        deadline = time.perf_counter() + time_limit
        while True:
            left = deadline - time.perf_counter()
            if left <= 0:
                return _Outcome("limit")
            s.SetTimeLimit(max(1, int(min(left, 1e6) * 1000)))
            if s.Solve() != pl.Solver.OPTIMAL:
                return _Outcome("limit")
            bound, d = lagrangian(self.model, self.rows, self.duals())
            enter = np.flatnonzero(~self.active & (d < -1e-9) & (self._ub > self._lb))
            if not enter.size:
                break
            self._add_columns(enter[np.argsort(d[enter])][:500])
        x = np.zeros(len(self.active))
        for j, v in self.cols.items():
            x[j] = v.solution_value()
        value = float(np.dot(self.model.obj, x))
        if not math.isfinite(bound):
            # a variable without an upper bound whose reduced cost GLOP left a hair below zero
            # (the makespan z): the duals prove nothing, the LP's optimum over all columns does
            bound = value
        return _Outcome("optimal", x, value, bound)


def _backend(
    model: LinearModel,
    backend: str,
    rel_gap: float,
    verbose: bool,
    sparsify: bool = True,
    restarts: bool = True,
):
    """The backend's model; ``sparsify=False`` turns SCIP's sparsify presolver off (the
    models of robot costs, task types and the makespan, where it was seen to cycle);
    ``restarts=False`` SCIP's restarts (for a model whose root our cut rounds have done)."""
    if backend == "cbc":
        return _Cbc(model, rel_gap, verbose=verbose)
    return _MathOpt(model, backend, rel_gap, verbose=verbose, sparsify=sparsify, restarts=restarts)


def _is_makespan(instance: Instance) -> bool:
    return instance.objective is Objective.MAKESPAN


def _one_robot_as_sum(instance: Instance, formulation: str) -> Instance:
    """With one robot its route is the whole plan and the makespan is the total cost: the
    min-sum copy of a one-robot makespan instance (which the two-index model can take), else
    ``instance`` itself. ``formulation="three_index"`` keeps the makespan model asked for."""
    if _is_makespan(instance) and instance.n_robots == 1 and formulation != "three_index":
        return instance.with_objective(Objective.SUM)
    return instance


def _capped_sum(instance: Instance, cap: float) -> Instance | None:
    """The makespan's tie-break as a min-sum instance: ``instance`` with every budget at most
    ``cap``, where a budget bounds a route's cost (no service times) and the copy fits the
    two-index model; else ``None``."""
    if instance.service_times.any():
        return None
    budgets = np.minimum(instance.budgets, cap)
    capped = instance.replace(objective=Objective.SUM, budgets=budgets)
    return capped if _fits_two_index(capped) else None


def _within_makespan(instance: Instance, routes: list[list[int]], value: float) -> bool:
    """Whether a tie-break's ``routes`` keep every route within the makespan ``value`` and
    pass the validator."""
    from ..solution import problems

    costs = instance.route_costs(routes)
    if max(costs, default=0.0) > value + 1e-9 * max(1.0, abs(value)):
        return False
    return not problems(instance, Solution.from_indices(instance, routes))


def _tie_break_note(total: float, proven: bool, bound: float, why: str, how: str = "") -> str:
    """The message of the makespan's tie-break: whether ``total`` is proven least."""
    head = f"makespan proven; total cost {total:.6g}"
    if proven:
        return f"{head} proven least among plans of that makespan{how}"
    said = "" if not math.isfinite(bound) else f" (bound {bound:.6g})"
    return f"{head} not proven least among plans of that makespan{said}: {why}{how}"


def _needs(instance: Instance) -> str:
    return ", ".join(sorted(instance.requirements))


def _beyond_two_index(instance: Instance) -> str:
    """What of ``instance`` the two-index model cannot express (``""``: nothing)."""
    what = []
    if instance.objective is not Objective.SUM:
        what.append(f"the {instance.objective.value} objective")
    if instance.robot_specific:
        what.append("robot-specific costs")
    if instance.has_task_types:
        what.append("task types")
    return " and ".join(what)


def _fits_two_index(instance: Instance) -> bool:
    """Whether the two-index model can take ``instance`` (what ``formulation="auto"`` asks)."""
    return (
        not _beyond_two_index(instance)
        and instance.symmetric
        and np.unique(instance.budgets).size == 1
    )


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
        ``"auto"``, ``"two_index"`` (min-sum, symmetric costs, robots alike in costs, sensors
        and budget) or ``"three_index"`` (Eq. 1: per-robot costs and budgets, task types, both
        objectives; small instances). Anything but min-sum on robots alike needs
        ``three_index``.
    threads
        ``1``, the only value: every backend runs on one thread in OR-Tools' build (CBC is
        built without threads, HiGHS takes a thread count only for the whole process, SCIP is
        serial). A larger value is refused rather than ignored.
    rel_gap
        Stop when ``(value - bound) / value <= rel_gap``; the result is then ``OPTIMAL``
        within that gap. ``0`` proves optimality.
    warm_start
        Heuristic solver whose solution starts the search and, with CBC and HiGHS, is the
        objective cutoff: ``"auto"`` (default: ``cluster-ls`` if registered, else
        ``cluster-2opt``), any registered heuristic by name (``"cluster-2opt"``,
        ``"greedy"``, ...), or ``None``.
    root_cuts
        Cut rounds on the LP relaxation before branching, and then reduced-cost fixing
        (0 disables both).
    node_cuts
        With SCIP, also separate subtour and budget cuts at fractional branch-and-bound nodes.
    max_vars
        Largest model (number of variables) to build; for a bigger one the answer is the warm
        start's solution with the Held-Karp bound (without a warm start, a
        :class:`SolverError`).
    dp_sites
        Instances of at most this many sites are solved by the exact subset DP
        (:mod:`~mrta_opt.solvers.subset_dp`) instead of a MILP: a verdict, optimal or
        infeasible, in well under a second however tight the budgets (at most 20; 0 always
        builds the MILP).
    dp_hard_sites
        Up to this many sites (at most 20) the DP also takes the instances that the MIP proves
        slowly, when its estimated time fits half the time left: those of the three-index model
        (makespan, robot-specific costs, task types, asymmetric costs, budgets per robot) and
        those with a budget. On 60 random instances of 14-18 sites (the draws of
        ``benchmarks/crosscheck_exact.py``) the DP gave every verdict in at most 5 s, where
        SCIP ended 23 of them at a 20 s limit; without a budget the two-index MIP is the
        faster (18 sites x 4 robots: 0.2 s against 3.8 s). ``dp_sites=0`` turns the DP off
        altogether.
    verbose
        Print the backend's log (on stderr, never into the summary on stdout).
    """

    description = "exact MILP on OR-Tools (SCIP / CBC / HiGHS): optimum or bound with gap"
    capabilities: ClassVar[frozenset[str]] = frozenset(
        {Objective.SUM.value, Objective.MAKESPAN.value, ROBOT_COSTS, TASK_TYPES}
    )

    backend: str = "scip"
    formulation: str = "auto"
    threads: int = 1
    rel_gap: float = 0.0
    warm_start: str | None = "auto"
    root_cuts: int = 50
    node_cuts: bool = False
    max_vars: int = 200_000
    dp_sites: int = 15
    dp_hard_sites: int = DP_MAX_SITES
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
        check_int("threads", self.threads, 1)
        if self.threads > 1:
            # CBC's "-threads 2" is an unknown command there ("No match for threads", on
            # stdout); HiGHS: "threads not supported for HiGHS solver, this must be set using
            # globals"
            raise SolverError(
                f"threads: every backend here runs on one thread (OR-Tools' CBC is built "
                f"without threads, its HiGHS takes a thread count only for the whole process, "
                f"SCIP is serial), got {self.threads}"
            )
        check_number("rel_gap", self.rel_gap, 0, below=1)
        if self.warm_start is not None and self.warm_start != "auto":
            from . import available

            names = sorted(set(available()) - {self.name})
            if self.warm_start not in names:
                raise SolverError(
                    f"warm_start: must be 'auto', None or a heuristic "
                    f"({', '.join(names)}), got {self.warm_start!r}"
                )
        check_int("root_cuts", self.root_cuts, 0)
        check_int("max_vars", self.max_vars, 1)
        check_int("dp_sites", self.dp_sites, 0, DP_MAX_SITES)
        check_int("dp_hard_sites", self.dp_hard_sites, 0, DP_MAX_SITES)

    def prepare(self) -> None:
        """OR-Tools' backends, the subset DP's kernels and the warm start's own loading."""
        from ortools.linear_solver import pywraplp  # noqa: F401
        from ortools.math_opt.python import mathopt  # noqa: F401

        load_kernels()
        name = _warm_start_name(self.warm_start)
        if name is not None:
            from . import make

            try:
                heuristic = make(name)
            except SolverError:
                return  # said in the result's message when the solve asks for it
            prepare = getattr(heuristic, "prepare", None)
            if prepare is not None:
                prepare()

    def prepare_for(self, instance: Instance) -> None:
        """:meth:`prepare`, plus what the warm start needs for ``instance`` (its compiled
        variant for a makespan or typed instance), so that the heuristic's loading is not
        charged to this solve's clock either."""
        self.prepare()
        name = _warm_start_name(self.warm_start, instance)
        if name is None:
            return
        from . import make

        try:
            heuristic = make(name)
        except SolverError:
            return
        prepare_for = getattr(heuristic, "prepare_for", None)
        if prepare_for is not None and not missing_capabilities(heuristic, instance):
            prepare_for(instance)

    # -- formulation ----------------------------------------------------------------------------
    def build(self, instance: Instance):
        """The formulation this solver would use for ``instance`` (raises on a misfit)."""
        instance = _one_robot_as_sum(instance, self.formulation)
        n, m = instance.n_nodes, instance.n_robots
        beyond = _beyond_two_index(instance)
        two_ok = _fits_two_index(instance)
        name = self.formulation
        if name == "auto":
            name = "two_index" if two_ok else "three_index"
        if name == "two_index":
            if beyond:
                raise SolverError(
                    f"formulation: two_index models min-sum on identical robots; {beyond} "
                    "need three_index (or formulation='auto')"
                )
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
            size = n * (n - 1) * m + n + (instance.objective is Objective.MAKESPAN)
        if size > self.max_vars:
            raise SolverError(
                f"formulation: {name} of {instance.name} needs about {size} "
                f"variables, over the limit max_vars={self.max_vars}"
                + ("; use two_index" if name == "three_index" and two_ok else "")
            )
        return TwoIndex(instance) if name == "two_index" else ThreeIndex(instance)

    # -- solve ----------------------------------------------------------------------------------
    def _solve(self, instance: Instance, ctx: Context) -> Result:
        return self._solve_with(instance, ctx)

    def _solve_with(
        self, instance: Instance, ctx: Context, start: list[list[int]] | None = None
    ) -> Result:
        """The solve; ``start``: a plan of ``instance`` (matrix indices) to start from
        instead of the warm-start heuristic's (the makespan's tie-break passes its plan)."""
        as_sum = _one_robot_as_sum(instance, self.formulation)
        if as_sum is not instance:
            # the same optimum and bound; the three-index MTZ model of the makespan would not
            # prove a 34-site tour in 20 s, the two-index model does in a fraction of a second
            result = self._solve(as_sum, ctx)
            said = "one robot: its makespan is its total cost, solved as min-sum"
            result.message = "; ".join(m for m in (said, result.message) if m)
            return result
        dp_s = max(_DP_SHARE * ctx.time_left(), 0.5)  # seconds the DP may be expected to take
        if self._by_dp(instance) and estimated_seconds_for(instance) <= dp_s:
            return self._solve_dp(instance)
        makespan = instance.objective is Objective.MAKESPAN
        try:
            form = self.build(instance)
        except SolverError as exc:
            if _warm_start_name(self.warm_start, instance) is None or "max_vars" not in str(exc):
                raise
            form, too_large = None, str(exc)
        # per-solve state (the solver object may be reused)
        self._instance, self._lp_build_s, self._margin = instance, None, 0.05
        self._root_duals, self._floor = None, math.inf
        self._x_best, self._best_value = None, math.inf
        costs = instance.cost_classes if instance.robot_specific else instance.cost
        self._integral = bool(np.all(costs == np.round(costs)))
        messages: list[str] = []

        # a cheap bound first: it answers an impossible fleet at once (budgets that cannot
        # cover it) and is the bound of a run whose LP does not finish in time
        hk_time = 1.0 if ctx.time_limit is None else max(0.02, min(1.0, 0.05 * ctx.time_left()))
        bound = held_karp_bound(instance, time_limit=hk_time)  # on the total cost
        proof = fleet_budget_proof(instance, bound)
        if proof:
            return Result(None, Status.INFEASIBLE, message=proof)
        source = "Held-Karp"
        if makespan:  # from here on, bounds and values are about the longest route
            bound, source = makespan_bound(instance, time_limit=hk_time), "makespan"
            if isinstance(form, ThreeIndex):
                form.raise_makespan_bound(bound)
        ctx.report(bound=bound, stage=f"{source} bound")
        if form is None:
            return self._without_model(instance, ctx, bound, too_large)

        incumbent: list[list[int]] | None = None
        best = total = math.inf
        if start is not None:
            incumbent = [list(r) for r in start]
        elif self.warm_start is not None:
            # a model that cannot be built and solved in time leaves the clock to the warm start
            share = _WARM_SHARE
            if (
                ctx.time_limit is not None
                and 2 * self._build_estimate(form) > 0.4 * ctx.time_left()
            ):
                share = 0.9
            incumbent = self._warm_start(instance, ctx, messages, share)
        if incumbent is not None:
            costs = instance.route_costs(incumbent)
            total = sum(costs)
            best = total if not makespan else max(costs, default=0.0)
            self._check_bound(bound, best, source)
            ctx.report(best_cost=best, stage="warm start")
        hint = None if incumbent is None else form.encode(incumbent)
        self._x_best, self._best_value = hint, best

        if isinstance(form, TwoIndex) and form.bounded:
            form.tsp_bound = self._tsp_bound(instance, ctx)
        model = form.model
        rooted = form.has_lazy and self.root_cuts and self._root_fits(form, ctx)
        if rooted:
            root = self._root_cuts(form, hint, ctx)
            self._check_bound(root, best, "root LP")
            if root > bound:
                bound, source = root, "root LP"
            proof = fleet_budget_proof(instance, bound)
            if proof:
                return Result(None, Status.INFEASIBLE, message=proof)
            ctx.report(bound=bound, stage="root cuts")
            if not makespan and math.isfinite(best) and self._root_duals is not None:
                fixed = self._fix_by_duals(form, hint, best, ctx)
                if fixed > bound:
                    bound, source = fixed, "root LP"

        state = {"best": best, "total": total, "routes": incumbent, "bound": bound}
        # building the backend's model is not interruptible: start only if it fits the time
        build = self._build_estimate(form)
        # a bound that proves the warm start optimal already needs no MIP: for the makespan
        # the farthest round trip often does (eil51 with 7 robots), for the total Held-Karp's
        # can (16 sites x 4 robots, budgets per robot: the three-index MIP ran its 10 s)
        settled = self._proves(best, bound)
        timed_out = not settled and ctx.time_left() < 1.5 * build + 0.1
        if timed_out and ctx.time_left() > 0.05:
            messages.append(
                f"no time left for the MIP (building it takes about {build:.2g} s here)"
            )
        if settled:
            messages.append(f"the {source} bound proves the warm start optimal")
        elif not timed_out:
            self._margin = max(0.05, 0.5 * build)
            backend = _backend(
                model,
                self.backend,
                self.rel_gap,
                self.verbose,
                sparsify=not _beyond_two_index(instance),
                restarts=not rooted,
            )
            # rows added after the build (root cuts) are in model.rows already
            if backend.callbacks and form.has_lazy:
                timed_out = self._branch_and_cut(form, backend, hint, state, ctx)
            else:
                timed_out = self._resolve_loop(form, backend, state, ctx)
        if state.get("infeasible"):
            return Result(
                None,
                Status.INFEASIBLE,
                message="budget: the MILP proved that no "
                "assignment of sites to robots meets the budgets",
            )

        bound = state["bound"]
        if self._integral and math.isfinite(bound):
            bound = math.ceil(bound - 1e-6)
        routes, best = state["routes"], state["best"]
        self._check_bound(bound, best, "final")
        lower = None if not math.isfinite(bound) else float(bound)
        if routes is None:
            proof = fleet_budget_proof(instance, bound)
            if proof:
                return Result(None, Status.INFEASIBLE, lower_bound=lower, message=proof)
            status = Status.TIME_LIMIT if timed_out else Status.NO_SOLUTION
            return Result(
                None, status, lower_bound=lower, message="; ".join(messages + ["no solution found"])
            )
        proved = self._proves(best, bound)
        if makespan:
            if proved and isinstance(form, ThreeIndex):
                routes = self._tie_break(form, routes, best, messages, ctx)
            elif not proved:
                messages.append("makespan not proven; its total cost is not minimised either")
        status = Status.OPTIMAL if proved else (Status.TIME_LIMIT if timed_out else Status.FEASIBLE)
        return Result(
            Solution.from_indices(instance, self._robot_order(instance, routes)),
            status,
            lower_bound=min(lower, best) if lower is not None else None,
            message="; ".join(messages),
        )

    def _without_model(self, instance: Instance, ctx: Context, bound: float, why: str) -> Result:
        """A model too large to build: the warm start's solution with the Held-Karp bound."""
        messages = [why.replace("formulation: ", "") + ": solution from the warm start"]
        limit = None if ctx.time_limit is None else max(0.01, 0.9 * ctx.time_left())
        name = _warm_start_name(self.warm_start, instance)
        from . import make

        res = make(name).solve(instance, seed=ctx.seed, time_limit=limit)
        messages.append(f"warm start {name}: {res.status.value}")
        if res.solution is None:
            return Result(None, Status.NO_SOLUTION, lower_bound=bound, message="; ".join(messages))
        makespan = _is_makespan(instance)
        value = res.objective_value if makespan else res.solution.total_cost
        self._check_bound(bound, value, "makespan" if makespan else "Held-Karp")
        status = Status.TIME_LIMIT if res.status is Status.TIME_LIMIT else Status.FEASIBLE
        return Result(
            res.solution,
            status,
            lower_bound=min(bound, value),
            message="; ".join(messages),
        )

    def _by_dp(self, instance: Instance) -> bool:
        """Whether the subset DP takes ``instance`` (its time estimate aside): up to
        ``dp_sites`` sites; up to ``dp_hard_sites`` those the MIP proves slowly, the
        three-index model's and those with a budget; only if its arrays fit
        :data:`~mrta_opt.search.subsets.DP_MAX_BYTES`."""
        n = instance.n_sites
        if not self.dp_sites or n > max(self.dp_sites, self.dp_hard_sites):
            return False
        if not fits_memory(instance):
            return False
        return n <= self.dp_sites or instance.budgeted or not _fits_two_index(instance)

    def _solve_dp(self, instance: Instance) -> Result:
        """Small instances: the exact subset DP (:mod:`.subset_dp`), a verdict in well under 1 s
        up to 15 sites and in a few seconds at 18 to 20."""
        value, routes = solve_subsets(instance)
        n = instance.n_sites
        why = (
            f"{n} sites <= dp_sites"
            if n <= self.dp_sites
            else f"{n} sites <= dp_hard_sites, which the MIP proves slowly"
        )
        if routes is None:
            return Result(
                None,
                Status.INFEASIBLE,
                message=f"budget: the subset DP ({why}) proved that no assignment of sites to "
                "robots meets the budgets",
            )
        return Result(
            Solution.from_indices(instance, routes),
            Status.OPTIMAL,
            lower_bound=value,
            message=f"solved exactly by the subset DP ({why})",
        )

    def _check_bound(self, bound: float, best: float, source: str) -> None:
        """Raise :class:`InternalError` when a proven bound exceeds a validated solution's cost."""
        if math.isfinite(best) and bound > best + 1e-6 * max(1.0, abs(best)):
            name = getattr(self, "_instance", None)
            raise InternalError(
                f"milp: the {source} bound {bound:.10g} exceeds the cost {best:.10g} of a "
                f"validated solution of {getattr(name, 'name', '?')}: a cut or bound is invalid"
            )

    def _warm_start(self, instance, ctx, messages, share: float) -> list[list[int]] | None:
        from . import make

        name = _warm_start_name(self.warm_start, instance)
        if name is None:
            if self.warm_start is not None and instance.requirements != {Objective.SUM.value}:
                messages.append(
                    "no warm start: no heuristic of "
                    f"{', '.join(WARM_START_PREFERENCE)} supports {_needs(instance)}"
                )
            return None
        try:
            heuristic = make(name)
        except SolverError as exc:
            messages.append(f"warm start unavailable: {exc}")
            return None
        missing = missing_capabilities(heuristic, instance)
        if missing:
            messages.append(f"no warm start: {name} does not support {', '.join(missing)}")
            return None
        left = ctx.time_left()
        if math.isinf(left):
            # without a limit cluster-ls stops by its stall rule: well under a second up to 300
            # sites; above, a tenth of nothing is still nothing, so it runs by its own rule too
            limit = None
        elif instance.n_sites <= _SMALL_SITES and left >= 1.0 and name in _QUICK_STALL:
            # the MIP is likely to prove such instances: a quick start by the stall rule
            limit = None
        else:
            # a MIP that may not finish in time keeps the warm start's answer: give the
            # heuristic a fair share of the limit (cluster-ls anneals until its limit)
            limit = max(0.01, share * left)
        res = heuristic.solve(instance, seed=ctx.seed, time_limit=limit)
        if res.solution is None:
            value = "none"
        elif _is_makespan(instance):
            value = f"makespan {res.objective_value:.6g}, total {res.total_cost:.6g}"
        else:
            value = f"{res.total_cost:.6g}"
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
                # the shortest-path metric: a route may pass through sites outside the set
                cost=np.array(instance.shortest_lengths[np.ix_(nodes, nodes)]),
                coords=coords,
                n_robots=1,
                name=f"{instance.name}:tsp{len(nodes) - 1}",
            )
            solver = MilpSolver(
                backend=self.backend,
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

    def _tie_break(self, form: ThreeIndex, routes, value: float, messages, ctx) -> list:
        """The makespan's tie-break, a second phase: with the longest route held at the proven
        optimum ``value`` (``z <= value``), minimise the total cost. Returns the routes to
        report (``routes`` unless a cheaper plan of the same makespan was found) and says in
        ``messages`` whether their total is proven least among the plans of that makespan."""
        inst = self._instance
        total = sum(inst.route_costs(routes))
        if ctx.time_left() < 0.2:
            messages.append("makespan proven; its total cost is not minimised (no time left)")
            return routes
        # integral costs: no makespan lies between value and value + 1
        slack = 0.5 if self._integral else 1e-9 * max(1.0, abs(value))
        capped = _capped_sum(inst, value + slack) if self.formulation == "auto" else None
        if capped is not None:
            return self._tie_break_as_sum(capped, inst, routes, value, messages, ctx)
        model = form.tie_break_model(value + slack)
        backend = _backend(model, self.backend, self.rel_gap, self.verbose, sparsify=False)
        # a hint only where it is safe (HiGHS can fail on one, CBC ignores it)
        hint = None
        if self.backend == "scip":
            hint = form.encode(routes)
            hint[form.z] = model.lb[form.z]  # z is fixed to the cap in this model
        out = backend.solve(self._limit(ctx), hint)
        if out.kind == "infeasible":
            raise InternalError(
                f"milp: {self.backend} says no plan of makespan {value:.10g} exists, but a "
                f"validated one does, on {inst.name}: the model is invalid"
            )
        if out.kind == "error":
            raise SolverError(f"backend: {self.backend} stopped with an error")
        proven = out.kind == "optimal"
        if out.x is not None:
            found = form.routes(np.rint(out.x))
            if _within_makespan(inst, found, value):
                if sum(inst.route_costs(found)) < total:
                    routes, total = found, sum(inst.route_costs(found))
            else:  # outside the backend's tolerances: keep what was proven
                proven = False
        why = "time limit" if out.kind == "limit" else "the backend's plan broke tolerances"
        messages.append(_tie_break_note(total, proven, out.bound, why))
        return routes

    def _tie_break_as_sum(
        self, capped: Instance, inst: Instance, routes, value: float, messages, ctx
    ) -> list:
        """The tie-break on robots alike without service times: the min-sum instance whose
        budget holds every route within the makespan (:func:`_capped_sum`), solved from
        ``routes`` by this solver's min-sum path (the subset DP or the two-index model). The
        three-index tie-break did not prove 12 sites x 4 robots in 60 s (a bound 28% short)."""
        total = sum(inst.route_costs(routes))
        # the same clock, but quiet: its values are totals, the solve's progress is makespans
        quiet = Context(seed=ctx.seed, time_limit=ctx.time_limit, start=ctx.start)
        result = self._solve_with(capped, quiet, start=routes)
        self._instance = inst
        if result.status is Status.INFEASIBLE:
            raise InternalError(
                f"milp: no plan within the makespan {value:.10g} was found possible, but a "
                f"validated one exists, on {inst.name}: a bound or model is invalid"
            )
        if result.solution is not None:
            found = result.solution.index_routes(capped)
            cost = sum(inst.route_costs(found))
            if cost < total and _within_makespan(inst, found, value):
                routes, total = found, cost
        proven = result.status is Status.OPTIMAL
        bound = math.inf if result.lower_bound is None else result.lower_bound
        why = "time limit" if result.status is Status.TIME_LIMIT else result.status.value
        messages.append(
            _tie_break_note(total, proven, bound, why, " (min-sum within the makespan)")
        )
        return routes

    def _robot_order(self, instance: Instance, routes: list[list[int]]) -> list[list[int]]:
        """Routes in robot order; with equal budgets any order fits."""
        return [list(r) for r in routes]

    def _root_cuts(self, form, hint, ctx: Context) -> float:
        """Cut rounds on the LP relaxation; adds the cuts to ``form.model``; returns its bound."""
        t0 = ctx.elapsed()
        core = getattr(form, "core", None)
        live = np.flatnonzero(_live(form.model))
        cols = live
        if core is not None:  # the formulation's core and the warm start's variables
            cols = np.union1d(core(), [] if hint is None else np.flatnonzero(hint > 0.5))
        lp = _CoreLP(form.model, cols.astype(int))
        self._lp_build_s = (ctx.elapsed() - t0) * len(live) / max(len(cols), 1)
        bound = -math.inf
        stop = math.inf if ctx.time_limit is None else _ROOT_SHARE * ctx.time_limit
        history: list[float] = []
        for _ in range(self.root_cuts):
            left = stop - ctx.elapsed()
            if left < 0.05:
                break
            out = lp.solve(min(left, self._limit(ctx)))
            if out.kind != "optimal":  # stopped by the clock: neither a bound nor a point to cut
                break
            bound = max(bound, out.bound)
            history.append(bound)
            self._root_duals = (lp.duals(), list(lp.rows))  # for reduced-cost fixing
            if len(history) > _TAIL_ROUNDS:
                # tailing off: the last rounds closed too little of the gap left to branch on
                gap = self._best_value - bound
                if not math.isfinite(gap):
                    gap = 1e-3 * abs(bound)
                if history[-1] - history[-1 - _TAIL_ROUNDS] < _TAIL_SHARE * gap:
                    break
            found = self._valid(form.fractional_cuts(out.x))
            if not found:
                break
            form.model.rows.extend(found)
            lp.add_rows(found)
        return bound

    def _fix_by_duals(self, form, hint, best: float, ctx: Context) -> float:
        """Fix at zero the variables that the root LP's duals price out of every solution
        better than ``best`` (:func:`dual_fixing`); returns the duals' own bound."""
        duals, rows = self._root_duals
        keep = None if hint is None else hint > 0.5
        bound, fixed, floor = dual_fixing(form.model, rows, duals, self._cutoff(best), keep)
        self._check_bound(bound, best, "root duals")
        for v in fixed.tolist():
            form.model.ub[v] = 0.0
        self._floor = floor
        ctx.report(bound=bound, fixed=int(fixed.size), stage="reduced-cost fixing")
        return bound

    def _branch_and_cut(self, form, backend, hint, state, ctx: Context) -> bool:
        def lazy(x: np.ndarray) -> list[Row]:
            return self._valid(form.lazy_cuts(np.rint(x)))

        cut = None
        if self.node_cuts:

            def cut(x: np.ndarray) -> list[Row]:
                return self._valid(form.fractional_cuts(x, limit=20, min_cut=False))

        out = backend.solve(self._limit(ctx), hint, lazy=lazy, user_cuts=cut)
        if out.kind == "infeasible":
            if state["routes"] is not None:
                raise InternalError(
                    f"milp: {self.backend} says infeasible, but a validated solution of cost "
                    f"{state['best']:.10g} exists: a cut or bound is invalid"
                )
            state["infeasible"] = True
            return False
        if out.x is not None:
            x = np.rint(out.x)
            if not form.lazy_cuts(x):
                self._take(state, form, x)
        self._check_bound(out.bound, state["best"], f"{self.backend} dual")
        # the backend bounds the solutions left by reduced-cost fixing; the others cost at
        # least the floor
        state["bound"] = max(state["bound"], min(out.bound, self._floor))
        if out.kind == "error":
            raise SolverError(f"backend: {self.backend} stopped with an error")
        return out.kind == "limit"

    def _resolve_loop(self, form, backend, state, ctx: Context) -> bool:
        """Lazy cuts without callbacks: solve, separate, add the cuts, solve again.

        The incumbent (warm start or the best cut-free integral solution of any round) is kept
        across rounds and enters each solve as the row ``objective <= incumbent - delta``, so
        the backend prunes with it from the first node; a round that is infeasible under that
        row proves the incumbent optimal. After each round the LP relaxation with the new cuts
        is re-separated (GLOP), so the next round starts from a stronger model.
        """
        lp = _Cbc(form.model, 0.0, lp=True) if self.root_cuts and form.has_lazy else None
        rounds, use_cutoff = 0, True
        while True:
            if ctx.time_left() <= 0.05:
                return True
            cutoff = self._cutoff(state["best"]) if use_cutoff else math.inf
            # solutions the cutoff row excludes cost at least this much
            excluded = self._excluded(state["best"]) if use_cutoff else math.inf
            if math.isfinite(cutoff) or backend.has_cutoff:
                backend.set_cutoff(cutoff)
            # no hint: the incumbent is what the cutoff row excludes (HiGHS fails on such a
            # hint with an internal error, CBC ignores hints)
            try:
                out = backend.solve(self._limit(ctx))
            except SolverError:
                if not math.isfinite(cutoff):
                    raise
                # HiGHS fails with an internal error when the only solutions lie within its
                # feasibility tolerance of the cutoff row: go on without the row
                use_cutoff = False
                continue
            rounds += 1
            state["rounds"] = rounds
            if out.kind == "infeasible":
                if state["routes"] is None:  # no cutoff row yet: the model itself is empty
                    state["infeasible"] = True
                else:  # nothing better than the incumbent by more than the tolerance
                    state["bound"] = max(state["bound"], min(excluded, self._floor))
                return False
            if out.kind == "error":
                raise SolverError(f"backend: {self.backend} stopped with an error")
            # the round's bound holds for the solutions under the cutoff; the others cost at
            # least ``excluded``: the smaller of the two bounds the optimum
            round_bound = min(out.bound, excluded, self._floor)
            state["bound"] = max(state["bound"], round_bound)
            if out.x is None:
                return True
            x = np.rint(out.x)
            found = self._valid(form.lazy_cuts(x))
            if not found:
                self._take(state, form, x)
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
            if out.kind != "optimal":
                break
            found = self._valid(form.fractional_cuts(out.x))
            if not found:
                break
            form.model.rows.extend(found)
            lp.add_rows(found)
            added.extend(found)
        return added

    def _take(self, state, form, x: np.ndarray) -> bool:
        """Keep the integral point ``x``, which violates no lazy cut, as the incumbent if it is
        better."""
        routes = form.routes(x)
        costs = self._instance.route_costs(routes)  # recomputed, not the model's
        total = sum(costs)
        if not _is_makespan(self._instance):
            value, better = total, total < state["best"]
        else:  # the longest route, ties broken by the total
            value = max(costs, default=0.0)
            better = (value, total) < (state["best"], state.get("total", math.inf))
        if better:
            state["best"], state["total"], state["routes"] = value, total, routes
            self._x_best, self._best_value = x, value
            return True
        return False

    def _valid(self, rows: list[Row]) -> list[Row]:
        """``rows``, after checking that none cuts off the best validated solution so far: a
        cut that does is invalid, and the run must stop rather than prove a wrong optimum."""
        x = getattr(self, "_x_best", None)
        if x is not None:
            for r in rows:
                if r.violation(x) > 1e-6:
                    raise InternalError(
                        f"milp: a {r.name or 'lazy'} cut excludes a validated solution "
                        f"(cost {self._best_value:.10g}) of {self._instance.name}: the cut is "
                        "invalid"
                    )
        return rows

    def _excluded(self, best: float) -> float:
        """Least cost of a solution that the cutoff row of :meth:`_cutoff` excludes."""
        if not math.isfinite(best):
            return math.inf
        return best if self._integral else self._cutoff(best)

    def _tolerance(self, best: float) -> float:
        return max(self.rel_gap * abs(best), 1e-6 * max(1.0, abs(best)))

    def _proves(self, best: float, bound: float) -> bool:
        """``bound`` proves ``best`` optimal within ``rel_gap`` (or, for integral costs, because
        no solution lies between them)."""
        if not math.isfinite(best):
            return False
        return bound >= self._cutoff(best) or best - bound <= self._tolerance(best)

    def _closed(self, state) -> bool:
        return self._proves(state["best"], state["bound"])

    def _cutoff(self, best: float) -> float:
        """Upper bound on the objective of any solution still worth finding."""
        if not math.isfinite(best):
            return math.inf
        if self._integral:  # integral costs: the next better value is at most best - 1
            return best - 1 + 1e-6
        return best - self._tolerance(best)

    def _root_fits(self, form, ctx: Context) -> bool:
        """Whether building GLOP's model and solving it once fits before the root rounds stop
        (GLOP takes about 1e-5 s a variable to build here, and as long again to solve)."""
        if ctx.time_limit is None:
            return True
        nnz = sum(len(r.index) for r in form.model.rows)
        need = 2 * (1e-5 * form.model.n_vars + 2e-6 * nnz)
        return _ROOT_SHARE * ctx.time_limit - ctx.elapsed() > need

    def _build_estimate(self, form) -> float:
        """Seconds to build ``form`` in a backend: measured on the GLOP build where there was
        one (the backends take about twice as long), else from the model's size."""
        lp = getattr(self, "_lp_build_s", None)
        if lp is not None:
            return 2.0 * lp
        nnz = sum(len(r.index) for r in form.model.rows)
        return 2e-5 * form.model.n_vars + 4e-6 * nnz

    def _limit(self, ctx: Context) -> float:
        """The time a backend call may take: what is left, less the margin by which the
        backends overrun their limit (set up and tear down are not interruptible)."""
        left = ctx.time_left()
        if math.isinf(left):
            return 1e6
        return max(left - getattr(self, "_margin", 0.05), 0.02)


__all__ = ["MilpSolver"]
