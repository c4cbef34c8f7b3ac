"""Integration of the assembled hybrid system across every discontinuity.

The plant is smooth between switches; every switch is located and the integration is
restarted there with the new discrete state:

- the piston's and the spool's stick-slip modes and their stops (:mod:`pneusim.friction`),
  found as up-crossings of event functions and located on the solver's dense output;
- a step's ``until`` condition, likewise; a step's duration, its timeout and the end of the
  bridge's opening ramp, as the integrator's end time;
- valve and bridge commands, which change only at step boundaries.

The transport delay of the tubes reads the waves of the accepted past from a
:class:`~pneusim.tubes.WaveHistory`; every step is at most one segment delay long, so no
stage of any step can ask for a value not yet computed.

The integrator is one of scipy's (``Radau`` by default; ``BDF``, ``LSODA`` and the explicit
``RK45``/``DOP853`` for comparison). A failed step, a non-finite or non-physical state, or
more than ``max_steps`` steps end the run with :class:`SimulationError`, naming the time
and the state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from . import bridging_valve, friction
from . import system as sysm
from .control import Measurement, read_command
from .params import Component, System, param
from .scenario import Condition, Scenario, Step
from .system import (
    D_BCMD,
    D_BSTART,
    D_PMODE,
    D_PS,
    D_SMODE,
    D_TCMD,
    D_U,
    I_M1,
    I_M2,
    I_U1,
    I_U2,
    I_V,
    I_VS,
    I_X,
    I_XS,
    ND,
    NO,
    NY,
    Constants,
)
from .tubes import WAVE_H_MIN, WAVE_STEP, WaveHistory

METHODS = ("Radau", "BDF", "LSODA", "RK45", "DOP853")
ENGINES = ("scipy", "compiled")


class SimulationError(RuntimeError):
    """The integration could not go on; the message names the time and the state."""

    def __init__(self, reason: str, t: float, y: np.ndarray | None = None) -> None:
        self.t = t
        self.y = None if y is None else np.array(y)
        self.reason = reason
        text = f"simulation failed at t = {t:.6g} s: {reason}"
        if y is not None:
            names = sysm.STATE_NAMES[:8]
            text += "; state " + ", ".join(f"{n}={y[i]:.6g}" for i, n in enumerate(names))
        super().__init__(text)


@dataclass(frozen=True)
class SolverOptions(Component):
    """How to integrate: engine, method, tolerances, step limits and the output grid.

    Validated like the parameters (``solver.NAME`` in files and on the command line).
    """

    part = "solver"

    engine: str = param("compiled", "-", "integration engine: the compiled one, or scipy's "
                        "integrators (the readable reference)", choices=ENGINES)
    method: str = param("Radau", "-", "scipy integration method (engine scipy)",
                        choices=METHODS)
    rtol: float = param(1e-6, "-", "relative tolerance (atol = rtol x typical state size)",
                        gt=0, lt=0.1)
    max_step: float = param(1e-2, "s", "largest integration step (also at most one tube "
                            "segment's delay)", gt=0)
    dt_out: float = param(1e-3, "s", "spacing of the output time grid", gt=0)
    max_steps: int = param(2_000_000, "-", "most integration steps before a run is abandoned",
                           ge=1, integer=True)
    max_rows: int = param(500_000, "-", "most rows of time series a run may keep (a longer "
                          "run needs a larger dt_out)", ge=1, integer=True)


def state_scales(k: Constants) -> np.ndarray:
    """Typical magnitude of each state, for the absolute tolerance ``atol = rtol * scale``."""
    m_ref = k.Ps * (k.V01 + k.V02 + k.A1 * k.L) / (k.R * k.T_w)
    s = np.empty(NY)
    s[I_X] = k.L
    s[I_V] = 0.1
    s[I_XS] = k.x_s_max
    s[I_VS] = 0.1
    s[I_M1] = s[I_M2] = m_ref
    s[I_U1] = s[I_U2] = m_ref * k.R / (k.kappa - 1.0) * k.T_w
    s[8:15] = m_ref
    s[15:17] = m_ref * k.R * k.T_w
    return s


N_DYN = 8
"""The states that feed back: the quadratures (rows 8-16) enter no derivative."""


@dataclass
class StepRecord:
    """What happened in one step of the scenario."""

    index: int
    name: str
    phase: str
    t_start: float
    t_end: float
    ended_by: str
    """``duration``, ``condition`` or ``timeout``."""
    y_start: np.ndarray
    y_end: np.ndarray
    d_start: np.ndarray
    """The discrete state (modes, commands) when the step began."""


class _Run:
    """One simulation: the state, the history, the recorded output."""

    def __init__(self, system: System, scenario: Scenario, options: SolverOptions) -> None:
        self.system = system
        self.scenario = scenario
        self.opt = options
        self.k = sysm.build_constants(system)
        k = self.k
        init = scenario.initial.resolve(system)
        y = np.zeros(NY)
        y[I_X] = init["x"]
        y[I_V] = 0.0 if scenario.locked else init["v"]
        y[I_XS] = init["x_s"]
        sysm.initial_state(y, k, init["P1"], init["T1"], init["P2"], init["T2"])
        d = np.zeros(ND)
        if scenario.locked:
            d[D_PMODE] = friction.LOCKED
        else:
            F = sysm.net_piston_force(y, y[I_V], k)
            mode, s, y[I_X], y[I_V] = friction.initial_mode(y[I_X], y[I_V], F, -0.5 * k.L,
                                                            0.5 * k.L, k.F_stick, k.dV)
            d[D_PMODE], d[D_PS] = mode, s
            sysm.initial_state(y, k, init["P1"], init["T1"], init["P2"], init["T2"])
        d[D_SMODE] = friction.HELD
        self.y0 = y.copy()
        self.y = y
        self.d = d
        self.t = 0.0
        self.hist = WaveHistory(0.0, sysm.initial_waves(k, init["P1"], init["P2"])) \
            if k.has_tube else None
        self.max_step = options.max_step
        if k.has_tube:
            self.max_step = min(self.max_step, k.tau)
        self.scale = state_scales(k)
        self.atol = options.rtol * self.scale
        self.n_steps = 0
        self.n_fev = 0
        self.h_last = 1e-5
        self.wave_step = self.max_step
        self._dy = np.zeros(NY)
        self._no_t = np.zeros(1)
        self._no_w = np.zeros((1, 1))
        self._out = np.zeros(NO)
        self._w = np.zeros(sysm.n_waves(k))
        self.rows_t: list[float] = []
        self.rows_y: list[np.ndarray] = []
        self.rows_o: list[np.ndarray] = []
        self.rows_d: list[np.ndarray] = []
        self.rows_step: list[int] = []
        self.n_out = 1
        self.step_index = 0
        self.steps: list[StepRecord] = []
        self.n_events = 0
        self.cond: tuple[int, float, float] | None = None
        self.level = False
        self.samples: list[Sample] = []

    # --- model calls -----------------------------------------------------------------
    def _hist(self) -> tuple[np.ndarray, np.ndarray, int]:
        h = self.hist
        return (h.t, h.w, h.n) if h is not None else (self._no_t, self._no_w, 0)

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        self.n_fev += 1
        dy = np.empty(NY)
        sysm.evaluate(t, y, self.k, self.d, *self._hist(), dy, self._out)
        return dy

    def jac(self, t: float, y: np.ndarray) -> np.ndarray:
        """Forward-difference Jacobian over the states that feed back (columns 0-7)."""
        J = np.zeros((NY, NY))
        f0 = self.rhs(t, y)
        yp = np.array(y, dtype=float)
        for j in range(N_DYN):
            h = 1.5e-8 * max(abs(yp[j]), self.scale[j])
            keep = yp[j]
            yp[j] = keep + h
            J[:, j] = (self.rhs(t, yp) - f0) / h
            yp[j] = keep
        return J

    def outputs(self, t: float, y: np.ndarray) -> np.ndarray:
        out = np.empty(NO)
        sysm.evaluate(t, y, self.k, self.d, *self._hist(), self._dy, out)
        return out

    def wave_change(self, t: float, y: np.ndarray) -> float:
        """Largest change of the waves sent at ``(t, y)`` from the last stored, per ``Ps``."""
        out = self.outputs(t, y)
        sysm.emitted_waves(t, self.k, self.hist.t, self.hist.w, self.hist.n, out, self._w)
        return float(np.max(np.abs(self._w - self.hist.w[self.hist.n - 1]))) / self.k.Ps

    def store_waves(self, t: float, y: np.ndarray) -> None:
        if self.hist is None:
            return
        out = self.outputs(t, y)
        sysm.emitted_waves(t, self.k, self.hist.t, self.hist.w, self.hist.n, out, self._w)
        self.hist.append(t, self._w)

    def events(self, y: np.ndarray) -> np.ndarray:
        g = np.full(2 * friction.N_EVENTS + 1, friction.INACTIVE)
        sysm.body_events(y, self.k, self.d, g)
        g[-1] = self.condition_value(y)
        return g

    def condition_value(self, y: np.ndarray) -> float:
        if self.cond is None:
            return friction.INACTIVE
        signal, sign, threshold = self.cond
        return sign * (signal_value(signal, y, self.d, self.k) - threshold)

    # --- recording ---------------------------------------------------------------------
    def record(self, t: float, y: np.ndarray) -> None:
        self.rows_t.append(t)
        self.rows_y.append(np.array(y))
        self.rows_o.append(self.outputs(t, y))
        self.rows_d.append(self.d.copy())
        self.rows_step.append(self.step_index)

    def record_span(self, t_a: float, t_b: float, dense) -> None:
        """Record the output grid points in ``(t_a, t_b]``."""
        while self.n_out * self.opt.dt_out <= t_b:
            tg = self.n_out * self.opt.dt_out
            if tg > t_a:
                self.record(tg, dense(tg))
            self.n_out += 1

    # --- checks ------------------------------------------------------------------------
    def check(self, t: float, y: np.ndarray) -> None:
        if not np.all(np.isfinite(y)):
            raise SimulationError("the state is not finite", t, y)
        if y[I_M1] <= 0 or y[I_M2] <= 0:
            raise SimulationError("a chamber pressure fell to zero or below", t, y)
        if y[I_U1] <= 0 or y[I_U2] <= 0:
            raise SimulationError("a chamber temperature fell to zero or below", t, y)

    # --- discrete transitions ----------------------------------------------------------
    def settle(self, y: np.ndarray) -> None:
        sysm.settle_modes(y, self.d, self.k)

    def apply_body_event(self, ie: int, y: np.ndarray) -> None:
        sysm.apply_body_event(ie, y, self.d, self.k)

    # --- integration -------------------------------------------------------------------
    def make_solver(self, t: float, y: np.ndarray, t_bound: float):
        from scipy import integrate  # only this engine needs scipy: import it late

        cls = getattr(integrate, self.opt.method)
        max_step = min(self.max_step, self.wave_step)
        first = min(max_step, self.h_last, 0.5 * (t_bound - t))
        kw = {"rtol": self.opt.rtol, "atol": self.atol, "max_step": max_step,
              "first_step": first}
        if self.opt.method in ("Radau", "BDF"):
            kw["jac"] = self.jac
        return cls(self.rhs, t, y, t_bound, **kw)

    def integrate_to(self, t_end: float) -> str:
        """Integrate until ``t_end`` or the step's condition; returns what ended it."""
        k = self.k
        same_time_events = 0
        while self.t < t_end:
            t_bound = t_end
            ramp = bridging_valve.ramp_end(self.d[D_TCMD], self.d[D_BCMD], self.d[D_BSTART],
                                           k.t_sw)
            if self.t < ramp < t_bound:
                t_bound = ramp
            if t_bound - self.t <= 1e-12 * max(1.0, abs(t_bound)):
                self.t = t_bound
                continue
            solver = self.make_solver(self.t, self.y, t_bound)
            g_old = self.events(self.y)
            t_old = self.t
            y_old = np.array(self.y)
            while True:
                self.n_steps += 1
                if self.n_steps > self.opt.max_steps:
                    raise SimulationError(
                        f"more than {self.opt.max_steps} integration steps", solver.t, solver.y
                    )
                try:
                    message = solver.step()
                except (RuntimeError, ValueError, ZeroDivisionError, OverflowError) as exc:
                    raise SimulationError(str(exc), solver.t, solver.y) from exc
                if solver.status == "failed":
                    raise SimulationError(f"the integrator failed ({message})", solver.t,
                                          solver.y)
                t_new = solver.t
                y_new = solver.y
                if solver.step_size is not None and solver.step_size > 0:
                    self.h_last = solver.step_size
                self.check(t_new, y_new)
                if self.hist is not None:
                    # The delay history is linear between steps: bound how much a step may
                    # change the waves the tubes send (as the compiled engine does).
                    h = t_new - t_old
                    dw = self.wave_change(t_new, y_new)
                    if dw > WAVE_STEP and h > WAVE_H_MIN * k.tau:
                        self.wave_step = h * max(0.1, 0.9 * WAVE_STEP / dw)
                        self.h_last = self.wave_step
                        self.t, self.y = t_old, y_old
                        break
                    grow = 0.9 * WAVE_STEP / dw if dw > 0.0 else 5.0
                    self.wave_step = min(self.max_step, h * min(5.0, max(0.2, grow)))
                    solver.max_step = self.wave_step
                dense = solver.dense_output()
                g_new = self.events(y_new)
                hit = np.nonzero((g_old < 0.0) & (g_new >= 0.0))[0]
                if hit.size:
                    te, ie = self.locate(dense, hit, t_old, t_new)
                    ye = np.array(dense(te))
                    self.check(te, ye)
                    self.record_span(t_old, te, dense)
                    self.store_waves(te, ye)
                    same_time_events = same_time_events + 1 if te - self.t < 1e-12 else 0
                    if same_time_events > 50:
                        raise SimulationError("switching without end (chattering)", te, ye)
                    self.t = te
                    self.y = ye
                    self.n_events += 1
                    if ie == 2 * friction.N_EVENTS:
                        return "condition"
                    g_pre = self.condition_value(self.y)
                    self.apply_body_event(int(ie), self.y)
                    self.settle(self.y)
                    if condition_jumped(g_pre, self.condition_value(self.y), self.level):
                        return "condition"
                    break
                self.record_span(t_old, t_new, dense)
                self.store_waves(t_new, y_new)
                g_old = g_new
                t_old = t_new
                y_old = np.array(y_new)
                if solver.status == "finished":
                    self.t = t_new
                    self.y = np.array(y_new)
                    break
        return "time"

    def locate(self, dense, hit: np.ndarray, t_a: float, t_b: float) -> tuple[float, int]:
        """Earliest zero crossing among the events ``hit`` in ``[t_a, t_b]``."""
        from scipy import optimize

        best_t, best_i = t_b, int(hit[0])
        for i in hit:
            def g(t: float, i: int = int(i)) -> float:
                return self.events(dense(t))[i]
            ga = g(t_a)
            if ga >= 0.0:
                te = t_a
            else:
                te = optimize.brentq(g, t_a, t_b, xtol=1e-13, rtol=4 * np.finfo(float).eps)
                # Take the right end of the bracket so the event has fired.
                if g(te) < 0.0:
                    te = min(t_b, te + 1e-13)
            if te < best_t:
                best_t, best_i = te, int(i)
        return best_t, best_i

    # --- the interface the scenario driver uses (see :func:`drive`) ---------------------
    def command(self, u: float, bridge: int) -> None:
        """Set the valve command (NaN: keep) and the bridge (-1 keep, 0 close, 1 open)."""
        sysm.set_commands(self.t, self.y, self.d, self.k, u, bridge)

    def advance(self, t_end: float, cond: tuple[int, float, float] | None,
                level: bool = False) -> bool:
        """Integrate to ``t_end`` or the condition; whether the condition ended it.

        ``level``: the condition holds whenever its value is >= 0 (``>=``, ``<=``), not
        only when it crosses zero.
        """
        self.cond = cond
        self.level = level
        try:
            return self.integrate_to(t_end) == "condition"
        finally:
            self.cond = None

    def record_point(self) -> None:
        """Record the present point unless it is recorded already."""
        if not self.rows_t or self.rows_t[-1] < self.t:
            self.record(self.t, self.y)

    def run(self) -> None:
        drive(self, self.system, self.scenario)


SIGNAL_INDEX = sysm.SIGNAL_INDEX
signal_value = sysm.signal_value


def condition_jumped(g_before: float, g_after: float, level: bool) -> bool:
    """Whether a switch of mode (a stop, sticking) made the step's condition come true.

    A mode switch can move a signal in a jump (the velocity to zero at a stop): a level
    condition holds if its value is now >= 0, a crossing one if the jump crossed zero.
    """
    return g_after >= 0.0 and (level or g_before < 0.0)


def compile_condition(cond: Condition, system: System) -> tuple[int, float, float]:
    """``(signal index, sign, threshold)``: the event function is ``sign (s - threshold)``."""
    sign = 1.0 if cond.op in (">=", "rises_above") else -1.0
    return SIGNAL_INDEX[cond.signal], sign, cond.threshold(system)


class Sample(NamedTuple):
    """One controller sample: the measurement and the command applied until the next."""

    t: float
    step: int
    x: float
    v: float
    P1: float
    P2: float
    u: float
    bridge: float


def measure(run: Any, t_step: float) -> Measurement:
    """What a controller reads in the run's present state."""
    y, d, k = run.y, run.d, run.k
    P1, _, P2, _, _, _ = sysm.chamber_states(y, k)
    held = int(d[D_PMODE]) in (friction.HELD, friction.LOCKED)
    return Measurement(float(run.t), float(t_step), float(y[I_X]),
                       0.0 if held else float(y[I_V]), float(P1), float(P2))


def _run_controller(run: Any, step: Step, index: int, t_end: float,
                    cond: tuple[int, float, float] | None, level: bool) -> bool:
    """Sample ``step.controller`` from now to ``t_end`` or the condition (zero-order hold)."""
    ctrl = step.controller
    what = f"step {step.name!r}: controller {getattr(ctrl, 'name', type(ctrl).__name__)!r}"
    ctrl.reset(run.system)
    t0 = run.t
    ts = float(ctrl.sample_time)
    n = 0
    while True:
        t_sample = t0 + n * ts
        if t_end - t_sample <= 1e-12 * max(1.0, abs(t_end)):
            return False
        m = measure(run, t_sample - t0)
        try:
            out = ctrl.update(m)
        except Exception as exc:
            exc.add_note(f"raised by the {what} at t = {run.t:.6g} s")
            raise
        u, bridge = read_command(out, run.t, what)
        run.command(u, bridge)
        run.samples.append(Sample(m.t, index, m.x, m.v, m.P1, m.P2,
                                  float(run.d[D_U]), float(run.d[D_BCMD])))
        n += 1
        if run.advance(min(t0 + n * ts, t_end), cond, level):
            return True


def drive(run: Any, system: System, scenario: Scenario) -> None:
    """Run the steps of ``scenario`` on an engine's run object.

    The run provides ``t``, ``y``, ``d``, ``k``, ``step_index``, ``steps``, ``samples`` and
    the methods ``command(u, bridge)``, ``advance(t_end, condition) -> bool`` and
    ``record_point()``. The step logic (commands, conditions, timeouts, controllers) is
    written here once for both engines.
    """
    run.record_point()
    for index, step in enumerate(scenario.steps):
        run.step_index = index
        if step.controller is None:
            run.command(math.nan if step.valve is None else step.valve,
                        -1 if step.bridge is None else int(step.bridge))
        y_start = run.y.copy()
        d_start = run.d.copy()
        t_start = run.t
        cond = None
        if step.until is not None:
            cond = compile_condition(step.until, system)
            t_end = t_start + step.timeout
        else:
            t_end = t_start + step.duration  # type: ignore[operator]
        level = step.until is not None and step.until.op in (">=", "<=")
        if cond is not None and level and \
                cond[1] * (signal_value(cond[0], run.y, run.d, run.k) - cond[2]) >= 0.0:
            hit = True
        elif step.controller is not None:
            hit = _run_controller(run, step, index, t_end, cond, level)
        else:
            hit = run.advance(t_end, cond, level)
        ended_by = "duration" if cond is None else ("condition" if hit else "timeout")
        run.record_point()
        run.steps.append(StepRecord(index, step.name, step.phase, t_start, run.t, ended_by,
                                    y_start, run.y.copy(), d_start))


def integrate_scenario(system: System, scenario: Scenario, options: SolverOptions) -> _Run:
    """Run a scenario on a system and return the finished run (used by :mod:`analysis`)."""
    run = _Run(system, scenario, options)
    run.run()
    return run
