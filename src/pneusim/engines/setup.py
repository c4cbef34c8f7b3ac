"""The set-up both engines start a run from: constants, initial state, waves, bounds, scales.

:func:`set_up` reads a validated system, scenario and options once; the scipy engine and
the compiled engine then integrate from the same :class:`RunSetup`, so they cannot start
from different states or bound their steps differently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import assembly
from ..model.constants import Constants, build_constants
from ..model.layout import difference_scales, state_scales
from ..params import System
from ..scenario import Scenario
from .options import SolverOptions
from .rules import FIRST_STEP


@dataclass(frozen=True)
class RunSetup:
    """Everything a run starts from (arrays are the caller's to copy before changing)."""

    system: System
    scenario: Scenario
    options: SolverOptions
    k: Constants
    """The model's constants."""
    y0: np.ndarray
    """The initial continuous state."""
    d0: np.ndarray
    """The initial discrete state (modes, commands)."""
    w0: np.ndarray
    """The waves of the tubes at rest at the start (empty without tubes)."""
    max_step: float
    """The longest step: ``solver.max_step``, and at most one tube segment's delay, s."""
    first_step: float
    """The first step to try, s."""
    scale: np.ndarray
    """Typical magnitude of each state."""
    fd_scale: np.ndarray
    """Typical size of each state for the Jacobian's differences (per chamber)."""
    atol: np.ndarray
    """Absolute tolerance of each state, ``rtol * scale``."""


def set_up(system: System, scenario: Scenario, options: SolverOptions) -> RunSetup:
    """The set-up of a run of ``scenario`` on ``system``.

    Raises :class:`~pneusim.errors.ScenarioError` for an initial state outside the stroke.
    """
    k = build_constants(system)
    init = scenario.initial.resolve(system)
    y0, d0 = assembly.starting_state(k, init, scenario.locked)
    w0 = assembly.initial_waves(k, init["P1"], init["P2"]) if k.has_tube else np.zeros(0)
    # The delay history must hold the waves a step reads: no step longer than one delay.
    max_step = min(options.max_step, k.tau) if k.has_tube else options.max_step
    scale = state_scales(k)
    return RunSetup(system, scenario, options, k, y0, d0, w0, max_step,
                    min(FIRST_STEP, max_step), scale, difference_scales(k),
                    options.rtol * scale)
