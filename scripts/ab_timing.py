"""Time the engine of two or more source trees side by side, in processes that take turns.

A change to the compiled engine is timed against the code before it, which cannot be
imported into the same process. Timed one after the other, two processes on a shared
machine can be a third apart for the same code: a neighbour's load comes and goes. Here
each tree runs in a worker process of its own (its own ``PYTHONPATH`` and engine cache);
the workers are asked for one round at a time, in turn (the order reversed every other
round), and each run's figure is its best over the rounds, so that a busy spell falls on
every tree alike. A round calls each run once untimed and once timed.

The same code in two processes is not always equally fast: where the machine code of the
integrator's loop lands in memory differs from process to process, and on the 2-core Xeon
of 2026-12-24 the processes of one tree were 2-7 % apart when the machine was quiet and up
to 30 % when a neighbour's load came and went. So each tree runs in several processes
(``--processes``, default 3), and a tree's figure is the median of its processes' bests,
with their spread beside it: a difference within the spread is none.

    git archive HEAD src | tar -x -C /tmp/before     # the code before the change
    python scripts/ab_timing.py before=/tmp/before/src now=src --rounds 60

Prints, for each tree, the time of each run (the tubeless two-cycle task of
``benchmarks/peers.py`` at rtol 1e-4 and 1e-6: ``simulate()`` and the bare engine run; the
reference task with its tubes at rtol 1e-4: the bare run) with the spread of its
processes, each run's time over the first tree's, and ``simulate()`` over the bare run. A
tree's first run compiles its engine into its cache (``--cache``, default a folder under
the temporary folder per tree), which its processes share.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

WORKER = r"""
import sys, time
sys.path.insert(0, BENCHMARKS)
import pneusim
from peers import SYSTEM, TASK  # the tubeless two-cycle task
from pneusim.engines import integrate

runs = []
for rtol in (1e-4, 1e-6):
    o = pneusim.SolverOptions(rtol=rtol)
    runs.append((f"simulate() {rtol:g}", lambda o=o: pneusim.simulate(SYSTEM, TASK, o)))
    runs.append((f"bare {rtol:g}", lambda o=o: integrate(SYSTEM, TASK, o, record=False)))
tubes, task = pneusim.System(), pneusim.reference_task(False)
o = pneusim.SolverOptions(rtol=1e-4)
runs.append(("tubes bare 1e-4", lambda: integrate(tubes, task, o, record=False)))
for _, run in runs:
    run()  # compiles or loads the engine
print("|".join(name for name, _ in runs), flush=True)
for _ in sys.stdin:
    out = []
    for _, run in runs:
        run()
        t0 = time.perf_counter()
        run()
        out.append(time.perf_counter() - t0)
    print(" ".join(repr(x) for x in out), flush=True)
"""


def start(name: str, src: str, cache: str | None) -> subprocess.Popen[str]:
    """A worker process for the source tree ``src`` (a folder holding ``pneusim``)."""
    if not (Path(src) / "pneusim").is_dir():
        sys.exit(f"ab_timing: {src} holds no pneusim package (give the folder above it)")
    if cache is None:
        tag = hashlib.sha256(os.path.abspath(src).encode()).hexdigest()[:12]
        cache = os.path.join(tempfile.gettempdir(), f"pneusim-ab-{tag}")
    env = dict(os.environ, PYTHONPATH=os.path.abspath(src), PNEUSIM_CACHE_DIR=cache)
    benchmarks = str(Path(__file__).resolve().parent.parent / "benchmarks")
    code = f"BENCHMARKS = {benchmarks!r}\n" + WORKER
    return subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)


def main() -> None:
    """Start the workers, take the rounds in turn, print the figures side by side."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="+", help="NAME=FOLDER, FOLDER holding the pneusim package")
    ap.add_argument("--rounds", type=int, default=60)
    ap.add_argument("--processes", type=int, default=3, help="worker processes per tree")
    ap.add_argument("--each", action="store_true", help="print each process's best times too")
    ap.add_argument("--cache", action="append", default=None,
                    help="engine cache folder of each tree, in order (default: one each "
                         "under the temporary folder)")
    args = ap.parse_args()
    pairs = [t.split("=", 1) if "=" in t else (f"tree{i}", t) for i, t in enumerate(args.trees)]
    caches = args.cache or [None] * len(pairs)
    if len(caches) != len(pairs):
        sys.exit("ab_timing: give one --cache per tree, or none")
    trees = [name for name, _ in pairs]
    workers = []

    def header(name: str, w: subprocess.Popen[str]) -> list[str]:
        line = w.stdout.readline().strip() if w.stdout is not None else ""
        if not line:
            sys.exit(f"ab_timing: a worker of {name} ended before timing anything (its error "
                     "is above)")
        return line.split("|")

    for (name, src), cache in zip(pairs, caches, strict=True):
        first = start(name, src, cache)
        workers.append((name, first, header(name, first)))  # compiled: the others load it
        for _ in range(args.processes - 1):
            w = start(name, src, cache)
            workers.append((name, w, header(name, w)))
    names = workers[0][2]
    if any(n != names for _, _, n in workers):
        sys.exit("ab_timing: the trees' workers time different runs")
    best = [[float("inf")] * len(names) for _ in workers]
    for r in range(args.rounds):
        for i in range(len(workers)) if r % 2 == 0 else reversed(range(len(workers))):
            w = workers[i][1]
            w.stdin.write("go\n")
            w.stdin.flush()
            times = [float(x) for x in w.stdout.readline().split()]
            best[i] = [min(a, b) for a, b in zip(best[i], times, strict=True)]
    for _, w, _ in workers:
        w.stdin.close()
        w.wait()
    per_tree = {tree: np.array([best[i] for i, (n, _, _) in enumerate(workers) if n == tree])
                for tree in trees}
    median = {tree: np.median(b, axis=0) for tree, b in per_tree.items()}
    if args.each:
        for tree, b in per_tree.items():
            for row in b:
                print(f"{tree} process: " + " ".join(f"{1e3 * x:.3f}" for x in row) + " ms")
    base = median[trees[0]]
    width = max(len(n) for n in names)
    print(f"{args.processes} processes a tree, best of {args.rounds} rounds each, taken in "
          f"turn: median ms (its processes' spread, %; over {trees[0]})")
    print(f"{'':{width}}  " + "  ".join(f"{tree:>22}" for tree in trees))
    for j, run in enumerate(names):
        cells = []
        for tree in trees:
            b = per_tree[tree][:, j]
            spread = 100.0 * (b.max() - b.min()) / b.min()
            ratio = median[tree][j] / base[j]
            cells.append(f"{1e3 * median[tree][j]:.3f} ({spread:3.0f}; {ratio:.3f})")
        print(f"{run:{width}}  " + "  ".join(f"{c:>22}" for c in cells))
    for rtol in ("0.0001", "1e-06"):
        i, j = names.index(f"simulate() {rtol}"), names.index(f"bare {rtol}")
        print(f"simulate() / bare at rtol {rtol}: "
              + ", ".join(f"{tree} {median[tree][i] / median[tree][j]:.3f}" for tree in trees))


if __name__ == "__main__":
    main()
