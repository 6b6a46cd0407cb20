# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Gap analysis from a sweep
#
# How far is each solver from optimal, as the size n and the fleet m grow and as it gets more
# time; do fewer crossings cost optimality; and what does the travel budget B trade? All of it is
# read from results stores built by `mrta-opt bench` (the cells below run the sweeps; rerunning a
# cell resumes its sweep and runs only what is missing).
#
# The store knows, per instance, the best bound any run proved (`milp`'s bound, or the
# Held–Karp bound `mrta-opt solve` adds) and the best cost any run found; each row's
# **gap** is `(cost - best bound) / cost`, a guarantee, and its **excess** is
# `(cost - best cost) / best cost`, a measurement. Where `milp` proved an optimum the two meet.
# `MRTA_SMALL=1` (as CI sets it) runs a smaller grid.

# %%
import os
import subprocess
import sys
from pathlib import Path

from mrta_opt import study_plots
from mrta_opt.study import results

ROOT = Path.cwd().parent if Path.cwd().name == "notebooks" else Path.cwd()
SMALL = os.environ.get("MRTA_SMALL") == "1"
OUT = ROOT / "notebooks" / "output"
OUT.mkdir(parents=True, exist_ok=True)


def bench(*args: str) -> None:
    """Run `mrta-opt bench` (quiet); the store path is among ``args``."""
    command = [sys.executable, "-m", "mrta_opt.cli", "bench", *args, "-q"]
    print("mrta-opt " + " ".join(command[3:]))
    subprocess.run(command, check=True, cwd=ROOT)


# %% [markdown]
# ## Gap against n and m
#
# Uniform instances in the paper's square, depot at a corner, no budget, every robot used. `milp`
# runs first with a time limit, so most instances have a proven optimum; the heuristics run with
# their default stopping rules (`ga` with a time limit).

# %%
GRID = OUT / ("gap_grid-small.db" if SMALL else "gap_grid.db")
bench(
    "--sites",
    "10:31:10" if SMALL else "10:61:10",
    "--robots",
    "2,3" if SMALL else "2,3,4,5",
    "--instance-seeds",
    "0:2" if SMALL else "0:5",
    "--solvers",
    "milp,cluster-2opt,greedy,ga,cluster-ls",
    "--time-limit",
    "5" if SMALL else "30",
    "--bound-time",
    "0",
    "--store",
    str(GRID),
)
grid = results.frame(GRID)
solved = grid[grid["total_cost"].notna()]
assert len(solved) == len(grid), "every run found a solution"
assert (solved["total_cost"] >= solved["best_bound"] * (1 - 1e-9)).all(), "a cost below a bound"
optimal = solved[solved["optimum"].notna()]
assert (optimal["total_cost"] >= optimal["optimum"] * (1 - 1e-9)).all(), "a cost below an optimum"
print(
    f"{len(grid)} runs, {grid['instance_hash'].nunique()} instances, "
    f"{grid.groupby('instance_hash')['optimum'].first().notna().sum()} with a proven optimum"
)
results.summary(GRID)

# %%
table = solved.pivot_table(
    index=["n_sites", "n_robots"], columns="solver", values="gap", aggfunc="mean"
)
(100 * table).round(2)

# %%
study_plots.plot_gap_boxplots(solved, OUT / "gap_boxplots.png")

# %%
study_plots.performance_profile(solved, OUT / "performance_profile.png")

# %% [markdown]
# ## Gap against the time limit
#
# `cluster-ls` and `ga` on the 30-site instances (60 in the full run) with time limits from 0.05 s;
# the bound is the one the grid above proved.

# %%
n_big = "30" if SMALL else "60"
bench(
    "--sites",
    n_big,
    "--robots",
    "3",
    "--instance-seeds",
    "0:2" if SMALL else "0:5",
    "--solvers",
    "cluster-ls,ga",
    "--time-limit",
    "0.05,0.2,1" if SMALL else "0.05,0.2,1,5",
    "--bound-time",
    "0",
    "--store",
    str(GRID),
)
grid = results.frame(GRID)
timed = grid[
    (grid["n_sites"] == int(n_big))
    & (grid["n_robots"] == 3)
    & grid["solver"].isin(["cluster-ls", "ga"])
]
(100 * timed.pivot_table(index="time_limit", columns="solver", values="gap")).round(2)

# %%
study_plots.plot_gap_vs_runtime(timed, OUT / "gap_vs_runtime.png")

# %% [markdown]
# ## Crossings against gap
#
# The paper's method avoids crossings by clustering; local search removes them where it can
# without losing cost.

# %%
study_plots.plot_crossings_vs_gap(solved, OUT / "crossings_vs_gap.png")

# %% [markdown]
# ## The cost–makespan Pareto front: sweeping the budget B
#
# Min-sum optima are unbalanced (one robot may take most sites); B caps the longest route, so
# lowering it trades total cost for makespan. `cluster-ls` on paper-s0 with B from 300 m up.

# %%
PARETO = OUT / ("pareto-small.db" if SMALL else "pareto.db")
budgets = "300,400,500,700,1000" if SMALL else "290,300,320,350,400,450,500,600,700,850,1000"
bench(
    "instances/paper-s0.vrp",
    "--budget",
    budgets,
    "--solvers",
    "cluster-ls",
    "--bound-time",
    "0",
    "--store",
    str(PARETO),
)
pareto = results.frame(PARETO)
feasible = pareto[pareto["total_cost"].notna()]
assert (feasible["makespan"] <= feasible["budget"] * (1 + 1e-9)).all(), "a route over its budget"
front = study_plots.pareto_front(feasible)
front[["budget", "total_cost", "makespan", "load_balance"]]

# %%
study_plots.plot_pareto(feasible, OUT / "pareto_front.png")
