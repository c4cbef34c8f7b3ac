"""Benchmark: pneusim against the best a user could write with scipy alone, on one task.

The task: two cycles of the reference task without tubes (``tube.L_t = 0``), thermal
chambers, no bridging (extend, dwell 0.5 s, retract, dwell 0.5 s, twice; 2.4 s simulated).
The peer is the model written as a user would write it for ``scipy.integrate.solve_ivp``: a
lean plain-Python right-hand side of the same equations (eq. 1, 2 in mass and energy form,
7, 8-11, the wall heat exchange), with the stick-slip friction of the piston and the spool
as modes switched by terminal events (stops, breakaway, band edges, sticking) and the
steps' ends as events, restarting the integrator at each. Its error, and pneusim's, are
measured against a tight pneusim run (stroke times and supply air of both cycles).

Printed side by side, the minimum of the repeats, with the machine's load:

- pneusim ``simulate()`` (compiled engine, time series on the 1 ms grid) and the bare
  compiled engine (no time series) with each of its integrators (``solver.scheme``; the
  default is the row "pneusim engine"), at rtol 1e-4, 1e-6, 1e-8, the five runs at each
  rtol timed in turn, round after round, each after an untimed call of itself
  (``bench.best_times``: the load of the moment falls on each alike, so that
  ``simulate()``'s time over the bare run's holds);
- the lean peer on LSODA, BDF and Radau at the same rtol (atol scaled per state as
  pneusim scales it).

    python benchmarks/peers.py            # 3 repeats
    python benchmarks/peers.py --repeat 1
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd
from bench import best_time as best  # benchmarks/bench.py, beside this script
from bench import best_times
from scipy.integrate import solve_ivp

import pneusim
from pneusim.analysis import summarise
from pneusim.engines import integrate
from pneusim.engines.options import SCHEMES

DEFAULT_SCHEME = pneusim.SolverOptions().scheme

SYSTEM = pneusim.System().with_overrides({"tube.L_t": 0.0})
TASK = pneusim.Scenario("two-cycles", pneusim.reference_task(False).steps,
                        pneusim.reference_task(False).initial, cycles=2)

# --- the lean model: the reference system's numbers, written out ------------------------
R, KAPPA = 287.0, 1.4
CV, CP = R / (KAPPA - 1), KAPPA * R / (KAPPA - 1)
PA, TA, PS, TS, TW, H = 101325.0, 293.15, 7.0e5, 293.15, 293.15, 30.0
D, DR, L, V01, V02 = 0.032, 0.012, 0.2, 5e-6, 5e-6
A1 = math.pi * D**2 / 4
AR = math.pi * DR**2 / 4
A2 = A1 - AR
M = 2.3
F_STICK, F_SLIP, DV, BETA = 40.0, 25.0, 1e-3, 30.0
NH, RH, PW, CF, XS_MAX = 6, 1e-3, 1.05e-3, 0.62, 2.1e-3
MS, KS, CS, FFS, DVS, KF = 0.02, 5685.0, 21.1, 0.5, 1e-3, 24.0
B_LAM = 0.999
C1 = math.sqrt(KAPPA / R * (2 / (KAPPA + 1)) ** ((KAPPA + 1) / (KAPPA - 1)))
C2 = math.sqrt(2 * KAPPA / (R * (KAPPA - 1)))
PCR = (2 / (KAPPA + 1)) ** (KAPPA / (KAPPA - 1))
HELD, BAND, SLIP = 0, 1, 2


def psi(r: float) -> float:
    """The subsonic shape of eq. (8)."""
    a = r ** ((KAPPA - 1) / KAPPA)
    return r / a * math.sqrt(max(0.0, 1 - a))


PSI_LAM = psi(B_LAM)


def flow(A: float, pu: float, tu: float, pd: float) -> float:
    """Eq. (8) from pu to pd (signed), with the same thin linear region as pneusim's."""
    if pu < pd:
        return -flow(A, pd, tu, pu)
    if A <= 0.0:
        return 0.0
    r = pd / pu
    k = CF * A * pu / math.sqrt(tu)
    if r <= PCR:
        return k * C1
    if r <= B_LAM:
        return k * C2 * psi(r)
    return k * C2 * PSI_LAM * (1 - r) / (1 - B_LAM)


def port(d: float) -> float:
    """Open area of the ports with the land ``d`` past their centres, eq. (10)-(11)."""
    if d >= RH:
        return 0.0
    if d <= -RH:
        return math.pi * NH * RH * RH
    return NH * (RH * RH * math.acos(d / RH) - d * math.sqrt(RH * RH - d * d))


def forces(y: np.ndarray, u: float) -> tuple[float, float, float, float, float, float]:
    """Chamber states, the piston's and the spool's forces without Coulomb friction."""
    x, v, xs, vs, m1, U1, m2, U2 = y[:8]
    V1, V2 = V01 + A1 * (L / 2 + x), V02 + A2 * (L / 2 - x)
    T1, T2 = U1 / (m1 * CV), U2 / (m2 * CV)
    P1, P2 = m1 * R * T1 / V1, m2 * R * T2 / V2
    F = P1 * A1 - P2 * A2 - PA * AR - BETA * v
    Fs = -2 * KS * xs - CS * vs + KF * u
    return F, Fs, P1, P2, T1, T2


class Lean:
    """The peer: modes, commands and the right-hand side."""

    def __init__(self) -> None:
        self.mp, self.sp, self.ms, self.ss, self.u = HELD, 1.0, HELD, 1.0, 0.0
        self.nfev = 0

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """The derivatives in the present modes (the last state: supply air)."""
        self.nfev += 1
        x, v, xs, vs = y[:4]
        F, Fs, P1, P2, T1, T2 = forces(y, self.u)
        vp = 0.0 if self.mp == HELD else v
        qs1 = flow(port(PW - xs), PS, TS, P1) if PS >= P1 else flow(port(PW - xs), PS, T1, P1)
        qe1 = flow(port(PW + xs), P1, T1, PA) if P1 >= PA else flow(port(PW + xs), P1, TA, PA)
        qs2 = flow(port(PW + xs), PS, TS, P2) if PS >= P2 else flow(port(PW + xs), PS, T2, P2)
        qe2 = flow(port(PW - xs), P2, T2, PA) if P2 >= PA else flow(port(PW - xs), P2, TA, PA)
        dy = np.empty(9)
        for i, (qs, qe, T, P, Vd, A_w) in enumerate((
                (qs1, qe1, T1, P1, A1 * vp, math.pi * D * (V01 / A1 + L / 2 + x) + 2 * A1),
                (qs2, qe2, T2, P2, -A2 * vp,
                 math.pi * (D + DR) * (V02 / A2 + L / 2 - x) + 2 * A2))):
            m_in = max(qs, 0.0) + max(-qe, 0.0)
            h_in = max(qs, 0.0) * TS + max(-qe, 0.0) * TA
            m_out = max(-qs, 0.0) + max(qe, 0.0)
            dy[4 + 2 * i] = m_in - m_out
            dy[5 + 2 * i] = CP * h_in - CP * T * m_out - P * Vd + H * A_w * (TW - T)
        if self.mp == HELD:
            dy[0] = dy[1] = 0.0
        else:
            f = F_STICK * self.sp if self.mp == BAND else (F_SLIP if v > 0 else -F_SLIP)
            dy[0], dy[1] = v, (F - f) / M
        if self.ms == HELD:
            dy[2] = dy[3] = 0.0
        else:
            f = FFS * self.ss if self.ms == BAND else (FFS if vs > 0 else -FFS)
            dy[2], dy[3] = vs, (Fs - f) / MS
        dy[8] = qs1 + qs2
        return dy

    def event_values(self, y: np.ndarray) -> list[float]:
        """Karnopp's switches (as pneusim's friction module has them) for both bodies."""
        F, Fs, *_ = forces(y, self.u)
        return [*body_events(self.mp, self.sp, y[0], y[1], F, L / 2, F_STICK, DV),
                *body_events(self.ms, self.ss, y[2], y[3], Fs, XS_MAX, FFS, DVS)]

    def switch(self, i: int, y: np.ndarray) -> None:
        """Apply event ``i`` (0-4 piston, 5-9 spool) as pneusim's transitions do."""
        body, ev = divmod(i, 5)
        ip, iv = (0, 1) if body == 0 else (2, 3)
        lim, f_st, dv = (L / 2, F_STICK, DV) if body == 0 else (XS_MAX, FFS, DVS)
        mode, s = (self.mp, self.sp) if body == 0 else (self.ms, self.ss)
        F, Fs, *_ = forces(y, self.u)
        mode, s, y[ip], y[iv] = transition(mode, s, ev, F if body == 0 else Fs, y[ip], y[iv],
                                           lim, f_st, dv)
        if body == 0:
            self.mp, self.sp = mode, s
        else:
            self.ms, self.ss = mode, s

    def settle(self, y: np.ndarray) -> None:
        """Held bodies break away at once where the new forces exceed sticking."""
        F, Fs, *_ = forces(y, self.u)
        if breaks_away(self.mp, F, F_STICK, y[0], L / 2):
            self.mp, self.sp = BAND, (1.0 if F > 0 else -1.0)
        if breaks_away(self.ms, Fs, FFS, y[2], XS_MAX):
            self.ms, self.ss = BAND, (1.0 if Fs > 0 else -1.0)


# One body's stick-slip logic, plain Python (the lean model's), which compiled_peer.py
# compiles with numba for its own port: one copy of each rule.

def body_events(mode: int, s: float, pos: float, vel: float, f: float, lim: float,
                f_st: float, dv: float) -> tuple[float, float, float, float, float]:
    """One body's five event functions in ``mode`` (-1.0: inactive)."""
    if mode == HELD:
        return (f - f_st if pos < lim * (1 - 1e-9) else -1.0,
                -f - f_st if pos > -lim * (1 - 1e-9) else -1.0, -1.0, -1.0, -1.0)
    if mode == BAND:
        return vel - dv, -vel - dv, f_st - s * f, pos - lim, -lim - pos
    return dv - abs(vel), -1.0, -1.0, pos - lim, -lim - pos


def transition(mode: int, s: float, ev: int, f: float, pos: float, vel: float, lim: float,
               f_st: float, dv: float) -> tuple[int, float, float, float]:
    """One body's ``(mode, s, pos, vel)`` after its event ``ev`` (0-4) fired."""
    if mode == HELD:
        return BAND, (1.0 if ev == 0 else -1.0), pos, vel
    if ev == 3 or ev == 4:
        return HELD, s, (lim if ev == 3 else -lim), 0.0
    if mode == BAND:
        if ev == 0 or ev == 1:
            return SLIP, s, pos, (dv if vel > 0 else -dv)
        return HELD, s, pos, 0.0
    if abs(f) <= f_st:
        return HELD, s, pos, 0.0
    return BAND, (1.0 if f > 0 else -1.0), pos, vel


def breaks_away(mode: int, f: float, f_st: float, pos: float, lim: float) -> bool:
    """Whether a held body breaks away under the force ``f`` (not pressed into a stop)."""
    return mode == HELD and abs(f) > f_st and not (
        (f > 0 and pos >= lim * (1 - 1e-9)) or (f < 0 and pos <= -lim * (1 - 1e-9)))


def lean_run(method: str, rtol: float) -> tuple[dict[str, float], int, int]:
    """Two cycles on the peer: stroke times and supply air per cycle, steps, evaluations."""
    m_ref = PS * (V01 + V02 + A1 * L) / (R * TW)
    scale = np.array([L, 0.1, XS_MAX, 0.1, m_ref, m_ref * CV * TW, m_ref, m_ref * CV * TW,
                      m_ref])
    y = np.zeros(9)
    y[0] = -L / 2
    V1, V2 = V01, V02 + A2 * L
    y[4], y[6] = PA * V1 / (R * TW), PS * V2 / (R * TW)
    y[5], y[7] = y[4] * CV * TW, y[6] * CV * TW
    lean = Lean()
    t, steps, restarts = 0.0, 0, 0
    figures: dict[str, float] = {}
    for cycle in range(2):
        m0 = y[8]
        for name, u, end in (("extension", 1.0, L / 2 - 5e-4), ("dwell1", None, 0.5),
                             ("retraction", -1.0, -L / 2 + 5e-4), ("dwell2", None, 0.5)):
            if u is not None:
                lean.u = u
            t0 = t
            lean.settle(y)
            while True:
                funcs = []
                g0 = lean.event_values(y)
                for i in range(10):
                    if g0[i] == -1.0 or not g0[i] < 0.0:  # inactive, or on its switch now
                        continue

                    def ev(tt, yy, i=i):
                        return lean.event_values(yy)[i]
                    ev.terminal, ev.direction = True, 1
                    funcs.append((i, ev))
                if name.startswith("dwell"):
                    t_end = t0 + end
                    stop = []
                else:
                    def reached(tt, yy, end=end, sign=1.0 if u > 0 else -1.0):
                        return sign * (yy[0] - end)
                    reached.terminal, reached.direction = True, 1
                    t_end = t0 + 5.0
                    stop = [reached]
                sol = solve_ivp(lean.rhs, (t, t_end), y, method=method, rtol=rtol,
                                atol=rtol * scale, events=[f for _, f in funcs] + stop)
                steps += len(sol.t) - 1
                t, y = sol.t[-1], sol.y[:, -1].copy()
                if sol.status == 0:
                    break
                hit = [j for j, te in enumerate(sol.t_events) if len(te)]
                if stop and hit[0] == len(funcs):
                    break
                lean.switch(funcs[hit[0]][0], y)
                lean.settle(y)
                restarts += 1
                if restarts > 10_000:
                    raise RuntimeError(f"the peer restarted {restarts} times by t = {t:g} s")
            if not name.startswith("dwell"):
                figures[f"{name}_time_{cycle}"] = t - t0
        figures[f"supply_air_{cycle}"] = y[8] - m0
    return figures, steps, lean.nfev


def pneusim_figures(summary: dict) -> dict[str, float]:
    """The same figures from a pneusim summary (its per-cycle table)."""
    out = {}
    for c, row in enumerate(summary["per_cycle"]):
        out[f"extension_time_{c}"] = row["extension_time_s"]
        out[f"retraction_time_{c}"] = row["retraction_time_s"]
        out[f"supply_air_{c}"] = row["supply_air_kg"]
    return out


def error(figures: dict[str, float], tight: dict[str, float]) -> float:
    """The largest relative difference of the figures from the tight run's, %."""
    return 100 * max(abs(figures[k] / tight[k] - 1) for k in tight)


RTOLS = (1e-4, 1e-6, 1e-8)
"""The tolerances every run is timed at."""

Row = tuple[str, float, float, float, int, float]
"""One run of the table: name, rtol, time (s), steps, evaluations, max error (%)."""


def start(description: str) -> int:
    """Parse ``--repeat``, print the version, cores and load; returns the repeats."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--repeat", type=int, default=3)
    repeat = ap.parse_args().repeat
    print(f"pneusim {pneusim.__version__}, {os.cpu_count()} cores, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return repeat


def tight_figures() -> dict[str, float]:
    """The reference figures every error is measured against: scipy at rtol 1e-10."""
    return pneusim_figures(pneusim.simulate(SYSTEM, TASK, pneusim.SolverOptions(
        engine="scipy", rtol=1e-10, max_step=2e-4)).summary)


def pneusim_runs(rtol: float) -> list[tuple[str, float, Callable[[], Any]]]:
    """``simulate()``, then the bare engine with each of its integrators, at ``rtol``.

    ``(name, rtol, run)`` each, for :func:`pneusim_rows` (or a longer list of runs timed
    in turn).
    """
    opt = pneusim.SolverOptions(rtol=rtol)
    runs = [("pneusim simulate()", rtol, lambda: pneusim.simulate(SYSTEM, TASK, opt))]
    for scheme in SCHEMES:
        o = pneusim.SolverOptions(rtol=rtol, scheme=scheme)
        name = "pneusim engine" if scheme == DEFAULT_SCHEME else f"engine {scheme}"
        runs.append((name, rtol, lambda o=o: integrate(SYSTEM, TASK, o, record=False)))
    return runs


def pneusim_row(name: str, rtol: float, dt: float, out: Any,
                tight: dict[str, float]) -> Row:
    """The row of a run of :func:`pneusim_runs` that took ``dt`` and returned ``out``."""
    if name == "pneusim simulate()":
        return (name, rtol, dt, out.n_steps, out.n_fev,
                error(pneusim_figures(out.summary), tight))
    s = summarise(SYSTEM, TASK, out.steps, out.y0, out.y)
    return (name, rtol, dt, out.n_steps, out.n_fev, error(pneusim_figures(s), tight))


def pneusim_rows(rtol: float, tight: dict[str, float], repeat: int) -> list[Row]:
    """The rows of :func:`pneusim_runs` at ``rtol``, the runs timed in turn (best_times)."""
    runs = pneusim_runs(rtol)
    times, outs = best_times([run for _, _, run in runs], repeat, warm=True)
    return [pneusim_row(name, r, dt, out, tight)
            for (name, r, _), dt, out in zip(runs, times, outs, strict=True)]


def print_table(rows: list[Row]) -> pd.DataFrame:
    """Print the runs with their times in ms and over the default engine's; returns them."""
    table = pd.DataFrame(rows, columns=["run", "rtol", "time_s", "steps", "evals",
                                        "max_error_%"])
    table["time_ms"] = 1e3 * table.pop("time_s")
    for _, group in table.groupby("rtol", sort=False):
        engine = group[group.run == "pneusim engine"].time_ms.iloc[0]
        table.loc[group.index, "time / engine"] = group.time_ms / engine
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}", na_rep="-"))
    return table


def main() -> None:
    """Run everything and print the table."""
    repeat = start(__doc__.splitlines()[0])
    tight = tight_figures()
    rows: list[Row] = []
    for rtol in RTOLS:
        rows += pneusim_rows(rtol, tight, repeat)
        for method in ("LSODA", "BDF", "Radau"):
            dt, (fig, steps, nfev) = best(lambda m=method, r=rtol: lean_run(m, r),
                                          max(1, repeat - 1))
            rows.append((f"lean scipy {method}", rtol, dt, steps, nfev, error(fig, tight)))
    table = print_table(rows)
    for rtol, group in table.groupby("rtol", sort=False):
        lean = group[group.run.str.startswith("lean")]
        sim = group[group.run == "pneusim simulate()"].time_ms.iloc[0]
        print(f"rtol {rtol:g}: simulate() is {lean.time_ms.min() / sim:.1f} x faster than the "
              f"best lean scipy run ({lean.loc[lean.time_ms.idxmin(), 'run']})")


if __name__ == "__main__":
    main()
