"""How a run is integrated: the engine, its method and tolerances, the output grid.

Validated like the parameters (``solver.NAME`` in files and on the command line).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..params import Component, param

METHODS = ("Radau", "BDF", "LSODA", "RK45", "DOP853")
"""scipy's integration methods the scipy engine offers."""
ENGINES = ("scipy", "compiled")
SCHEMES = ("trbdf2", "esdirk3", "esdirk4", "bdf")
"""The compiled engine's integrators (:mod:`pneusim.engines.esdirk`, :mod:`pneusim.engines.ndf`)."""


@dataclass(frozen=True)
class SolverOptions(Component):
    """How to integrate: engine, method, tolerances, step limits and the output grid."""

    part = "solver"

    engine: str = param("compiled", "-", "integration engine: the compiled one, or scipy's "
                        "integrators (the readable reference)", choices=ENGINES)
    method: str = param("Radau", "-", "scipy integration method (engine scipy)",
                        choices=METHODS)
    scheme: str = param("trbdf2", "-", "the compiled engine's integrator: TR-BDF2 (order 2), "
                        "ESDIRK3(2)4L[2]SA (order 3), ESDIRK4(3)6L[2]SA (order 4; fewer "
                        "steps at tight rtol) or the variable-order NDF of orders 1-5 "
                        "(bdf); engine compiled", choices=SCHEMES)
    rtol: float = param(1e-6, "-", "relative tolerance (atol = rtol x typical state size)",
                        gt=0, lt=0.1)
    max_step: float = param(1e-2, "s", "largest integration step (also at most one tube "
                            "segment's delay)", gt=0)
    dt_out: float = param(1e-3, "s", "spacing of the output time grid", gt=0)
    max_steps: int = param(2_000_000, "-", "most integration steps before a run is abandoned",
                           ge=1, le=1e12, integer=True)
    max_rows: int = param(500_000, "-", "most rows of time series a run may keep (a longer "
                          "run needs a larger dt_out)", ge=1, le=1e9, integer=True)
    max_seconds: float = param(600.0, "s", "most wall-clock time a run may take; a run that "
                               "needs more ends with a diagnosis", gt=0, le=1e6)
