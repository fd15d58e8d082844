"""escape: noise-induced escape under Poisson shot noise (simulation and WKB theory).

Public API (re-exported explicitly)::

    Problem, Cubic, Washboard       problem description (escape.problem, escape.potential)
    SimulationResult                outcome of one run (escape.result)
    simulate                        run the Warp escape kernel (escape.simulate)
"""

from __future__ import annotations

from importlib import import_module

from .potential import Cubic, Washboard
from .problem import Problem
from .result import SimulationResult

__version__ = "0.4.0"

__all__ = ["Cubic", "Problem", "SimulationResult", "Washboard", "simulate", "__version__"]


def __getattr__(name: str):
    # Import Warp lazily: theory-only use (escape.wkb, escape.fit) never loads it.
    if name == "simulate":
        return import_module(".simulate", __name__).simulate
    raise AttributeError(f"module 'escape' has no attribute {name!r}")
