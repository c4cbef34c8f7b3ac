"""Benchmark: the compiled engine's schemes over an ensemble of variants, not one run.

A single run's step count can jump by half under a change that is only rounding (the
tubeless reference task at rtol 1e-4 is chaotic in that sense: the dwell's flow reversal
decides where Newton fails), so a change of the integrator is judged here on many variants
at once: random load masses (0.5-5 kg) and supply pressures (5-8 bar), two cycles of the
reference task each, with and without the reference tubes. For each scheme and tolerance it
prints the total time (best of two runs per variant), steps and evaluations, and the median
and largest error of the stroke times and supply air (the run's and each cycle's) against a
tight run of the same variant.

The tight runs are the compiled engine's own (``esdirk4`` at rtol 1e-11 without tubes,
TR-BDF2 at 1e-10 with them, a minute in all) unless ``--scipy`` asks for scipy's Radau
(independent of the engine): at rtol 1e-10 without tubes, 1e-8 with them, where the steps
the tubes' history is held to make it slow (half an hour for 16 variants).

    python benchmarks/ensemble.py                      # 16 variants, every scheme
    python benchmarks/ensemble.py --variants 4 --schemes trbdf2
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import pandas as pd

import pneusim
from pneusim.analysis import summarise
from pneusim.engines import integrate
from pneusim.engines.options import SCHEMES

KEYS = ("extension_time_s", "retraction_time_s", "supply_air_kg")
TASK = pneusim.Scenario("two-cycles", pneusim.reference_task(False).steps,
                        pneusim.reference_task(False).initial, cycles=2)
CASES = ((0.0, 1e-4), (0.0, 1e-6), (0.0, 1e-8), (1.0, 1e-4), (1.0, 1e-6), (1.0, 1e-8))
"""``(tube.L_t, rtol)`` of each row."""


def variants(n: int, tube: float) -> list[pneusim.System]:
    """``n`` variants of the reference system (the same ones for every tube length)."""
    rng = np.random.default_rng(3)
    return [pneusim.System().with_overrides({"load.M_L": float(m), "supply.Ps": float(p),
                                             "tube.L_t": tube})
            for m, p in zip(rng.uniform(0.5, 5.0, n), rng.uniform(5e5, 8e5, n), strict=True)]


def figures(summary: dict) -> list[float]:
    """Stroke times and supply air of the run, and each cycle's supply air."""
    return [summary[k] for k in KEYS] + [c["supply_air_kg"] for c in summary["per_cycle"]]


def tight(system: pneusim.System, scipy: bool) -> list[float]:
    """The figures of a tight run of ``system``."""
    if scipy:
        opt = pneusim.SolverOptions(engine="scipy",
                                    rtol=1e-8 if system.tube.L_t > 0.0 else 1e-10)
    elif system.tube.L_t > 0.0:
        opt = pneusim.SolverOptions(rtol=1e-10)
    else:
        opt = pneusim.SolverOptions(rtol=1e-11, scheme="esdirk4")
    return figures(pneusim.simulate(system, TASK, opt).summary)


def row(systems: list[pneusim.System], refs: list[list[float]], scheme: str,
        rtol: float) -> dict:
    """One scheme at one tolerance over every variant."""
    opt = pneusim.SolverOptions(rtol=rtol, scheme=scheme)
    wall, steps, evals, errors = 0.0, 0, 0, []
    for system, ref in zip(systems, refs, strict=True):
        integrate(system, TASK, opt, record=False)
        best = float("inf")
        for _ in range(2):
            t0 = time.perf_counter()
            run = integrate(system, TASK, opt, record=False)
            best = min(best, time.perf_counter() - t0)
        wall += best
        steps += run.n_steps
        evals += run.n_fev
        got = figures(summarise(system, TASK, run.steps, run.y0, run.y))
        errors.append(max(abs(a / b - 1.0) for a, b in zip(got, ref, strict=True)) * 100)
    return {"tube_m": systems[0].tube.L_t, "rtol": rtol, "scheme": scheme,
            "time_ms": wall * 1e3, "steps": steps, "evals": evals,
            "median_error_%": float(np.median(errors)), "max_error_%": max(errors)}


def main() -> None:
    """Print one row per tube length, tolerance and scheme."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", type=int, default=16)
    ap.add_argument("--schemes", nargs="+", default=list(SCHEMES), choices=SCHEMES)
    ap.add_argument("--scipy", action="store_true", help="tight runs on scipy's Radau")
    args = ap.parse_args()
    print(f"pneusim {pneusim.__version__}, {os.cpu_count()} cores, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}; {args.variants} variants, "
          f"tight runs on {'scipy Radau' if args.scipy else 'the compiled engine'}")
    rows = []
    for tube in sorted({c[0] for c in CASES}):
        systems = variants(args.variants, tube)
        refs = [tight(s, args.scipy) for s in systems]
        for _, rtol in (c for c in CASES if c[0] == tube):
            rows += [row(systems, refs, scheme, rtol) for scheme in args.schemes]
    print(pd.DataFrame(rows).to_string(index=False, float_format=lambda v: f"{v:.4g}"))


if __name__ == "__main__":
    main()
