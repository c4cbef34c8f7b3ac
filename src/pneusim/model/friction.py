"""Stick-slip friction (the seed's Fig. 3, Karnopp's model) of a body between two stops.

The same model serves the piston (``F_stick``, ``F_slip``, band ``dV``) and the valve spool
(Coulomb friction ``F_fs`` for both forces, band ``dV_s``).

Karnopp's model, written as the limit it describes: within the velocity band
``|v| < dV`` friction balances the applied force ``F_net`` up to ``F_stick``; beyond the band
it is ``F_slip sign(v)``. A body is therefore in one of three modes:

- ``HELD``: at rest (``v = 0``), stuck by friction or resting against a stop, friction (or
  the stop) balancing ``F_net``. It breaks away when ``|F_net|`` exceeds ``F_stick`` in a
  direction that is free (not into a stop it rests on).
- ``BAND``: breaking away, ``|v| < dV``; friction is ``F_stick`` against ``F_net``'s
  direction ``s``. It slides once ``|v|`` reaches ``dV``; it sticks again if ``s F_net``
  falls back to ``F_stick``.
- ``SLIP``: sliding, ``|v| >= dV``, friction ``F_slip sign(v)``. When ``|v|`` falls back to
  ``dV`` it sticks (``v`` is set to 0, losing at most ``M dV^2 / 2``) if ``|F_net| <=
  F_stick``, else it re-enters the band.

A stop is a hard, inelastic end: reaching it sets ``v = 0`` and the mode to ``HELD``.
``LOCKED`` holds the body for good (the blocked-piston test).

Every switch is an up-crossing (from below zero to zero or above) of one of
:data:`N_EVENTS` event functions, located by the solver, which then restarts the
integration in the new mode. Inactive event functions return -1.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jitable

HELD = 0
BAND = 1
SLIP = 2
LOCKED = 3

KARNOPP = 0
"""Piston friction law: constant sliding friction ``F_slip`` (the seed's)."""
STRIBECK = 1
"""Piston friction law: sliding friction falling from ``F_stick`` to ``F_slip`` with speed."""
LAWS = ("karnopp", "stribeck")
"""The piston friction laws by name, in the order of their codes."""

N_EVENTS = 5
INACTIVE = -1.0


@jitable
def levels(law: int, v: float, P1: float, P2: float, Pa: float, F_stick: float,
           F_slip: float, v_st: float, c_p: float) -> tuple[float, float]:
    """The static and sliding friction ``(F_s, F_c)`` of the piston at speed ``v``, N.

    - Seal friction growing with the pressures: both rise by
      ``dF = c_p (max(P1 - Pa, 0) + max(P2 - Pa, 0))`` (``c_p`` in N/Pa; 0: none).
    - :data:`KARNOPP`: ``F_s = F_stick + dF``, ``F_c = F_slip + dF``.
    - :data:`STRIBECK`: the sliding friction falls with speed from the static level,
      ``F_c = F_slip + dF + (F_stick - F_slip) exp(-(v / v_st)^2)`` (Stribeck velocity
      ``v_st``, m/s); the viscous term ``beta v`` is added elsewhere.

    The modes stay exact: a body sticks and breaks away at ``F_s`` as in Karnopp's model;
    only the force while sliding follows the curve.
    """
    dF = 0.0
    if c_p != 0.0:
        dF = c_p * (max(P1 - Pa, 0.0) + max(P2 - Pa, 0.0))
    F_c = F_slip + dF
    if law == STRIBECK:
        z = v / v_st
        F_c += (F_stick - F_slip) * math.exp(-z * z)
    return F_stick + dF, F_c


@jitable
def friction_force(mode: int, s: float, v: float, F_net: float, F_stick: float,
                   F_slip: float) -> float:
    """Friction force on the body in the given mode, N (positive opposes positive motion).

    ``F_net`` is every other force on the body (viscous damping included); ``s`` the
    breakaway direction in ``BAND``. In ``HELD`` and ``LOCKED`` friction balances ``F_net``
    up to ``F_stick``; a stop (or the lock) takes the rest.
    """
    if mode == SLIP:
        return F_slip if v > 0.0 else -F_slip
    if mode == BAND:
        return F_stick * s
    return max(-F_stick, min(F_stick, F_net))


@jitable
def acceleration(mode: int, s: float, v: float, F_net: float, F_stick: float,
                 F_slip: float, M: float) -> float:
    """Acceleration ``(F_net - F_f) / M`` of the body, m/s^2 (0 while held)."""
    if mode == HELD or mode == LOCKED:
        return 0.0
    return (F_net - friction_force(mode, s, v, F_net, F_stick, F_slip)) / M


@jitable
def karnopp_force(v: float, F_net: float, F_stick: float, F_slip: float, dV: float) -> float:
    """Karnopp's friction force as a plain function of ``v`` and ``F_net``, N.

    Inside the band ``|v| < dV``: ``F_net`` saturated at ``+-F_stick``; outside:
    ``F_slip sign(v)``. The mode machinery above is this function with its band treated
    exactly; it is kept for reference and tests.
    """
    if abs(v) < dV:
        return max(-F_stick, min(F_stick, F_net))
    return F_slip if v > 0.0 else -F_slip


@jitable
def event_values_into(g: np.ndarray, mode: int, s: float, x: float, v: float, F_net: float,
                      x_lo: float, x_hi: float, F_stick: float, dV: float) -> None:
    """Write the body's :data:`N_EVENTS` event functions into ``g``.

    A switch is an up-crossing of one. Index: 0 and 1 break away (``HELD``: forwards,
    backwards) or reach the band edge (``BAND``: ``+dV``, ``-dV``; ``SLIP``: index 0,
    ``|v|`` falls to ``dV``); 2 sticks in the band; 3 and 4 reach the upper and lower stop.

    ``F_net`` is every other force on the body at rest: its viscous damping left out, which
    a body that sticks loses with its speed. Judged with the damping, a body creeping in the
    band towards the point where the force at rest equals ``F_stick`` stuck, broke away at
    once (the damping gone, the force exceeded ``F_stick``) and stuck again, without end: a
    spool centred by its springs after a stroke switched 350 times in half a second.
    """
    for k in range(N_EVENTS):
        g[k] = INACTIVE
    if mode == HELD:
        # A body resting on a stop (to rounding) cannot break away into it.
        tol = 1e-9 * (x_hi - x_lo)
        if x < x_hi - tol:
            g[0] = F_net - F_stick
        if x > x_lo + tol:
            g[1] = -F_net - F_stick
    elif mode == BAND:
        g[0] = v - dV
        g[1] = -v - dV
        g[2] = F_stick - s * F_net
        g[3] = x - x_hi
        g[4] = x_lo - x
    elif mode == SLIP:
        g[0] = dV - (v if v > 0.0 else -v)
        g[3] = x - x_hi
        g[4] = x_lo - x


def event_values(mode: int, s: float, x: float, v: float, F_net: float, x_lo: float,
                 x_hi: float, F_stick: float, dV: float, out: list | None = None) -> list:
    """The body's event functions as a list (see :func:`event_values_into`)."""
    g = np.full(N_EVENTS, INACTIVE)
    event_values_into(g, mode, s, x, v, F_net, x_lo, x_hi, F_stick, dV)
    if out is None:
        return [float(a) for a in g]
    for k in range(N_EVENTS):
        out[k] = float(g[k])
    return out


@jitable
def transition(mode: int, s: float, event: int, v: float, F_net: float,
               F_stick: float) -> tuple[int, float, bool]:
    """New ``(mode, s, stop_velocity)`` after ``event`` fires in ``mode``.

    ``stop_velocity`` is True where the velocity must be set to zero (sticking, a stop).
    ``F_net`` is the force at rest, as in :func:`event_values_into`.
    """
    if mode == HELD:
        return BAND, (1.0 if event == 0 else -1.0), False
    if mode == BAND:
        if event in (0, 1):
            return SLIP, s, False
        return HELD, s, True
    if mode == SLIP:
        if event == 0:
            if abs(F_net) <= F_stick:
                return HELD, s, True
            return BAND, (1.0 if F_net > 0.0 else -1.0), False
        return HELD, s, True
    return mode, s, False


@jitable
def initial_mode(x: float, v: float, F_net: float, x_lo: float, x_hi: float, F_stick: float,
                 dV: float) -> tuple[int, float, float, float]:
    """A mode consistent with a given starting state: ``(mode, s, x, v)``.

    A body on a stop and moving into it is held there (``v := 0``); one inside the band
    sticks (``v := 0``) unless ``|F_net|`` exceeds ``F_stick``, when it is breaking away in
    ``F_net``'s direction; one beyond the band slides; one at rest is held (and may then
    break away, :func:`settle`).
    """
    tol = 1e-9 * (x_hi - x_lo)
    at_hi = x >= x_hi - tol
    at_lo = x <= x_lo + tol
    if (at_hi and v >= 0.0) or (at_lo and v <= 0.0):
        return HELD, 1.0, (x_hi if at_hi else x_lo), 0.0
    if abs(v) >= dV:
        return SLIP, (1.0 if v > 0.0 else -1.0), x, v
    if v != 0.0 and abs(F_net) > F_stick:
        s = 1.0 if F_net > 0.0 else -1.0
        if (at_hi and s > 0.0) or (at_lo and s < 0.0):  # breaking away into the stop
            return HELD, 1.0, (x_hi if at_hi else x_lo), 0.0
        return BAND, s, x, v
    return HELD, 1.0, x, 0.0


@jitable
def restart_mode(mode: int, s: float, v: float, F_net: float, F_rest: float, F_stick: float,
                 F_slip: float, dV: float) -> tuple[int, float, float]:
    """The mode of a moving body made consistent with new forces at a restart: ``(mode, s, v)``.

    A command that changes at a restart (a controller's sample, a new step) changes
    ``F_net`` at once, so a switch whose event function was below zero just before can be
    past zero just after, with no crossing to detect. This applies it directly:

    ``F_net`` is every other force on the body at its speed ``v``, ``F_rest`` the same at
    rest (no viscous damping), which decides sticking as the event functions do
    (:func:`event_values_into`):

    - ``BAND`` with ``s F_rest < F_stick``: the force no longer breaks it away; it sticks
      (``v := 0``, as event 2 would);
    - ``BAND`` with ``s v >= dV`` (at or past the band edge it accelerates towards) and
      still accelerating there (``s F_net > F_stick``): it slides (event 0 or 1). One that
      slows at the edge stays in the band: a body that left ``SLIP`` at ``|v| = dV`` into
      the band because the force at rest exceeds ``F_stick``, while its damping slows it;
      made to slide again, it slowed on below ``dV`` with no crossing left to catch it;
    - ``SLIP`` with ``|v| < dV``, or at ``|v| = dV`` and slowing (``(F_net - F_slip sign v)
      sign v < 0``): event 0's switch, to ``HELD`` (``v := 0``) or back into the band.

    Any other mode is returned unchanged.
    """
    if mode == BAND:
        if s * F_rest < F_stick:
            return HELD, s, 0.0
        if s * v >= dV and s * F_net > F_stick:
            return SLIP, s, v
    elif mode == SLIP:
        sv = 1.0 if v >= 0.0 else -1.0
        if abs(v) < dV or (abs(v) == dV and (F_net - F_slip * sv) * sv < 0.0):
            if abs(F_rest) <= F_stick:
                return HELD, s, 0.0
            return BAND, (1.0 if F_rest > 0.0 else -1.0), v
    return mode, s, v


@jitable
def settle(mode: int, s: float, x: float, F_net: float, x_lo: float, x_hi: float,
           F_stick: float) -> tuple[int, float]:
    """Mode of a held body that must break away at once (``|F_net| > F_stick``, free side)."""
    tol = 1e-9 * (x_hi - x_lo)
    if mode == HELD:
        if F_net > F_stick and x < x_hi - tol:
            return BAND, 1.0
        if -F_net > F_stick and x > x_lo + tol:
            return BAND, -1.0
    return mode, s
