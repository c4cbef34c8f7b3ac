"""pneusim: a simulator of a pneumatic servo drive with bridging of the cylinder chambers.

A double-acting cylinder driven by a proportional 5/3 valve through two tubes, with a 2/2
valve that bridges the two chambers so that air from the chamber being emptied is reused.

Quick use::

    import pneusim
    result = pneusim.simulate()                  # the reference task
    plain, bridged, saving = pneusim.compare()   # with and without bridging
"""

from .analysis import COLUMNS, Result, compare, simulate
from .params import ParameterError, System
from .scenario import Condition, Initial, Scenario, ScenarioError, Step, reference_task
from .solver import SimulationError, SolverOptions

__all__ = [
    "COLUMNS",
    "Condition",
    "Initial",
    "ParameterError",
    "Result",
    "Scenario",
    "ScenarioError",
    "SimulationError",
    "SolverOptions",
    "Step",
    "System",
    "compare",
    "reference_task",
    "simulate",
]

__version__ = "0.1.0"
