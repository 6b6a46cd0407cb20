"""Plots: the robots' routes with their crossings, and the search trace (the paper's Figs. 2-3)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .errors import InputError  # noqa: E402
from .instance import Instance  # noqa: E402
from .metrics import crossing_points  # noqa: E402
from .result import Result  # noqa: E402


def plot_routes(instance: Instance, result: Result, path: str | Path | None = None, ax=None):
    """Draw the depot, each robot's route in its own colour, and mark the crossings.

    Legs follow :meth:`Instance.leg`, so grid shortest paths are drawn as they run.
    """
    if instance.coords is None:
        raise InputError(f"plot: instance {instance.name} has no coordinates to plot")
    if result.solution is None:
        raise InputError(f"plot: {result.solver} found no solution to plot ({result.status.value})")
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(7, 7))
    routes = result.solution.index_routes(instance)
    xy = instance.coords
    colours = plt.get_cmap("tab10" if len(routes) <= 10 else "tab20")
    for k, route in enumerate(routes):
        if not route:
            continue
        tour = [instance.depot, *route, instance.depot]
        colour = colours(k % colours.N)
        for a, b in zip(tour[:-1], tour[1:], strict=True):
            leg = instance.leg(a, b)
            ax.plot(leg[:, 0], leg[:, 1], "-", color=colour, lw=1.4)
        ax.plot(
            xy[route, 0],
            xy[route, 1],
            "o",
            color=colour,
            ms=4,
            label=f"robot {k}: {len(route)} sites, {instance.route_cost(route):.1f}",
        )
    d = instance.depot
    ax.plot(xy[d, 0], xy[d, 1], "ks", ms=9, label="depot")
    pts = crossing_points(instance, routes)
    if len(pts):
        ax.plot(pts[:, 0], pts[:, 1], "rx", ms=10, mew=2, label=f"{len(pts)} crossings")
    mt = result.metrics
    title = f"{instance.name} — {result.solver}"
    if mt is not None:
        title += f": cost {mt.total_cost:.1f}, balance {mt.load_balance:.1f}"
    ax.set_title(title)
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="best")
    if own and path is not None:
        _save(fig, path)
    return ax


def plot_trace(result: Result, path: str | Path | None = None):
    """One panel per trace series (e.g. K-means inertia per iteration, 2-opt cost per move)."""
    series = {k: v for k, v in result.trace.items() if len(v)}
    if not series:
        raise InputError(f"plot: {result.solver} recorded no trace")
    fig, axes = plt.subplots(1, len(series), figsize=(4 * len(series), 3.2), squeeze=False)
    for ax, (key, values) in zip(axes[0], series.items(), strict=True):
        ax.plot(range(len(values)), values, ".-")
        ax.set_title(key, fontsize=9)
        ax.set_xlabel("step")
    fig.tight_layout()
    if path is not None:
        _save(fig, path)
    return fig


def _save(fig, path: str | Path) -> None:
    try:
        fig.savefig(path, dpi=120, bbox_inches="tight")
    except OSError as exc:
        raise InputError(f"{path}: cannot write plot: {exc.strerror}") from None
    finally:
        plt.close(fig)
