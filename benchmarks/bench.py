"""Benchmark: the compiled engine against scipy's integrators, and batches of variants.

Prints, in one run and side by side:

1. the reference task (with and without bridging) on the compiled engine and on scipy's
   Radau, BDF and LSODA driving the reference right-hand side, at the same tolerance: wall
   time, steps, right-hand-side evaluations, the error of each against a tight-tolerance run
   (stroke times, supply air), and the speed ratio to the compiled engine;
2. the real-time factor (simulated seconds per wall second) of one compiled run, with the
   reference 1 m tubes and without tubes, and what bounds it: the cost of one evaluation of
   the right-hand side and the fewest steps the tubes' delay allows, and how many steps the
   delay held to its length where the error control asked for longer ones;
3. batches of variants of the reference task (random load mass and supply pressure): wall
   time, runs per second, peak memory, and the speed-up from one to two worker threads;
4. a sampled controller: a PID position move at 1 kHz (a minimum-jerk trajectory from -100
   to +50 mm in 0.4 s, then a step back to -50 mm; 2 s, 2,000 samples) on the compiled
   engine and on the scipy path, without tubes and with the reference tubes: wall time,
   evaluations, the time a sample costs, and the final position and supply air of each.

    python benchmarks/bench.py            # full: 1,000 and 10,000 variants (a few minutes)
    python benchmarks/bench.py --quick    # small sizes, to check that it runs
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import time

import numpy as np
import pandas as pd

import pneusim
from pneusim.batch import run_batch

KEYS = ("extension_time_s", "retraction_time_s", "supply_air_kg")


def best_time(fn, repeat: int) -> tuple[float, object]:
    """Best wall time of ``repeat`` calls (after one warm-up call) and the last result."""
    (best,), (out,) = best_times([fn], repeat)
    return best, out


def best_times(fns: list, repeat: int, warm: bool = False) -> tuple[list[float], list[object]]:
    """Best wall time of each of ``fns`` over ``repeat`` rounds that call them in turn.

    Alternating, the machine's load of the moment falls on each alike: on a shared machine
    the ratio of two figures measured this way holds where two separate bests of a few
    calls can be a third apart. ``warm``: each timed call follows an untimed one of the same
    function, so that none is timed with the caches the one before it left (among many
    different runs, the first of pneusim's after the compiled peer's took a third longer).
    Returns the times and each one's last result.
    """
    outs = [fn() for fn in fns]  # a warm-up call each
    best = [float("inf")] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            if warm:
                fn()
            t0 = time.perf_counter()
            outs[i] = fn()
            best[i] = min(best[i], time.perf_counter() - t0)
    return best, outs


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, MB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def tight_options(quick: bool) -> pneusim.SolverOptions:
    """The tight runs the errors are measured against: scipy's Radau at rtol 1e-8.

    Independent of the compiled engine; rtol 1e-7 for ``--quick``. Since a step is held to
    the tubes' history as well as to the states' error (the history's misfit,
    :func:`pneusim.model.tubes.history_misfit`), no step limit is needed for the history's
    accuracy; the scipy engine's run at 1e-8 takes about a minute with tubes (at 1e-10 it
    would take many).
    """
    return pneusim.SolverOptions(engine="scipy", method="Radau",
                                 rtol=1e-7 if quick else 1e-8)


def engines(rtol: float, quick: bool) -> None:
    """Section 1: every engine on the reference task, against a tight-tolerance run."""
    print(f"\n1. Reference task, rtol = {rtol:g}: time, steps, error against a tight run")
    for bridging in (False, True):
        task = pneusim.reference_task(bridging)
        tight = pneusim.simulate(scenario=task, options=tight_options(quick)).summary
        rows = []
        runs = [("compiled", "TR-BDF2")] + [("scipy", m) for m in ("Radau", "BDF", "LSODA")]
        for engine, method in runs:
            opt = pneusim.SolverOptions(engine=engine, method=method if engine == "scipy"
                                        else "Radau", rtol=rtol)
            repeat = 5 if engine == "compiled" else (1 if quick else 2)
            dt, res = best_time(lambda o=opt, sc=task: pneusim.simulate(scenario=sc,
                                                                        options=o), repeat)
            err = max(abs(res.summary[k] / tight[k] - 1) for k in KEYS) * 100
            rows.append({"engine": engine, "method": method, "time_ms": dt * 1e3,
                         "steps": res.n_steps, "evals": res.n_fev,
                         "evals/step": res.n_fev / res.n_steps, "max_error_%": err})
        table = pd.DataFrame(rows)
        table["time / compiled"] = table.time_ms / table.time_ms.iloc[0]
        print(f"\n   {task.name}")
        print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
        best_scipy = table.iloc[1:].time_ms.min()
        print(f"   compiled engine: {best_scipy / table.time_ms.iloc[0]:.0f} x faster than the "
              "best scipy method")


def evaluation_cost(system: pneusim.System, n: int) -> tuple[float, float]:
    """Wall time of one compiled right-hand-side evaluation mid-extension, s.

    Two figures: the tubes' valve-end nodes solved from the arriving wave (``cold``, as a
    recorded row or the scipy engine solves them) and from the node pressures of the
    evaluation before (``warm``, as the integrator passes them on; here the state moves by
    1e-12 m between evaluations, less than between an integrator's, so this is the low
    end). Without tubes the two are one figure.
    """
    from numba import njit

    from pneusim.engines import integrate
    from pneusim.engines.compiled import J_HN
    from pneusim.model import assembly
    from pneusim.model.constants import as_record
    from pneusim.model.layout import I_V, I_X, NO, NY

    @njit
    def loop(n, t, y, kc, d, ht, hw, hn, warm):
        k = kc[0]  # as the engine's entry points read it
        dy = np.empty(NY)
        out = np.empty(NO)
        pv = np.full(2, np.nan)
        acc = 0.0
        for i in range(n):
            y[I_X] += 1e-12 * (i % 3)
            assembly.evaluate_from(t, y, k, d, ht, hw, hn, dy, out, pv[0], pv[1])
            if warm:
                assembly.node_pressures(out, pv)
            acc += dy[I_V]
        return acc

    task = pneusim.Scenario("mid-extension", (pneusim.Step("extend", valve=1.0,
                                                           duration=0.05),))
    run = integrate(system, task, pneusim.SolverOptions(), record=False)
    # the constants as the engine is given them: an array of one record
    args = (run.t, run.y.copy(), as_record(run.k), run.d, run.ht, run.hw, int(run.iv[J_HN]))
    costs = []
    for warm in (False, True) if run_has_tube(system) else (False,):
        loop(10, *args, warm)
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            loop(n, *args, warm)
            best = min(best, (time.perf_counter() - t0) / n)
        costs.append(best)
    return costs[0], costs[-1]


def delay_cap(system: pneusim.System, task: pneusim.Scenario,
              options: pneusim.SolverOptions) -> tuple[int, int, float, dict[int, float]]:
    """How far the tubes' delay bounds a compiled run's steps.

    The run is cut into calls of one step each (the results do not depend on where the
    calls are cut), and after each the step the error control asks for next, before the
    loop caps it at one segment's delay, is read. Returns the steps, those the delay capped
    (the next step asked for was longer than the delay), the median of what those asked
    for, in delays, and, for a cap of 2, 3 and 5 delays instead of one, about how many steps
    the run would take at the steps asked for (each stretch between two steps' ends at the
    step asked for at its start, within the cap).
    """
    from pneusim.engines import compiled, integrate

    seen: list[tuple[float, float, int]] = []
    call = compiled.CompiledRun._call

    def watched(run: compiled.CompiledRun, *args: object) -> object:
        out = call(run, *args)
        seen.append((float(run.sv[compiled.S_T]), float(run.sv[compiled.S_H]),
                     int(run.iv[compiled.J_NSTEPS])))
        return out

    chunk = compiled.CHUNK
    compiled.CHUNK, compiled.CompiledRun._call = 1, watched
    try:
        run = integrate(system, task, options, record=False)
    finally:
        compiled.CHUNK, compiled.CompiledRun._call = chunk, call
    a = np.array(seen)
    a = a[np.r_[True, np.diff(a[:, 2]) > 0]]  # one entry a step taken
    t, asked, tau = a[:, 0], a[:, 1] / run.k.tau, run.k.tau
    capped = asked[:-1] > 1.001
    dt = np.diff(t)
    fewer = {cap: float(np.sum(dt / np.maximum(np.minimum(asked[:-1], cap) * tau, dt)))
             for cap in (2, 3, 5)}
    return (run.n_steps, int(np.sum(capped)),
            float(np.median(asked[:-1][capped])) if capped.any() else 0.0, fewer)


def run_has_tube(system: pneusim.System) -> bool:
    """Whether ``system`` has tubes between the valve and the chambers."""
    return system.tube.L_t > 0.0


def share(n_fev: int, warm: float, cold: float, dt: float) -> str:
    """The share of a run's time its evaluations take, at the warm and the cold cost."""
    lo, hi = 100 * n_fev * warm / dt, 100 * n_fev * cold / dt
    return f"{lo:.0f} %" if round(lo) == round(hi) else f"{lo:.0f}-{hi:.0f} %"


def real_time_factor(quick: bool) -> None:
    """Section 2: simulated seconds per wall second, at three tolerances, and its bound."""
    from pneusim.analysis import summarise
    from pneusim.engines import integrate

    print("\n2. Real-time factor of one compiled run of the reference task (no time series "
          "kept), its error against a tight run, and simulate()'s time beside it")
    task = pneusim.reference_task(False)
    for label, system in (("1 m tubes (reference)", pneusim.System()),
                          ("no tubes (tube.L_t = 0)",
                           pneusim.System().with_overrides({"tube.L_t": 0.0}))):
        tight = pneusim.simulate(system, task, tight_options(quick)).summary
        cold, warm = evaluation_cost(system, 20_000 if quick else 200_000)
        print(f"   {label}: one evaluation of the right-hand side {warm * 1e6:.2f} us"
              + (f" (its tubes' nodes solved from the arriving wave: {cold * 1e6:.2f} us)"
                 if run_has_tube(system) else ""))
        for rtol in (1e-6, 1e-5, 1e-4):
            opt = pneusim.SolverOptions(rtol=rtol)
            # the bare run, and simulate() of it (its time series recorded, its summary made)
            (dt, dt_sim), (run, _) = best_times(
                [lambda o=opt, s=system: integrate(s, task, o, record=False),
                 lambda o=opt, s=system: pneusim.simulate(s, task, o)], 9)
            s = summarise(system, task, run.steps, run.y0, run.y)
            err = max(abs(s[k] / tight[k] - 1) for k in KEYS) * 100
            print(f"     rtol {rtol:g}: {dt * 1e3:.2f} ms for {run.t:.3f} s simulated, "
                  f"{run.n_steps} steps, {run.n_fev / run.n_steps:.2f} evaluations per step "
                  f"({share(run.n_fev, warm, cold, dt)} of the time), real-time factor "
                  f"{run.t / dt:.0f}, max error {err:.3f} %; simulate() {dt_sim * 1e3:.2f} "
                  f"ms, {dt_sim / dt:.2f} times the bare run")
        if run.k.has_tube:
            fewest = run.t / run.k.tau
            print(f"     bound: no step may exceed one segment's delay ({run.k.tau * 1e3:.2f} "
                  f"ms), so at least {fewest:.0f} steps; at 4 evaluations per step (two "
                  f"implicit stages, the end slope and the waves' slopes) and nothing "
                  f"else, the real-time factor could be at most "
                  f"{run.t / (fewest * 4 * warm):.0f}")
            for rtol in (1e-4, 1e-6):
                n, capped, median, fewer = delay_cap(system, task,
                                                     pneusim.SolverOptions(rtol=rtol))
                print(f"     the delay's cap at rtol {rtol:g}: {capped} of {n} steps "
                      f"({100 * capped / n:.0f} %) were as long as one delay where the error "
                      f"control asked for longer (median {median:.1f} delays); at the steps "
                      "it asked for, up to 2 / 3 / 5 delays, about "
                      + " / ".join(f"{v:.0f}" for v in fewer.values()) + " steps")


def batches(sizes: list[int], rtol: float) -> None:
    """Section 3: batches of random variants, one and two worker threads."""
    print(f"\n3. Batches of variants of the reference task (rtol = {rtol:g}; load mass "
          "0.5-5 kg, supply 5-8 bar)")
    rng = np.random.default_rng(1)
    opt = pneusim.SolverOptions(rtol=rtol)
    run_batch([{}], options=opt)  # load the engine
    rows = []
    for n in sizes:
        variants = pd.DataFrame({"load.M_L": rng.uniform(0.5, 5.0, n),
                                 "supply.Ps": rng.uniform(5e5, 8e5, n)})
        for workers in ((1, 2) if n == sizes[0] else (2,)):
            rss0 = peak_rss_mb()
            t0 = time.perf_counter()
            res = run_batch(variants, options=opt, workers=workers)
            dt = time.perf_counter() - t0
            ok = int((res.summary.status == "ok").sum())
            rows.append({"variants": n, "workers": workers, "wall_s": dt, "runs_per_s": n / dt,
                         "ok": ok, "peak_rss_MB": peak_rss_mb(), "rss_growth_MB":
                         peak_rss_mb() - rss0})
    table = pd.DataFrame(rows)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    first = table[table.variants == sizes[0]]
    if len(first) == 2:
        print(f"   speed-up from 1 to 2 workers: "
              f"{first.wall_s.iloc[0] / first.wall_s.iloc[1]:.2f}")


def controlled(quick: bool) -> None:
    """Section 4: a PID position move, each sample a restart of the integrator."""
    from pneusim.controllers import PID, MinimumJerk
    from pneusim.scenario import Scenario, Step

    duration = 0.2 if quick else 1.0
    print("\n4. A sampled controller: PID at 1 kHz, a minimum-jerk move from -100 to +50 mm "
          f"in 0.4 s, then back to -50 mm ({2 * duration:g} s simulated)")

    def task() -> Scenario:
        return Scenario("pid-move", [
            Step("move", "extend", controller=PID(MinimumJerk(-0.1, 0.05, 0.4)),
                 duration=duration),
            Step("back", "retract", controller=PID(-0.05), duration=duration)],
            pneusim.reference_task(False).initial)

    rows = []
    for tube in (0.0, 1.0):
        system = pneusim.System().with_overrides({"tube.L_t": tube})
        for rtol in (1e-4, 1e-6):
            runs = [("compiled simulate()", pneusim.SolverOptions(rtol=rtol), 5)]
            if rtol == 1e-6:
                runs.append(("scipy Radau", pneusim.SolverOptions(engine="scipy", rtol=rtol),
                             1))
            for name, opt, repeat in runs:
                dt, res = best_time(lambda s=system, o=opt: pneusim.simulate(s, task(), o),
                                    repeat)
                n = len(res.samples)
                rows.append((tube, f"{rtol:g}", name, round(dt * 1e3, 2), res.n_steps,
                             res.n_fev, n, round(dt / n * 1e6, 1),
                             round(res.timeseries.x.iloc[-1] * 1e3, 3),
                             round(res.summary["supply_air_kg"] * 1e6, 2)))
    print(pd.DataFrame(rows, columns=["tube_m", "rtol", "run", "time_ms", "steps", "evals",
                                      "samples", "us/sample", "x_end_mm", "supply_air_mg"])
          .to_string(index=False))


def main() -> None:
    """Run the four sections."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, to check it runs")
    ap.add_argument("--rtol", type=float, default=1e-6, help="tolerance of the comparison")
    ap.add_argument("--batch-rtol", type=float, default=1e-4, help="tolerance of the batches")
    args = ap.parse_args()
    print(f"pneusim {pneusim.__version__} on {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}")
    engines(args.rtol, args.quick)
    real_time_factor(args.quick)
    batches([20, 50] if args.quick else [1000, 10000], args.batch_rtol)
    controlled(args.quick)


if __name__ == "__main__":
    main()
