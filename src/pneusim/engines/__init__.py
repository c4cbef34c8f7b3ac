"""The engines that integrate the model, and what they share.

- :mod:`~pneusim.engines.options`: :class:`SolverOptions`, which choose the engine and its
  tolerances;
- :mod:`~pneusim.engines.setup`: the set-up of a run both engines start from (initial
  state, constants, waves, step bound, scales);
- :mod:`~pneusim.engines.rules`: the numerical rules both integration loops apply;
- :mod:`~pneusim.engines.driver`: the scenario's steps and a controller's samples, driven
  the same way on either engine;
- :mod:`~pneusim.engines.scipy_engine`: the readable reference, scipy's integrators over the
  right-hand side in Python;
- :mod:`~pneusim.engines.compiled`: the fast engine, the model and its own integrators
  (:mod:`~pneusim.engines.esdirk`, :mod:`~pneusim.engines.ndf`) compiled with numba,
  cached by :mod:`~pneusim.engines.cache`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

from .options import SolverOptions
from .setup import set_up

if TYPE_CHECKING:
    from ..params import System
    from ..scenario import Scenario
    from .compiled import CompiledRun
    from .scipy_engine import ScipyRun


def integrate(system: System, scenario: Scenario, options: SolverOptions, *,
              record: bool = True, cancel: threading.Event | None = None,
              progress: Callable[[float, float], None] | None = None
              ) -> CompiledRun | ScipyRun:
    """Run ``scenario`` on ``system`` with the engine ``options.engine``; the finished run.

    ``record=False`` keeps no time series (the compiled engine only; the scipy engine
    always records). ``cancel``, when set by another thread, ends a compiled run with
    :class:`KeyboardInterrupt` within a few thousand steps. ``progress(t, t_end)`` is
    called every few thousand steps of a compiled run with the time simulated and when the
    run is expected to end (the longest it can last until a cycle has run, then at the pace
    of the cycles run), s. Raises
    :class:`~pneusim.errors.SimulationError` when the integration cannot go on.
    """
    setup = set_up(system, scenario, options)
    if options.engine == "compiled":
        from .compiled import CompiledRun

        return CompiledRun(setup, record=record, cancel=cancel, progress=progress).run()
    from .scipy_engine import ScipyRun

    return ScipyRun(setup).run()


__all__ = ["SolverOptions", "integrate", "set_up"]
