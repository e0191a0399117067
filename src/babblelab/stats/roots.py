"""Brent's root finder exactly as ``scipy.optimize.brentq`` runs it, without importing scipy.optimize.

``brentq`` is a thin check around a compiled routine in ``scipy.optimize._zeros``. Importing
``scipy.optimize`` for it loads the whole package (sparse matrices, spatial, linear algebra, FFT:
about 0.15 s of CPU, a quarter of what ``babblelab simulate`` spends outside the simulation) for
one interval of Hedges' g. The compiled module needs nothing from its package, so it is loaded on
its own; the roots are the same numbers because the same code finds them (tested against brentq).
If it cannot be loaded that way (another SciPy), ``scipy.optimize.brentq`` itself runs.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import importlib.util
import math
import sys
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path

COMPILED_BRENT = "scipy.optimize._zeros"


def brent_root(function: Callable[[float], float], low: float, high: float, xtol: float, rtol: float,
               maxiter: int) -> float:
    """The root of ``function`` between ``low`` and ``high`` (their values differ in sign), as
    ``scipy.optimize.brentq(function, low, high, xtol=xtol, rtol=rtol, maxiter=maxiter)`` finds it."""
    return _brent()(_refusing_nan(function), low, high, xtol, rtol, maxiter)


def _refusing_nan(function: Callable[[float], float]) -> Callable[[float], float]:
    """``function``, raising where it is NaN: brentq does the same, since Brent's steps cannot use NaN."""
    def checked(x: float) -> float:
        value = function(x)
        if math.isnan(value):
            raise ValueError(f"the function is NaN at {x}, so no root can be found")
        return value

    return checked


@lru_cache(maxsize=1)
def _brent() -> Callable[..., float]:
    try:
        routine = _compiled_module(COMPILED_BRENT)._brentq
    except (ImportError, OSError, AttributeError):
        from scipy.optimize import brentq

        return lambda f, a, b, xtol, rtol, maxiter: brentq(f, a, b, xtol=xtol, rtol=rtol, maxiter=maxiter)
    return lambda f, a, b, xtol, rtol, maxiter: routine(f, a, b, xtol, rtol, maxiter, (), False, True)


def _compiled_module(name: str):
    """The compiled module ``name`` (an extension file), loaded without running its package's
    ``__init__``; registered under its own name, so a later import of the package reuses it."""
    if name in sys.modules:
        return sys.modules[name]
    package, _, leaf = name.rpartition(".")
    top, *inner = package.split(".")
    folder = Path(importlib.import_module(top).__path__[0], *inner)
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = folder / f"{leaf}{suffix}"
        if path.is_file():
            loader = importlib.machinery.ExtensionFileLoader(name, str(path))
            spec = importlib.util.spec_from_file_location(name, path, loader=loader)
            assert spec is not None  # a file location with a loader always gives a spec
            module = importlib.util.module_from_spec(spec)
            loader.exec_module(module)
            sys.modules[name] = module
            return module
    raise ImportError(f"no compiled module {name} in {folder}")
