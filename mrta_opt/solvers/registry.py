"""The solver registry: names to solver factories, all loaded through one entry-point group.

Every solver, built-in or not, is an entry point of the group ``mrta_opt.solvers``: its name is
the solver name and it loads a factory (usually a class) whose keyword arguments are the
solver's options. mrta-opt declares its own solvers there too (``pyproject.toml``, the same
table as :data:`BUILTINS`), so a plug-in is found and loaded exactly as a built-in is: on first
use, by name. (From a source tree that was never installed there is no entry-point metadata;
then :data:`BUILTINS` stands in for it.) :func:`register` adds a factory at run time.

A solver can also be tried from a file without packaging it: a name of the form
``path/to/my_solver.py:MySolver`` (:data:`FILE_MARK` in it) loads that file as a module and
takes the attribute, a factory as any other. Such names are not listed by :func:`available`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import inspect
import itertools
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from types import ModuleType
from typing import Any

from ..errors import SolverError
from ..instance import Instance
from ..result import Result
from .base import Progress, Solver, check_capabilities, finalize

ENTRY_POINT_GROUP = "mrta_opt.solvers"

#: What marks a solver name as ``FILE.py:ATTRIBUTE``, a factory in a file of its own.
FILE_MARK = ".py:"

#: Seconds :func:`run` (``mrta_opt.solve``) and ``mrta-opt solve`` give a lower bound by default.
DEFAULT_BOUND_S = 5.0

#: mrta-opt's own solvers as entry points (name -> ``module:attribute``), as
#: ``[project.entry-points."mrta_opt.solvers"]`` in ``pyproject.toml`` declares them (a test
#: keeps the two equal).
BUILTINS = {
    "cluster-2opt": "mrta_opt.solvers.cluster_2opt:ClusterTwoOpt",
    "cluster-ls": "mrta_opt.solvers.cluster_ls:ClusterLS",
    "cvxpy": "mrta_opt.solvers.cvxpy_solver:CvxpySolver",
    "ga": "mrta_opt.solvers.ga:GeneticAlgorithm",
    "greedy": "mrta_opt.solvers.greedy:Greedy",
    "milp": "mrta_opt.solvers.milp:MilpSolver",
    "ortools-routing": "mrta_opt.solvers.ortools_routing:OrToolsRouting",
    "pyvrp": "mrta_opt.solvers.pyvrp_solver:PyVRPSolver",
    "subset-dp": "mrta_opt.solvers.subset_dp:SubsetDP",
    "sweep": "mrta_opt.solvers.sweep:Sweep",
}

Factory = Callable[..., Solver]
_REGISTRY: dict[str, Factory] = {}
#: Entry points found but not loaded yet (a module is imported when its solver is asked for).
_PENDING: dict[str, Any] = {}
_entry_points_loaded = False


def register(name: str, factory: Factory | None = None, *, replace: bool = False):
    """Register ``factory`` under ``name``; usable as a class decorator.

    A class registered gets ``name`` as its ``name`` attribute (what its results say) unless it
    names itself, so the name is written once.

    >>> @register("my-solver")
    ... class MySolver(BaseSolver): ...
    """

    def add(f: Factory) -> Factory:
        if name in _REGISTRY and _REGISTRY[name] is not f and not replace:
            raise SolverError(f"solver: name {name!r} is already registered")
        _name(f, name)
        _REGISTRY[name] = f
        _PENDING.pop(name, None)
        return f

    return add if factory is None else add(factory)


def _name(factory: Any, name: str) -> None:
    """Give a solver class that does not name itself (its own ``name``) its registered name."""
    if inspect.isclass(factory) and not factory.__dict__.get("name"):
        factory.name = name


def unregister(name: str) -> None:
    _REGISTRY.pop(name, None)
    _PENDING.pop(name, None)


class _Target:
    """An entry point of :data:`BUILTINS` where no metadata declares them (a source tree)."""

    def __init__(self, name: str, value: str) -> None:
        self.name, self.value = name, value

    def load(self) -> Any:
        module, _, attr = self.value.partition(":")
        return getattr(importlib.import_module(module), attr)


def _load_entry_points() -> None:
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    from importlib.metadata import entry_points  # scans every installed package: on demand

    _entry_points_loaded = True
    found = {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}
    for name, value in BUILTINS.items():
        found.setdefault(name, _Target(name, value))
    for name, ep in found.items():
        if name not in _REGISTRY:
            _PENDING[name] = ep


def _load(name: str) -> Factory | None:
    """The factory of entry point ``name``, loaded now (a broken one says so when used)."""
    ep = _PENDING.pop(name, None)
    if ep is None:
        return _REGISTRY.get(name)
    try:
        factory = ep.load()
    except Exception as exc:  # a broken plug-in must not break the toolkit
        factory = _broken(name, exc)
    _name(factory, name)
    _REGISTRY[name] = factory
    return factory


def _load_all() -> dict[str, Factory]:
    _load_entry_points()
    for name in list(_PENDING):
        _load(name)
    return _REGISTRY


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
    return {name: _describe(f) for name, f in sorted(_load_all().items())}


def factories() -> dict[str, Factory]:
    """Every registered solver's factory by name (each loaded)."""
    return dict(sorted(_load_all().items()))


def _describe(f: Factory) -> str:
    text = getattr(f, "description", "") or (inspect.getdoc(f) or "").split("\n")[0]
    return text.strip()


def get(name: str) -> Factory:
    """The factory registered as ``name``, or the one ``name = "FILE.py:ATTRIBUTE"`` names."""
    if name in _REGISTRY:  # registered names win over entry points: no need to scan for them
        return _REGISTRY[name]
    if FILE_MARK in name:
        return _from_file(name)
    _load_entry_points()
    factory = _load(name)
    if factory is None:
        known = sorted({*_REGISTRY, *_PENDING})
        raise SolverError(f"solver: unknown solver {name!r}; available: {', '.join(known)}")
    return factory


#: Modules loaded from files, by resolved path and file version (mtime, size): a file is
#: loaded once (make() asks for its factory twice) and again when it changes.
_FILE_MODULES: dict[tuple[str, int, int], ModuleType] = {}
_file_module_count = itertools.count()


def _from_file(spec: str) -> Factory:
    """Load ``FILE.py:ATTRIBUTE`` as a module of its own and return the attribute."""
    head, _, attr = spec.rpartition(FILE_MARK)
    path = Path(head + ".py").expanduser()
    where = f"solver {spec}"
    if not attr.isidentifier():
        raise SolverError(f"{where}: expected FILE.py:ATTRIBUTE, got attribute {attr!r}")
    try:
        path = path.resolve(strict=True)
        stat = path.stat()
    except OSError:
        raise SolverError(f"{where}: no such file {head + '.py'}") from None
    key = (str(path), stat.st_mtime_ns, stat.st_size)
    module = _FILE_MODULES.get(key) or _load_file(path, where)
    _FILE_MODULES[key] = module
    if not hasattr(module, attr):
        names = sorted(
            n
            for n, v in vars(module).items()
            if not n.startswith("_")
            and callable(v)
            and getattr(v, "__module__", "") == module.__name__
        )
        raise SolverError(
            f"{where}: {path} has no attribute {attr!r}"
            + (f"; it defines {', '.join(names)}" if names else "")
        )
    factory = getattr(module, attr)
    if not callable(factory) or (
        inspect.isclass(factory) and not callable(getattr(factory, "solve", None))
    ):
        raise SolverError(
            f"{where}: {attr} in {path} is not a solver: expected a class or callable that "
            "makes an object with `name` and `solve(instance, *, seed, time_limit, progress)`"
        )
    return factory


def _load_file(path: Path, where: str) -> ModuleType:
    """Execute the file at ``path`` as a new module with a name of its own."""
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:12]
    stem = "".join(c if c.isalnum() else "_" for c in path.stem)
    name = f"_mrta_opt_file_solver_{stem}_{digest}_{next(_file_module_count)}"
    module_spec = importlib.util.spec_from_file_location(name, path)
    if module_spec is None or module_spec.loader is None:
        raise SolverError(f"{where}: cannot load {path} as a Python module")
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[name] = module  # dataclasses and pickle look classes up there
    try:
        module_spec.loader.exec_module(module)
    except SyntaxError as exc:
        sys.modules.pop(name, None)
        raise SolverError(f"{where}: {path}, line {exc.lineno}: syntax error: {exc.msg}") from None
    except Exception as exc:
        sys.modules.pop(name, None)
        raise SolverError(
            f"{where}: importing {path} failed: {type(exc).__name__}: {exc}"
        ) from None
    return module


def option_names(name: str) -> list[str]:
    """The options (constructor keywords) of solver ``name``."""
    return _option_names(get(name))


def _option_names(f: Factory) -> list[str]:
    if dataclasses.is_dataclass(f):
        return [fld.name for fld in dataclasses.fields(f) if fld.init]
    params = _parameters(f)
    return [p.name for p in params if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)]


def effective_options(solver: Any, given: Mapping[str, Any]) -> dict[str, Any]:
    """The solver's options as it runs with them: its own (defaults included, as
    ``solver.options()`` gives them) plus any given it does not list; what a row records and
    what ``mrta-opt solve --output`` records."""
    own = getattr(solver, "options", None)
    if callable(own):
        try:
            values = dict(own())
        except Exception:  # a plug-in's options() is its own business: record what was given
            return dict(given)
        return {**values, **{k: v for k, v in given.items() if k not in values}}
    return dict(given)


def make(name: str, **options: Any) -> Solver:
    """Construct solver ``name`` with ``options``; an unknown option is a :class:`SolverError`.

    ``name`` is a registered name or ``FILE.py:ATTRIBUTE`` (see :func:`get`).
    """
    return build(get(name), name, **options)


def build(factory: Factory, label: str, **options: Any) -> Solver:
    """Construct a solver from ``factory`` as :func:`make` does, ``label`` naming it in errors.

    Options the factory does not take are a :class:`SolverError` (unless it takes
    ``**kwargs``), as are its own ``TypeError``/``ValueError`` and an object without ``name``
    and ``solve``.
    """
    known = _option_names(factory)
    unknown = sorted(set(options) - set(known))
    if unknown and not any(p.kind is p.VAR_KEYWORD for p in _parameters(factory)):
        raise SolverError(
            f"solver {label}: unknown option(s) {', '.join(unknown)}; "
            f"options: {', '.join(known) or 'none'}"
        )
    try:
        solver = factory(**options)
    except SolverError:
        raise
    except (TypeError, ValueError) as exc:
        raise SolverError(f"solver {label}: {exc}") from None
    if not callable(getattr(solver, "solve", None)) or not isinstance(
        getattr(solver, "name", None), str
    ):
        raise SolverError(
            f"solver {label}: it made a {type(solver).__name__!r} object, not a solver: a solver"
            " has a str `name` and `solve(instance, *, seed, time_limit, progress) -> Result`"
        )
    return solver


def _parameters(factory: Factory) -> list[inspect.Parameter]:
    try:
        return list(inspect.signature(factory).parameters.values())
    except (TypeError, ValueError):  # a builtin without a signature: options unknown
        return []


def run(
    instance: Instance,
    solver: str | Solver = "cluster-ls",
    *,
    seed: int = 0,
    time_limit: float | None = None,
    progress: Progress | None = None,
    bound: float | None = DEFAULT_BOUND_S,
    uncross: bool = False,
    **options: Any,
) -> Result:
    """Solve ``instance`` with a registered solver (by name; by default ``cluster-ls``, the
    best general-purpose one, as ``mrta-opt solve``) or a solver object.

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
    check_capabilities(solver, instance)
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
