"""The solver registry: names to solver factories, built-ins plus entry points.

Third-party packages add solvers through the entry-point group ``mrta_opt.solvers``: each entry
point's name is the solver name and it loads a factory (usually a class) whose keyword arguments
are the solver's options.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Callable
from typing import Any

from ..errors import SolverError
from ..instance import Instance
from ..result import Result
from .base import Progress, Solver, finalize

ENTRY_POINT_GROUP = "mrta_opt.solvers"

#: Seconds :func:`run` (``mrta_opt.solve``) and ``mrta-opt solve`` give a lower bound by default.
DEFAULT_BOUND_S = 5.0

Factory = Callable[..., Solver]
_REGISTRY: dict[str, Factory] = {}
_entry_points_loaded = False


def register(name: str, factory: Factory | None = None, *, replace: bool = False):
    """Register ``factory`` under ``name``; usable as a class decorator.

    >>> @register("my-solver")
    ... class MySolver(BaseSolver): ...
    """

    def add(f: Factory) -> Factory:
        if name in _REGISTRY and _REGISTRY[name] is not f and not replace:
            raise SolverError(f"solver: name {name!r} is already registered")
        _REGISTRY[name] = f
        return f

    return add if factory is None else add(factory)


def unregister(name: str) -> None:
    _REGISTRY.pop(name, None)


def _load_entry_points() -> None:
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    from importlib.metadata import entry_points  # scans every installed package: on demand

    _entry_points_loaded = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in _REGISTRY:
            continue
        try:
            _REGISTRY[ep.name] = ep.load()
        except Exception as exc:  # a broken plug-in must not break the toolkit
            _REGISTRY[ep.name] = _broken(ep.name, exc)


def _broken(name: str, exc: Exception) -> Factory:
    def factory(**_: Any) -> Solver:
        raise SolverError(f"solver: plug-in {name!r} failed to load: {exc}")

    factory.description = f"(failed to load: {exc})"  # type: ignore[attr-defined]
    return factory


def refresh() -> None:
    """Look for entry-point solvers again (after installing a plug-in at run time)."""
    global _entry_points_loaded
    _entry_points_loaded = False
    _load_entry_points()


def available() -> dict[str, str]:
    """Registered solver names with their one-line descriptions, sorted by name."""
    _load_entry_points()
    return {name: _describe(f) for name, f in sorted(_REGISTRY.items())}


def _describe(f: Factory) -> str:
    text = getattr(f, "description", "") or (inspect.getdoc(f) or "").split("\n")[0]
    return text.strip()


def get(name: str) -> Factory:
    if name in _REGISTRY:  # registered names win over entry points: no need to scan for them
        return _REGISTRY[name]
    _load_entry_points()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise SolverError(
            f"solver: unknown solver {name!r}; available: {', '.join(sorted(_REGISTRY))}"
        ) from None


def option_names(name: str) -> list[str]:
    f = get(name)
    if dataclasses.is_dataclass(f):
        return [fld.name for fld in dataclasses.fields(f) if fld.init]
    params = inspect.signature(f).parameters.values()
    return [p.name for p in params if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)]


def make(name: str, **options: Any) -> Solver:
    """Construct solver ``name`` with ``options``; an unknown option is a :class:`SolverError`."""
    factory = get(name)
    known = option_names(name)
    unknown = sorted(set(options) - set(known))
    if unknown and not any(
        p.kind is p.VAR_KEYWORD for p in inspect.signature(factory).parameters.values()
    ):
        raise SolverError(
            f"solver {name}: unknown option(s) {', '.join(unknown)}; "
            f"options: {', '.join(known) or 'none'}"
        )
    try:
        return factory(**options)
    except SolverError:
        raise
    except (TypeError, ValueError) as exc:
        raise SolverError(f"solver {name}: {exc}") from None


def run(
    instance: Instance,
    solver: str | Solver = "cluster-2opt",
    *,
    seed: int = 0,
    time_limit: float | None = None,
    progress: Progress | None = None,
    bound: float | None = DEFAULT_BOUND_S,
    uncross: bool = False,
    **options: Any,
) -> Result:
    """Solve ``instance`` with a registered solver (by name) or a solver object.

    The result is validated and its metrics computed, whatever solver made it. A solution that
    came without a lower bound gets one from :func:`mrta_opt.bounds.lower_bound` within
    ``bound`` seconds (default :data:`DEFAULT_BOUND_S`, as ``mrta-opt solve --bound-time``), so
    ``result.gap`` says how far from optimal it can be; ``bound=None`` or ``0`` skips it. On by
    default because a cost alone does not tell a user whether it is good, and the toolkit exists
    to say so; the bound costs about 0.1 s at 50 sites and at most ``bound`` seconds at any size,
    is not part of ``runtime_s`` and not charged to ``time_limit``: turn it off when timing many
    solves or when the optimum is known. With ``uncross``, crossings between robots are removed
    afterwards by tail exchanges within the budgets (:func:`mrta_opt.search.uncross.uncross`).
    """
    if isinstance(solver, str):
        solver = make(solver, **options)
    elif options:
        raise SolverError("options: pass options by solver name, or construct the solver yourself")
    result = solver.solve(instance, seed=seed, time_limit=time_limit, progress=progress)
    if not result.solver:
        result.solver = getattr(solver, "name", type(solver).__name__)
    if result.seed is None:
        result.seed = seed
    if uncross:
        from ..search.uncross import uncross_result

        result = uncross_result(instance, result)
    if bound and result.solution is not None and result.lower_bound is None:
        from ..bounds import lower_bound

        result.lower_bound = lower_bound(instance, time_limit=bound)
    return finalize(instance, result)
