"""Where the first compile's time goes: numba's compile events, per compiled function.

Compiles the engine into a fresh, temporary cache folder (so that nothing loads from a
cache), runs ``pneusim.simulate()`` and reads its time series, and prints the whole time,
how many functions numba compiled, and the functions that took longest on their own (their
time less that of the functions compiled inside it), with the time they took in all and how
many times each was compiled (more than once: for callers compiled with other options).

    python scripts/compile_profile.py            # the 25 longest
    python scripts/compile_profile.py --top 60

Takes as long as a first compile (15-30 s on two cores).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import time
from collections import defaultdict

from numba.core import event

recorder = event.RecordingListener()
event.register("numba:compile", recorder)
t0 = time.perf_counter()
import pneusim

pneusim.simulate().timeseries
total = time.perf_counter() - t0
stack, own, whole, count = [], defaultdict(float), defaultdict(float), defaultdict(int)
for ts, ev in recorder.buffer:
    f = ev.data["dispatcher"].py_func
    name = f.__module__.removeprefix("pneusim.") + "." + f.__qualname__
    if ev.is_start:
        stack.append([name, ts, 0.0])
        continue
    name, start, inner = stack.pop()
    took = ts - start
    own[name] += took - inner
    whole[name] += took
    count[name] += 1
    if stack:
        stack[-1][2] += took
print(f"import, compile and first run: {total:.1f} s; {sum(count.values())} compiles of "
      f"{len(count)} functions, {sum(own.values()):.1f} s of it in numba")
print(f"{'own [s]':>8} {'in all [s]':>10} {'times':>5}  function")
for name, t in sorted(own.items(), key=lambda kv: -kv[1])[:TOP]:
    print(f"{t:8.2f} {whole[name]:10.2f} {count[name]:5d}  {name}")
"""


def main() -> None:
    """Run the compile in a child process with an empty cache and print its profile."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--top", type=int, default=25, help="functions to list")
    top = ap.parse_args().top
    with tempfile.TemporaryDirectory(prefix="pneusim-compile-") as cache:
        env = dict(os.environ, PNEUSIM_CACHE_DIR=cache)
        subprocess.run([sys.executable, "-c", f"TOP = {top}\n" + CHILD], env=env, check=True)


if __name__ == "__main__":
    main()
