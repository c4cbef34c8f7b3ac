"""Soak the model with many random systems, initial states and short tasks (issue 5).

The generator, bounds and laws of ``tests/test_properties.py`` (imported from there), on
many more cases, with a seed, a case count and a time budget::

    python scripts/property_soak.py --cases 2000 --budget 300 --seed 1 --jobs 2

Each case runs in a worker process that is killed if it runs past ``--case-seconds`` and
is classified: ``ok`` (finished, every law holds), ``simulation-error`` (raised the
documented :class:`pneusim.SimulationError`), ``violation`` (finished, broke a law),
``hang`` or ``crash`` (any other exception). Unlike the tests, the soak also draws the
initial states of known bug 1 (a piston on a stop inside the stick band); outcomes on
those are counted apart. The script prints the counts, the reasons of
the simulation errors, the largest measured ratios to the bounds (the margin the laws
leave) and every new finding with the Python source of its case. Exit status 1 if anything
new was found.
"""

from __future__ import annotations

import argparse
import collections
import queue
import random
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import test_properties as props  # noqa: E402

_idle: queue.Queue[props.Worker] = queue.Queue()


def draw(seed: int, index: int) -> props.Case:
    """Case ``index`` of ``seed`` (reproducible: the same seed and index, the same case)."""
    return props.draw_case(props.RandomDraw(random.Random(f"{seed}-{index}")), known_bugs=True)


def one(seed: int, index: int, max_steps: int, seconds: float) -> dict[str, Any]:
    """Run case ``index`` of ``seed`` in this thread's worker; summarise the outcome."""
    case = draw(seed, index)
    worker = _idle.get()
    try:
        outcome = worker.run(case, max_steps, seconds)
    finally:
        _idle.put(worker)
    return {"index": index, "status": outcome.status, "detail": outcome.detail,
            "seconds": outcome.seconds, "facts": outcome.facts, "case": props.describe(case),
            "model": case.overrides["chamber.model"], "kind": case.kind,
            "engine": case.engine, "known": case.hits_known_bug_1()}


def main(argv: list[str] | None = None) -> int:
    """Run the soak; print the figures; return 1 if anything new was found."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=500, help="most cases to run")
    p.add_argument("--budget", type=float, default=300.0, help="wall-clock budget, s")
    p.add_argument("--seed", type=int, default=int(time.time()) % 100000)
    p.add_argument("--jobs", type=int, default=2, help="worker processes")
    p.add_argument("--max-steps", type=int, default=props.MAX_STEPS,
                   help="integration steps per run (SolverOptions.max_steps)")
    p.add_argument("--case-seconds", type=float, default=props.CASE_SECONDS,
                   help="wall-clock limit of one run (a longer one is a hang)")
    p.add_argument("--verbose", action="store_true", help="a line per case")
    a = p.parse_args(argv)
    print(f"property soak: seed {a.seed}, up to {a.cases} cases, budget {a.budget:g} s, "
          f"{a.jobs} job(s), max_steps {a.max_steps}, {a.case_seconds:g} s per case",
          flush=True)
    # Start the workers and warm them up (loading or compiling the engine is no case's time).
    workers = [props.Worker() for _ in range(a.jobs)]
    warm = props.draw_case(props.RandomDraw(random.Random(0)), "compiled")
    with ThreadPoolExecutor(a.jobs) as pool:
        list(pool.map(lambda w: w.run(warm, a.max_steps, 600.0), workers))
    for w in workers:
        _idle.put(w)
    t0 = time.perf_counter()
    rows: list[dict[str, Any]] = []
    with ThreadPoolExecutor(a.jobs) as pool:
        pending = set()
        index = 0
        while index < a.cases and len(pending) < 2 * a.jobs:
            pending.add(pool.submit(one, a.seed, index, a.max_steps, a.case_seconds))
            index += 1
        while pending:
            done = next(as_completed(pending))
            pending.remove(done)
            row = done.result()
            rows.append(row)
            if a.verbose:
                f = row["facts"]
                extra = (f" P/bound {f['P_over_bound']:.3f} P/P_src {f['P_over_src']:.2f}"
                         if "P_over_bound" in f else "")
                print(f"  case {row['index']:5d} {row['engine']:<8} {row['model']:<10} "
                      f"{row['kind']:<8} {row['seconds']:6.2f} s {row['status']}{extra}",
                      flush=True)
            if index < a.cases and time.perf_counter() - t0 < a.budget:
                pending.add(pool.submit(one, a.seed, index, a.max_steps, a.case_seconds))
                index += 1
    for w in workers:
        w.close()
    wall = time.perf_counter() - t0
    rows.sort(key=lambda r: r["index"])
    counts = collections.Counter(r["status"] for r in rows)
    engines = collections.Counter(r["engine"] for r in rows)
    print()
    print(f"tried {len(rows)} cases in {wall:.0f} s (seed {a.seed}; "
          + ", ".join(f"{n} {e}" for e, n in sorted(engines.items())) + "): "
          + ", ".join(f"{n} {s}" for s, n in sorted(counts.items())))
    reasons = collections.Counter(
        (r["engine"], r["detail"][0].split(": ", 1)[-1].split("; state")[0],
         " (known bug 1)" if r["known"] else "")
        for r in rows if r["status"] == "simulation-error")
    for (engine, reason, known), n in reasons.most_common():
        print(f"  SimulationError x{n} ({engine}){known}: {reason}")
    done = [r for r in rows if "P_over_bound" in r["facts"]]
    if done:
        worst = max(done, key=lambda r: r["facts"]["P_over_bound"])
        print(f"largest pressure / its bound: {worst['facts']['P_over_bound']:.3f} "
              f"(case {worst['index']}); largest chamber pressure / max source: "
              f"{max(r['facts']['P_over_src'] for r in done):.2f}; lowest pressure / Pa: "
              f"{min(r['facts']['P_min_over_Pa'] for r in done):.4f}")
        print(f"largest mass-balance gap: {max(r['facts']['mass_gap'] for r in done):.2e} "
              f"m_ref (tolerance {props.MASS_TOL:g})")
        temps = [t for r in done for t in r["facts"]["T_range"]]
        print(f"chamber temperatures: {min(temps):.1f} to {max(temps):.1f} K")
        slow = sorted(rows, key=lambda r: -r["seconds"])[:3]
        print("slowest: " + ", ".join(f"case {r['index']} ({r['engine']}) {r['seconds']:.1f} s"
                                      for r in slow))
    bad = [r for r in rows if r["status"] in ("violation", "hang", "crash")]
    found = [r for r in bad if not r["known"]]
    print(f"findings: {len(found)} new, {len(bad) - len(found)} in the initial states of "
          "known bug 1")
    for r in found:
        print(f"\nFOUND case {r['index']} ({r['status']}, {r['engine']}):")
        for line in r["detail"]:
            print(f"  {line}")
        print(f"  {r['case']}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
