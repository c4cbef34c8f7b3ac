"""The numerical rules both integration loops apply, each written once.

The scipy engine calls these from Python, the compiled engine from machine code (they are
``jitable``); a rule changed here changes both engines alike.

- A stretch of held commands is integrated to its end or to the end of the bridge's
  opening ramp, whichever comes first (:func:`span_bound`): the ramp's corner is a kink in
  the right-hand side. A stretch shorter than :func:`negligible` is skipped.
- The tubes' delay history holds the waves and their slopes (a one-sided difference over
  :func:`slope_step`) at the accepted steps, and a step may change the waves the tubes send
  by at most :data:`WAVE_STEP` of the supply pressure
  (:func:`wave_change`, :func:`wave_rejects`); a rejected step is retried shorter
  (:func:`wave_retry_factor`) and the next step may grow only as far as the waves allow
  (:func:`wave_growth`). The history's cubic over a step must also meet the waves sent
  inside it (at the stages, or the dense output's middle) within the tolerance of a
  chamber's pressure (:func:`pneusim.model.tubes.history_misfit`,
  :func:`misfit_rejects`, :func:`misfit_factor`): to the integrator's error estimate the
  arriving waves are a given input, so without this a front ringing in a tube is smeared
  by the history, unseen, however tight the tolerance on the states.
- Switches at one instant over and over are chattering (Zeno behaviour): more than
  :data:`MAX_SAME_TIME_EVENTS` in a row end the run (:func:`same_time_events`).
- Jacobians are forward differences with the step :func:`fd_step`.
- Why a run failed is said in the words of :data:`REASONS`.
"""

from __future__ import annotations

import numpy as np

from ..model import assembly
from ..model._jit import jitable
from ..model.constants import Constants
from ..model.layout import STATE_PROBLEMS
from ..model.tubes import WAVE_H_MIN, WAVE_STEP

FIRST_STEP = 1e-5
"""The first step a run tries, s (at most the longest step)."""
SAME_TIME = 1e-12
"""Two switches closer than this (s) happen at one instant."""
MAX_SAME_TIME_EVENTS = 50
"""More switches than this in a row at one instant end the run as chattering."""

E_MAXSTEPS = 4
E_STEPSIZE = 5
E_CHATTER = 6
REASONS = {
    **STATE_PROBLEMS,
    E_MAXSTEPS: "more than the allowed number of integration steps",
    E_STEPSIZE: "the step size fell below the smallest the integrator can take",
    E_CHATTER: "switching without end (chattering)",
}
"""Why a run cannot go on, by status code (the state's problems of
:data:`pneusim.model.layout.STATE_PROBLEMS`, then the integrator's)."""


@jitable
def negligible(t: float, t_bound: float) -> bool:
    """Whether the stretch from ``t`` to ``t_bound`` is too short to integrate."""
    return t_bound - t <= 1e-12 * max(1.0, abs(t_bound))


@jitable
def span_bound(t: float, t_end: float, d: np.ndarray, k: Constants) -> float:
    """Where the integration from ``t`` must stop: ``t_end``, or the end of the bridge ramp."""
    ramp = assembly.bridge_ramp_end(d, k)
    if t < ramp < t_end:
        return ramp
    return t_end


@jitable
def wave_change(w: np.ndarray, w_last: np.ndarray, n: int, Ps: float) -> float:
    """Largest change of the ``n`` waves ``w`` from the last stored ``w_last``, per ``Ps``."""
    dw = 0.0
    for j in range(n):
        dw = max(dw, abs(w[j] - w_last[j]))
    return dw / Ps


@jitable
def wave_may_shorten(h: float, tau: float) -> bool:
    """Whether a step of ``h`` may still be shortened for the tubes' waves or their history.

    Not below :data:`WAVE_H_MIN` of a segment's delay ``tau``.
    """
    return h > WAVE_H_MIN * tau


@jitable
def wave_rejects(dw: float, h: float, tau: float) -> bool:
    """Whether a step of ``h`` that changed the waves by ``dw`` (per Ps) is too long."""
    return dw > WAVE_STEP and wave_may_shorten(h, tau)


@jitable
def wave_retry_factor(dw: float) -> float:
    """By how much to shorten a step the waves rejected."""
    return max(0.1, 0.9 * WAVE_STEP / dw)


@jitable
def wave_growth(dw: float) -> float:
    """The most the next step may grow after one that changed the waves by ``dw``."""
    return max(0.2, 0.9 * WAVE_STEP / dw) if dw > 0.0 else 5.0


@jitable
def misfit_rejects(misfit: float, h: float, tau: float) -> bool:
    """Whether a step of ``h`` whose history misses its stages' waves by ``misfit`` is too long.

    ``misfit`` per tolerance (:func:`pneusim.model.tubes.history_misfit`).
    """
    return misfit > 1.0 and wave_may_shorten(h, tau)


@jitable
def misfit_factor(misfit: float) -> float:
    """By how much to scale the step after a history ``misfit`` (per tolerance) over it.

    The cubic's error falls with the fourth power of the step.
    """
    if misfit <= 0.0:
        return 5.0
    return min(5.0, max(0.2, 0.9 * misfit ** -0.25))


@jitable
def slope_step(h: float, t: float) -> float:
    """The time step of the waves' slopes' difference at ``t``, next to a step ``h`` long, s.

    ``1e-4 h``: its truncation error is then some ten thousand times below the interpolation
    error of a linear history of the same step, while the node solves' rounding (``1e-13``
    of the pressure, :func:`pneusim.model.tubes.valve_end_node`) stays below ``1e-9`` of the
    waves' size; at least ``1e-10`` of the time. A step's end takes the difference
    backwards (the slope of the step), a restart forwards (that of the new modes): neither
    reads the delay history past its last time.
    """
    return max(1e-4 * h, 1e-10 * max(1.0, abs(t)))


@jitable
def may_shorten(h: float, t: float) -> bool:
    """Whether a step of ``h`` at ``t`` that led to an impossible state may be retried shorter.

    Below a step of 1e-12 of the time (or of a second) the state is taken as the run's end.
    """
    return h > 1e-12 * max(1.0, abs(t))


@jitable
def same_time_events(te: float, t_last: float, count: int) -> int:
    """How many switches in a row have happened at one instant, with one more at ``te``."""
    return count + 1 if te - t_last < SAME_TIME else 0


@jitable
def fd_step(yj: float, scale_j: float) -> float:
    """The forward-difference step for a Jacobian column of a state of value ``yj``."""
    return 1.5e-8 * max(abs(yj), scale_j)


def out_of_time(max_seconds: float, steps: int, dt: float, rejected: int | None,
                events: int) -> str:
    """Why a run spent its wall-clock budget, from what its last stretch of steps did.

    ``steps``, ``rejected`` (None where the engine does not count them) and ``events``
    were accepted, rejected and switched in the last ``dt`` seconds of simulated time.
    """
    text = f"the wall-clock budget of {max_seconds:g} s (solver.max_seconds) ran out"
    if steps <= 0:
        return text + "; no step was accepted in the last stretch: the integrator is stuck"
    h = dt / steps
    text += f"; the last {steps} steps averaged {h:.3g} s"
    if rejected is not None:
        text += f", {100.0 * rejected / (steps + rejected):.0f} % of the attempts rejected"
        if rejected > steps:
            return text + (": Newton keeps failing, a very stiff state (a tiny dead volume "
                           "or tube behind a large valve) or a kink it keeps stepping into")
    if events > 0.2 * steps:
        return text + (f", {events} switches: a stop or stick-slip mode switching almost "
                       "every step")
    if h < 1e-6:
        return text + ": the steps are tiny, a very stiff or very fast state"
    return text + (": the run is long for its budget (raise solver.max_seconds, or loosen "
                   "solver.rtol)")
