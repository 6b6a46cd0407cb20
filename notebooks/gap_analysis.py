# %% [markdown]
# # Excess over the optimum on the paper's scenario
#
# How far is each heuristic from the proven optimum on `instances/paper-s0..s9.vrp` (49 sites,
# 4 robots, budget 500, every robot used), and how many crossings does it leave? The distance is
# the **excess**, `(cost - optimum) / optimum` (`mrta_opt.metrics.excess`); a result's `gap` is
# something else, the distance to the run's own lower bound, `(cost - bound) / cost`.
#
# The optima come from `instances/optima.csv` (written by the exact solver, see
# `benchmarks/bench_exact.py`). This file is a notebook in jupytext's percent format: open it in
# Jupyter with jupytext, or run it top to bottom with `python notebooks/gap_analysis.py`.
# `MRTA_SMALL=1` (as CI sets it) runs three instances with short time limits.

# %%
import os
import statistics
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import mrta_opt
from mrta_opt import solvers
from mrta_opt.io.optima import read_optima
from mrta_opt.metrics import excess

ROOT = Path(__file__).resolve().parents[1] if "__file__" in globals() else Path.cwd().parent
SMALL = os.environ.get("MRTA_SMALL") == "1"
SEEDS = range(3) if SMALL else range(10)
TIME_LIMIT = 0.5 if SMALL else 2.0
OUT = ROOT / "notebooks" / "output"
OUT.mkdir(exist_ok=True)

# %% [markdown]
# ## Proven optima

# %%
optima = read_optima(ROOT / "instances" / "optima.csv")
for seed in SEEDS:
    r = optima[f"paper-s{seed}"]
    value, bound = float(r["value"]), float(r["bound"])
    print(f"paper-s{seed}: {r['status']:<8} value {value:8.2f}  bound {bound:8.2f}")
assert all(optima[f"paper-s{s}"]["status"] == "optimal" for s in SEEDS)

# %% [markdown]
# ## Every heuristic in the registry against the optima
#
# Exact solvers are left out (their excess is zero by proof); peer solvers that are not
# installed are skipped. No lower bounds are computed (`bound=None`): the optima are known.

# %%
HEURISTICS = [n for n in solvers.available() if n not in ("milp",)]
rows = []
for name in HEURISTICS:
    for seed in SEEDS:
        inst = mrta_opt.load_instance(ROOT / "instances" / f"paper-s{seed}.vrp")
        try:
            res = mrta_opt.solve(inst, solver=name, seed=seed, time_limit=TIME_LIMIT, bound=None)
        except mrta_opt.SolverError as exc:  # e.g. an optional peer solver not installed
            print(f"skip {name}: {exc}")
            break
        if res.solution is None:
            rows.append((name, seed, None, None, None, res.runtime_s))
            continue
        opt = float(optima[inst.name]["value"])
        over = 100 * excess(res.total_cost, opt)
        assert over >= -1e-6, f"{name} beat a proven optimum on {inst.name}: a bug"
        over = max(over, 0.0)  # equal to the optimum up to float rounding
        rows.append(
            (name, seed, over, res.metrics.crossings, res.metrics.load_balance, res.runtime_s)
        )

# %%
print(f"{'solver':<16}{'mean excess %':>14}{'max excess %':>13}{'mean cross':>11}{'median s':>9}")
summary = {}
for name in HEURISTICS:
    mine = [r for r in rows if r[0] == name and r[2] is not None]
    if not mine:
        continue
    excesses = [r[2] for r in mine]
    summary[name] = excesses
    print(
        f"{name:<16}{statistics.mean(excesses):>14.2f}{max(excesses):>13.2f}"
        f"{statistics.mean(r[3] for r in mine):>11.1f}"
        f"{statistics.median(r[5] for r in mine):>9.3f}"
    )

# %%
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.boxplot(list(summary.values()), tick_labels=list(summary))
ax.set_ylabel("excess over the proven optimum (%)")
ax.set_title("paper scenario, " + ("3" if SMALL else "10") + " instances")
fig.tight_layout()
fig.savefig(OUT / "gap_analysis.png", dpi=110)
print("wrote", OUT / "gap_analysis.png")
