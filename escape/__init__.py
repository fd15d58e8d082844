"""escape: noise-induced escape under Poisson shot noise (simulation and WKB theory).

Public API (re-exported explicitly)::

    Problem, Cubic, Washboard       problem description (escape.problem, escape.potential)
    SimulationResult                outcome of one run (escape.result)
    run_simulation                  run the Warp escape kernel: escape.simulate.simulate

Every other public name is a submodule (``escape.simulate``, ``escape.wkb``, ``escape.archive``,
...), and no name of the package root is also a submodule: ``escape.simulate`` is always the
module, however it is reached. ``run_simulation`` is loaded on first use, so ``import escape``
and theory-only use (``escape.wkb``, ``escape.fit``) never load Warp.
"""

from __future__ import annotations

from importlib import import_module

from .potential import Cubic, Washboard
from .problem import Problem
from .result import SimulationResult

__version__ = "0.4.0"

__all__ = ["Cubic", "Problem", "SimulationResult", "Washboard", "run_simulation", "__version__"]

#: Root names loaded on first access: name -> (submodule, attribute).
_LAZY = {"run_simulation": ("simulate", "simulate")}


def __getattr__(name: str):
    # Import Warp lazily: theory-only use (escape.wkb, escape.fit) never loads it.
    if name in _LAZY:
        module, attr = _LAZY[name]
        value = getattr(import_module(f".{module}", __name__), attr)
        globals()[name] = value
        return value
    if not name.startswith("_"):
        try:  # a submodule not imported yet (escape.simulate, escape.wkb, ...): the module
            return import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
    raise AttributeError(f"module 'escape' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
