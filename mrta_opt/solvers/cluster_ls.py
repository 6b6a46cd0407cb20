"""``cluster-ls``: the paper's clustering, then budget-feasible local search with ruin-and-recreate
perturbation, then crossing-free repair; for either objective, robot-specific costs and task
types (``capabilities``: ``sum``, ``makespan``, ``robot-costs``, ``task-types``).

1. Start: the paper's method (:class:`~.cluster_2opt.ClusterTwoOpt`): K-means clusters, one per
   robot, each routed by nearest neighbour + 2-opt (clusters over ``big_cluster`` sites are routed
   by nearest neighbour only; the local search's own 2-opt finishes them, since the paper's
   dense 2-opt costs O(size^2) per move), budgets repaired as there. With at most
   ``big_cluster`` sites per cluster the start is exactly ``cluster-2opt``'s solution for the
   same seed (when its repair succeeds), so on min-sum ``cluster-ls`` is never costlier than
   it. With task types the clusters are per sensor-compatible fleet, with robot-specific costs
   they go to robots by a minimum-cost assignment (see :mod:`.cluster_2opt`).
2. :class:`~mrta_opt.search.local_search.LocalSearch` to a local optimum: 2-opt, or-opt,
   relocate, swap and 2-opt* over ``neighbours`` nearest sites; only budget-feasible moves that
   give sites to robots that may serve them, priced in each robot's own costs, and only moves
   that improve the objective: the total (min-sum), or ``(longest route, total)``
   lexicographically (makespan; LKH-3 ranks its min-max tours so).
3. Iterated ruin-and-recreate: remove a random site and up to ``remove - 1`` of its nearest
   sites, reinsert each at its best feasible place (cheapest; for the makespan, where the
   longest route stays shortest, and half of the ruins start on the longest route); a ruin
   may empty a route, which (unless robots may idle) then takes the site whose move there
   costs least, so the robots that serve a single site near the depot can change; descend
   again; keep the round if it improves the objective, or by the simulated-annealing rule
   (temperature ``temperature`` x the mean arc cost of the start, falling linearly to 0 over
   the run; for the makespan on the change ``d longest + d total / m``), else undo it. After
   ``restart`` rounds without a new best the search restarts from the best solution. On
   min-sum instances with a budget (and routes of more sites on average than a ruin removes),
   the restarts, and without a time limit the stall, start from the best with one of its
   routes dissolved into the others (``dissolve``;
   :func:`~mrta_opt.search.construct.dissolve_route`), cheapest route first, each route once
   per new best, then from the best as it is (under a time limit, while these restarts have
   taken at most ``DISSOLVE_SHARE``, a quarter, of the time). Where budgets bind, a plan of
   four long routes can be a local optimum of every move and ruin while one long route fewer
   and a robot on a single site near the depot is cheaper: at 200 x 4 and budget 450 without a
   time limit (instances and seeds 0-9) the plans without this were 0.77% over the best found
   on average and up to 8.4%, with it 0.26% and 1.9% (``benchmarks/bench_budgets.py``).
4. Chained Lin-Kernighan on every route of the best solution
   (:func:`mrta_opt.search.tsp.polish`), in its robot's own costs (symmetric ones; other routes
   keep their order), then a descent of the moves above. The moves of step 2 settle who serves
   which site but stop short of a good order on a long route; a new order keeps a route's sites
   and service time, so it is feasible whatever the instance asks and never worsens the
   objective. Skipped where the costs are not symmetric (robots that start away from the
   depot, asymmetric matrices): ruin-and-recreate then has the whole time limit. At 1,000
   sites x 8 robots, where the optimum puts 993 sites on one robot, this step took
   ``cluster-ls`` at 5 s from +1.49% to +0.11% over LKH-3 (``benchmarks/bench_lkh3.py``); tour
   merging of four runs on such a route (:func:`~mrta_opt.search.tsp.merge_tours`) to about
   +0.07%. On min-sum instances without budgets the last fifth of this step runs chained LK on
   all routes as one tour through copies of the depot (LKH-3's transformation), which also
   moves sites between routes (:func:`~mrta_opt.search.tsp.jointly`).
5. :func:`~mrta_opt.search.uncross.uncross` (``uncross=True``) removes the crossings between
   robots by tail exchanges that keep the budgets and sensors and do not worsen the objective;
   where it changed something, a descent and another uncross follow. If an exchange is blocked,
   the result's message says how many crossings are left.

If the paper's budget repair is stuck, the clustering is retried with the next few seeds, then
the nearest-task greedy serves as the start (the message says so).

Stopping: under a time limit, the clock (and ``iterations`` if set; status ``TIME_LIMIT`` when
the clock stopped it): ruin-and-recreate until ``1 - lk_share`` of the limit (``lk_share``
0.8 on min-sum instances without budgets, else 0.5), chained LK in the rest (shared among the
routes by their sizes), keeping 3% of the limit for the final repair; without one,
``iterations`` rounds (default 1000 a start: the first, and each restart with a route
dissolved) or ``stall`` rounds without a new best (after the last route left to dissolve),
whichever comes first, then ``lk_kicks`` kicks of chained LK per site of a route (about 30-50
ms in all on the paper's 49-site instances). Under a time limit the clock is also read inside
the start's 2-opt and budget repair, inside every descent (each few hundred moves) and between
the crossing exchanges, so a large instance (a first descent of a second at 10,000 sites)
cannot overrun it. The kernels of a makespan or typed instance are compiled apart
(:func:`~mrta_opt.search.local_search.load_kernels`); loading them is not charged to the clock.
Seeded: the same seed gives the same solution when the run stops by ``iterations`` or ``stall``;
runs stopped by the clock may differ between runs (how many rounds fit depends on the machine).
Trace: ``best_cost``, the best objective value (the total, or the longest route) after the
descent and after every round (the last entry is the returned solution's), and ``start_cost``,
the paper's solution's.

Quality on mTSPLib's min-max cases (``benchmarks/bench_minmax.py``): within 10 s at or below
the best-known values (within 0.2%) on eil51, berlin52, eil76, rat99 with m = 2, 3, 5, 7.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..instance import Instance
from ..objective import ROBOT_COSTS, TASK_TYPES, Objective
from ..result import Result, Status
from ..search.clustering import BIG_CLUSTER, load_kmeans, paper_start
from ..search.construct import dissolve_route
from ..search.local_search import LocalSearch, load_kernels
from ..search.tsp import MERGE_SITES, load_merge, polish, worth_polishing
from ..search.tsp import load_kernel as load_lk
from ..search.uncross import uncross as uncross_routes
from ..solution import Solution
from .base import BaseSolver, Context
from .common import check_bool, check_int, check_number
from .registry import register

#: rounds of ruin-and-recreate per call into the compiled search (the clock is read between)
_CHUNK = 50
#: ruin-and-recreate rounds per start without a time limit or ``iterations``
_ROUNDS = 1000
#: under a time limit, the largest share of the search's time that restarts with a route
#: dissolved may take (``dissolve``)
DISSOLVE_SHARE = 0.25
#: share of a time limit kept for the final crossing repair
_RESERVE = 0.03
#: chained LK's share of a time limit (``lk_share=None``) where a budget or the makespan is in
#: play: the moves between routes need their time
LK_SHARE = 0.5
#: ... and on min-sum instances with no budget. At 1,000 x 8 and 5 s: +0.079% and +0.080% over
#: LKH-3 against +0.105% and +0.098% with 0.5 (seeds 0-9, two alternating runs); at 10,000 x
#: 20 and 60 s 0.87% over the bound against 0.97%; 200 x 4 at 1 s the same tours. With a
#: budget of 700 at 200 x 4 and 1 s, 0.8 was worse: +0.08% against +0.02% over the better
#: of the two
LK_SHARE_FREE = 0.8


@register("cluster-ls")
@dataclass
class ClusterLS(BaseSolver):
    """K-means clusters (the paper's start), then local search with ruin-and-recreate and
    crossing-free repair.

    Parameters
    ----------
    iterations
        Ruin-and-recreate rounds at most (``None``: 1000 a start without a time limit, the
        first and each restart with a route dissolved; unbounded under one).
    stall
        Without a time limit, stop after this many rounds without a new best (``None``: off).
        Ignored under a time limit, which is then used in full.
    neighbours
        Nearest sites each site's moves look at (``k`` of the neighbour lists).
    remove
        Sites removed per ruin step (at most ``neighbours + 1``).
    temperature
        Starting annealing temperature, in units of the start's mean arc cost (0: accept only
        improvements).
    restart
        Rounds without a new best before the search restarts from the best (``None``: never).
    uncross
        Remove crossings between robots at the end (:func:`mrta_opt.search.uncross`).
    big_cluster
        Clusters larger than this start from nearest neighbour without the paper's 2-opt.
    lk_share
        Share of a time limit for chained Lin-Kernighan on the routes (step 4; 0: none).
        ``None``: :data:`LK_SHARE_FREE` on min-sum instances where no budget limits a route
        (there the moves between routes only settle who serves which site, and a long
        route's order is chained LK's work), else :data:`LK_SHARE`.
    lk_kicks
        Without a time limit, chained LK's kicks per site of a route (0: no chained LK at all).
    merge_runs
        Chained-LK runs on a route of 200 to 2,000 sites, then merged: the best tour in the
        union of their edges, by a MIP (:func:`mrta_opt.search.tsp.merge_tours`; 1: one run, no
        merging).
    dissolve
        On min-sum instances with a budget and more sites per robot than ``remove``: restart
        from the best solution with one of its routes dissolved into the others
        (:func:`~mrta_opt.search.construct.dissolve_route`), once per route of each new best:
        at the restarts under a time limit while they have taken at most
        :data:`DISSOLVE_SHARE` of the time (then from the best as it is), and without one at
        the stall, before the stall rule stops the search (``False``: restarts from the best as
        it is).
    """

    iterations: int | None = None
    stall: int | None = 200
    neighbours: int = 16
    remove: int = 15
    temperature: float = 0.3
    restart: int | None = 200
    uncross: bool = True
    big_cluster: int = BIG_CLUSTER
    lk_share: float | None = None
    lk_kicks: int = 3
    merge_runs: int = 4
    dissolve: bool = True

    capabilities = frozenset({"sum", "makespan", ROBOT_COSTS, TASK_TYPES})
    description = (
        "the paper's clusters + budget-feasible local search, ruin-and-recreate, chained LK, "
        "crossing repair"
    )

    def __post_init__(self) -> None:
        check_int("iterations", self.iterations, 1, allow_none=True)
        check_int("stall", self.stall, 1, allow_none=True)
        check_int("neighbours", self.neighbours, 1)
        check_int("remove", self.remove, 1)
        check_int("restart", self.restart, 1, allow_none=True)
        check_int("big_cluster", self.big_cluster, 1)
        check_number("temperature", self.temperature, 0)
        check_number("lk_share", self.lk_share, 0, below=1, allow_none=True)
        check_int("lk_kicks", self.lk_kicks, 0)
        check_int("merge_runs", self.merge_runs, 1, 16)
        check_bool("uncross", self.uncross)
        check_bool("dissolve", self.dissolve)

    # -- the solve ------------------------------------------------------------------------------
    def share_of_lk(self, instance: Instance) -> float:
        """Chained LK's share of a time limit on ``instance``: ``lk_share``, or where that is
        ``None``, :data:`LK_SHARE_FREE` for the sum without budgets, else :data:`LK_SHARE`."""
        if self.lk_share is not None:
            return self.lk_share
        free = not instance.budgeted and instance.objective is Objective.SUM
        return LK_SHARE_FREE if free else LK_SHARE

    def prepare(self) -> None:
        load_kmeans()
        load_kernels()
        load_lk()

    def prepare_for(self, instance: Instance) -> None:
        self.prepare()
        load_kernels(instance)  # this instance's variant (types, makespan): not search time
        if self.merge_runs > 1 and instance.n_sites >= MERGE_SITES:  # routes to merge
            load_merge()

    def _solve(self, instance: Instance, ctx: Context) -> Result:
        timed = ctx.time_limit is not None
        # leave time for the final repair (uncross + descent), a few percent of the limit
        reserve = _RESERVE * ctx.time_limit if (timed and self.uncross) else 0.0
        expired = ctx.expired if timed else None

        share = self.share_of_lk(instance)
        lk = share > 0 and self.lk_kicks > 0 and worth_polishing(instance)
        # ruin-and-recreate ends where chained LK's share of the time limit begins
        rr_limit = ctx.time_limit * (1 - share if lk else 1) if timed else None

        def over() -> bool:
            return ctx.time_left() <= reserve

        def search_over() -> bool:
            return over() or (rr_limit is not None and ctx.elapsed() >= rr_limit)

        routes, message = self.start(instance, ctx.seed, stop=expired)
        if routes is None:
            status = Status.TIME_LIMIT if timed and ctx.expired() else Status.NO_SOLUTION
            return Result(None, status, message=message)
        notes = [message] if message else []
        ls = LocalSearch(instance, routes, neighbours=self.neighbours)
        start_value = ls.objective_value
        arc = ls.total_cost / max(1, instance.n_sites + instance.n_robots)
        ls.descend(stop=search_over if timed else None)
        trace: dict[str, list] = {"start_cost": [start_value], "best_cost": [ls.objective_value]}
        ctx.report(best_cost=ls.objective_value)

        total = self.iterations  # at most, in all
        # without a time limit or ``iterations``: _ROUNDS per start (the first, and each
        # restart with a route dissolved at the stall)
        phase = _ROUNDS if (total is None and not timed) else None
        stall = self.stall if not timed else None
        t0 = self.temperature * arc
        done, since_best, since_restart, chunk, in_phase = 0, 0, 0, 0, 0
        best = ls.objective_value
        hit_clock = False
        dissolver = (
            _Dissolver(instance) if self.dissolve and _dissolvable(instance, self.remove) else None
        )
        while total is None or done < total:
            if (stall is not None and since_best >= stall) or (phase and in_phase >= phase):
                # the stall rule: a restart from the best with a route dissolved, if one is
                # left to try on this best, else the end
                if dissolver is None or not dissolver.restart(ls):  # no clock: untimed
                    break
                since_best = since_restart = in_phase = 0
            if search_over():
                hit_clock = True
                break
            n = _CHUNK if total is None else min(_CHUNK, total - done)
            if phase:
                n = min(n, phase - in_phase)
            if timed:  # temperature by elapsed time; the last chunk may overrun a little
                frac0 = min(1.0, ctx.elapsed() / rr_limit)
                per = ctx.elapsed() / max(1, done) if done else 0.0
                frac1 = min(1.0, frac0 + n * per / rr_limit)
            else:
                span, at = (phase, in_phase) if phase else (total, done)
                frac0, frac1 = at / span, (at + n) / span
            new_best, series = ls.perturb(
                n,
                seed=_chunk_seed(ctx.seed, chunk),
                remove=self.remove,
                temperature=(t0 * (1 - frac0), t0 * (1 - frac1)),
            )
            chunk += 1
            done += n
            in_phase += n
            improved = np.flatnonzero(series < best - 1e-12 * max(1.0, best))
            if improved.size:
                since_best = n - 1 - int(improved[-1])
                since_restart = since_best
                best = new_best
                ctx.report(best_cost=best)
            else:
                since_best += n
                since_restart += n
            trace["best_cost"].extend(series.tolist())
            if improved.size and dissolver is not None:
                dissolver.new_best()
            if (
                self.restart is not None
                and since_restart >= self.restart
                and (stall is None or since_best < stall)  # else the stall rule's turn
            ):
                # restart from the best solution with a route dissolved while one is left to
                # try on this best, else from the best as it is
                if not (
                    dissolver is not None
                    and dissolver.affordable(ctx.elapsed())
                    and dissolver.restart(ls, stop=search_over)
                ):
                    ls.load(ls.best_routes())
                since_restart = 0
        routes = ls.best_routes()
        if lk:

            def descend(polished: list[list[int]]) -> list[list[int]]:
                ls.load(polished)
                ls.descend(stop=over if timed else None)
                return ls.routes

            routes = polish(
                instance,
                routes,
                descend,
                seconds=max(0.0, ctx.time_left() - reserve) if timed else None,
                kicks_per_site=None if timed else self.lk_kicks,
                seed=ctx.seed,
                stop=over if timed else None,
                merge_runs=self.merge_runs,
            )
            trace["best_cost"].append(ls.objective_value)

        if self.uncross and instance.coords is not None:
            routes, left = self._uncross(instance, routes, ls, stop=expired)
            if left and timed and ctx.expired():
                hit_clock = True
                notes.append(f"uncross: stopped by the time limit with {left} crossing(s) left")
            elif left:
                notes.append(f"uncross: {left} crossing(s) left: {_kept_why(instance)}")
        solution = Solution.from_indices(instance, routes)
        value = (
            solution.total_cost
            if instance.objective is Objective.SUM
            else max(solution.route_costs, default=0.0)
        )
        trace["best_cost"].append(value)
        ctx.report(best_cost=value)
        status = Status.TIME_LIMIT if hit_clock else Status.FEASIBLE
        notes.append(f"{done} ruin-and-recreate rounds")
        if dissolver is not None and dissolver.count:
            notes.append(f"{dissolver.count} restart(s) with a route dissolved")
        return Result(solution, status, trace=trace, message="; ".join(notes))

    def start(
        self, instance: Instance, seed: int, *, stop: Callable[[], bool] | None = None
    ) -> tuple[list[list[int]] | None, str]:
        """The paper's solution with its budget repair and retries
        (:func:`~mrta_opt.search.clustering.paper_start`), clusters over ``big_cluster`` sites
        without the 2-opt. Returns ``(routes, message)``; routes ``None`` if it fails."""
        return paper_start(instance, seed, big_cluster=self.big_cluster, stop=stop)

    def _uncross(
        self,
        instance: Instance,
        routes: list[list[int]],
        ls: LocalSearch,
        stop: Callable[[], bool] | None = None,
    ) -> tuple[list[list[int]], int]:
        """Uncross, then let the local search improve what the exchanges changed, a few times
        (until ``stop()``, a clock, is true)."""
        out, left = uncross_routes(instance, routes, stop=stop)
        for _ in range(2):
            if out == routes or (stop is not None and stop()):  # nothing exchanged, or no time
                break
            ls.load(out)
            ls.descend(stop=stop)
            if not _better(instance, ls.key, objective_key(instance, out)):
                break
            routes = ls.routes
            out, left = uncross_routes(instance, routes, stop=stop)
        return out, left


def _dissolvable(instance: Instance, remove: int) -> bool:
    """Whether restarts dissolve routes on ``instance``: the sum with a budget, and routes of
    more sites on average than a ruin removes (``remove``). Without a budget the moves between
    routes (and the one-tour step) merge routes freely; for the makespan a route fewer is no
    gain; and where a ruin removes as many sites as a route holds, ruins empty routes already
    (on the paper's 49 sites x 4 robots, where the search ends at the optimum as it is)."""
    return (
        instance.objective is Objective.SUM
        and instance.budgeted
        and instance.n_robots > 1
        and instance.n_sites > remove * instance.n_robots
    )


class _Dissolver:
    """The routes of the best solution left to dissolve, cheapest first, for restarts."""

    def __init__(self, instance: Instance) -> None:
        self.instance = instance
        self.pending: list[int] | None = None
        self.count = 0
        self.seconds = 0.0  # spent dissolving and descending from the dissolved plans

    def affordable(self, elapsed: float) -> bool:
        """Under a time limit: whether the restarts so far took at most
        :data:`DISSOLVE_SHARE` of the ``elapsed`` seconds (at 10,000 sites a dissolve and its
        descent cost what a thousand rounds of ruin-and-recreate do)."""
        return self.seconds <= DISSOLVE_SHARE * elapsed

    def new_best(self) -> None:
        self.pending = None  # a new best: each of its routes may be dissolved once

    def restart(self, ls: LocalSearch, *, stop: Callable[[], bool] | None = None) -> bool:
        """Load the best solution with its next route dissolved (the search's best kept) and
        descend (until ``stop()``); ``False`` if no route of this best is left to dissolve."""
        t0 = time.perf_counter()
        best = ls.best_routes()
        if self.pending is None:
            costs = self.instance.route_costs(best)
            self.pending = sorted(
                (q for q, route in enumerate(best) if len(route) > 1), key=costs.__getitem__
            )
        done = False
        while self.pending and not done:
            routes = dissolve_route(self.instance, best, self.pending.pop(0))
            if routes is not None:
                ls.load(routes, keep_best=True)
                ls.descend(stop=stop)
                self.count += 1
                done = True
        self.seconds += time.perf_counter() - t0
        return done


def _kept_why(instance: Instance) -> str:
    """Why a crossing can stay on ``instance`` (see :func:`mrta_opt.search.uncross.uncross`)."""
    why = ["breaks a robot's budget"]
    if instance.has_task_types:
        why.append("hands a site to a robot without its sensors")
    if not instance.allow_idle:
        why.append("leaves a robot idle")
    if instance.objective is Objective.MAKESPAN:
        why.append("lengthens the longest route")
    raises = "raises the cost"
    if instance.robot_specific:
        raises += " (a stretch can cost another robot more)"
    else:
        raises += (
            " (possible only where costs are not straight-line distances: grid paths, rounding)"
        )
    why.append(raises)
    return "every tail exchange that would remove them " + ", or ".join(why)


def objective_key(instance: Instance, routes: list[list[int]]) -> tuple[float, float]:
    """``(objective value, total cost)`` of ``routes``, each in its robot's own costs."""
    return instance.objective.key(instance.route_costs(routes))


def _better(instance: Instance, a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Whether key ``a`` beats ``b`` by more than rounding (relative 1e-12)."""
    if instance.objective is Objective.SUM:
        return a[1] < b[1] * (1 - 1e-12)
    tol = 1e-12 * max(1.0, b[0])
    return a[0] < b[0] - tol or (a[0] <= b[0] + tol and a[1] < b[1] * (1 - 1e-12))


def _chunk_seed(seed: int, chunk: int) -> int:
    return int((seed * 1_000_003 + chunk * 7919 + 12345) % (2**31 - 1))
