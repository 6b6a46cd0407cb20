"""The registry: built-ins, registration, entry-point plug-ins, and the validator on every path."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass

import pytest
from helpers import uniform

from mrta_opt import solve, solvers
from mrta_opt.errors import SolverError, ValidationError
from mrta_opt.result import Result, Status
from mrta_opt.solution import Solution
from mrta_opt.solvers import BaseSolver


def test_builtins_are_listed_with_descriptions():
    table = solvers.available()
    for name in ("cluster-2opt", "greedy"):
        assert name in table and table[name]


def test_unknown_solver_and_option_are_clear_errors():
    with pytest.raises(SolverError, match="unknown solver 'nope'; available: .*cluster-2opt"):
        solvers.make("nope")
    with pytest.raises(SolverError, match="unknown option.*colour"):
        solvers.make("cluster-2opt", colour="red")
    with pytest.raises(SolverError, match="max_iter"):
        solvers.make("cluster-2opt", max_iter=0)


def test_register_a_solver_and_its_output_is_validated():
    @solvers.register("test-cheat")
    class Cheat:
        name = "test-cheat"

        def solve(self, instance, *, seed=0, time_limit=None, progress=None):
            routes = [[int(s)] for s in instance.sites[: instance.n_robots]]  # drops sites
            return Result(Solution.from_indices(instance, routes), Status.FEASIBLE)

    try:
        with pytest.raises(ValidationError, match="not served"):
            solve(uniform(6, n_robots=2), solver="test-cheat")
        with pytest.raises(SolverError, match="already registered"):
            solvers.register("test-cheat", Cheat.__init__)
    finally:
        solvers.unregister("test-cheat")


def test_entry_point_plugin_is_discovered(tmp_path, monkeypatch):
    (tmp_path / "mrta_dummy_plugin.py").write_text(
        textwrap.dedent("""
        from dataclasses import dataclass
        from mrta_opt.solvers import BaseSolver
        from mrta_opt.result import Result, Status
        from mrta_opt.solution import Solution

        @dataclass
        class RoundRobin(BaseSolver):
            '''Deal the sites to the robots in turn (a plug-in for the tests).'''
            name = "dummy-round-robin"

            def _solve(self, instance, ctx):
                m = instance.n_robots
                routes = [list(instance.sites[k::m]) for k in range(m)]
                return Result(Solution.from_indices(instance, routes), Status.FEASIBLE)
    """)
    )
    dist = tmp_path / "mrta_dummy_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: mrta-dummy-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[mrta_opt.solvers]\ndummy-round-robin = mrta_dummy_plugin:RoundRobin\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        solvers.registry.refresh()
        assert "dummy-round-robin" in solvers.available()
        assert solvers.available()["dummy-round-robin"].startswith("Deal the sites")
        result = solve(uniform(7, n_robots=3), solver="dummy-round-robin")
        assert result.status is Status.FEASIBLE
        assert [len(r) for r in result.solution.routes] == [3, 2, 2]
        assert result.metrics is not None
    finally:
        solvers.unregister("dummy-round-robin")
        sys.modules.pop("mrta_dummy_plugin", None)
        solvers.registry.refresh()


#: Imported only by the solvers, bounds or plots that use them (each costs 0.1-1 s).
HEAVY = ("sklearn", "numba", "scipy", "ortools", "matplotlib", "pyvrp")


def test_listing_the_solvers_imports_no_heavy_library():
    code = (
        "import sys, mrta_opt; from mrta_opt import solvers; assert solvers.available();"
        "from mrta_opt.cli import main; main(['solvers']);"
        f"print(sorted(h for h in {HEAVY!r} if h in sys.modules))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "cluster-ls" in proc.stdout and "subset-dp" in proc.stdout
    assert proc.stdout.splitlines()[-1] == "[]"


def test_prepare_runs_before_the_clock_and_is_reported():
    @dataclass
    class Slow(BaseSolver):
        name = "test-slow-loader"
        prepared: int = 0

        def prepare(self):
            self.prepared += 1
            time.sleep(0.3)  # a library import, a kernel loaded from the cache

        def _solve(self, instance, ctx):
            assert ctx.elapsed() < 0.1  # the clock started after loading
            routes = [[int(s)] for s in instance.sites]
            return Result(Solution.from_indices(instance, routes), Status.FEASIBLE)

    solver = Slow()
    res = solver.solve(uniform(2, n_robots=2), time_limit=0.1)
    assert solver.prepared == 1 and res.load_s >= 0.3 and res.runtime_s < 0.1
    assert "after 0.3" in res.summary()


def test_builtin_solvers_load_their_code_once():
    inst = uniform(8, n_robots=2)
    for name in ("cluster-2opt", "cluster-ls", "ga"):
        solvers.make(name).solve(inst)  # loads
        again = solvers.make(name).solve(inst)
        assert again.load_s < 0.05, (name, again.load_s)
