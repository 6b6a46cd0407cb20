"""Compiled kernels without paying for numba at import time.

Importing numba takes about 0.3 s, more than the rest of the package; a command that never runs a
compiled kernel (``mrta-opt solvers``, a greedy solve) should not pay it. :func:`njit` is
numba's decorator applied on the first call, and :func:`lazy_module` imports a module of numba
kernels on the first attribute access. Solvers load what they need in
:meth:`mrta_opt.solvers.BaseSolver.prepare`, before their clock starts.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable
from types import ModuleType
from typing import Any


class _LazyJit:
    """A function compiled by ``numba.njit(**options)`` when first called."""

    def __init__(self, func: Callable, options: dict[str, Any]) -> None:
        functools.update_wrapper(self, func)
        self.py_func = func
        self._options = options
        self._compiled: Callable | None = None

    def compiled(self) -> Callable:
        """The numba dispatcher (the plain function if numba is not installed)."""
        if self._compiled is None:
            try:
                from numba import njit as numba_njit
            except ImportError:  # pragma: no cover - numba is a dependency
                self._compiled = self.py_func
            else:
                self._compiled = numba_njit(**self._options)(self.py_func)
        return self._compiled

    def __call__(self, *args: Any) -> Any:
        return self.compiled()(*args)


def njit(**options: Any) -> Callable[[Callable], _LazyJit]:
    """``numba.njit(**options)``, applied on the first call. For kernels called from Python
    only: a numba kernel that calls another must see a real numba dispatcher (put such kernels
    in one module and import it with :func:`lazy_module`)."""
    return lambda func: _LazyJit(func, options)


class _LazyModule(ModuleType):
    def __getattr__(self, attr: str) -> Any:
        module = importlib.import_module(self.__name__)
        self.__dict__.update(vars(module))  # later lookups skip this method
        return getattr(module, attr)


def lazy_module(name: str) -> ModuleType:
    """A stand-in for module ``name`` that imports it on the first attribute access."""
    return _LazyModule(name)
