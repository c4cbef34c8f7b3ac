"""Where the compiled engine's time goes: a ``perf`` profile with the compiled functions named.

``perf`` sees numba's machine code as anonymous memory. This script compiles the engine into
a fresh cache folder (a library loaded from the cache keeps no list of its functions), writes
the address of every compiled function into ``/tmp/perf-PID.map`` (perf's map of a process's
generated code, each function ending where the next begins), records the process with
``perf record`` while it runs the task in a loop, and prints each function's share of the
samples under a short name (``module.function``), libm's and Python's beside them.

    python scripts/profile_engine.py                     # reference task, rtol 1e-4, 1 m tubes
    python scripts/profile_engine.py --rtol 1e-6 --tube 0 --runs 400
    python scripts/profile_engine.py --tube 0 --record   # with the output grid's rows

Linux with ``perf`` only; the compile takes a minute or so.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter


def short_name(symbol: str) -> str:
    """``module.function`` of a numba symbol (``_ZN7pneusim5model5tubes13junction_flowB3v..``)."""
    m = re.match(r"_ZN((?:\d+[A-Za-z_]\w*?)+?)B\d+v\d+", symbol)
    if not m:
        return symbol[:60]
    parts, rest = [], m.group(1)
    while rest:
        n = re.match(r"\d+", rest)
        if n is None:
            break
        k = int(n.group())
        parts.append(rest[n.end():n.end() + k])
        rest = rest[n.end() + k:]
    return ".".join(parts[-2:])


def main() -> None:
    """Compile, map, record and print the profile (see the module's docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rtol", type=float, default=1e-4)
    ap.add_argument("--tube", type=float, default=1.0, help="tube.L_t, m (0: no tubes)")
    ap.add_argument("--scheme", default="trbdf2",
                    help="solver.scheme, the compiled engine's integrator")
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--record", action="store_true",
                    help="keep the time series on the output grid (as simulate() does)")
    args = ap.parse_args()
    if shutil.which("perf") is None:
        sys.exit("profile_engine: perf is not installed")
    cache = tempfile.mkdtemp(prefix="pneusim-profile-")
    os.environ["PNEUSIM_CACHE_DIR"] = cache  # before pneusim is imported: a fresh compile

    import pneusim
    from pneusim.engines import compiled, integrate

    system = pneusim.System().with_overrides({"tube.L_t": args.tube})
    task = pneusim.reference_task(False)
    options = pneusim.SolverOptions(rtol=args.rtol, scheme=args.scheme)
    integrate(system, task, options, record=False)  # compiles
    addresses = {}
    entry = compiled.entry_for(compiled.SCHEMES[args.scheme])
    for overload in entry.overloads.values():
        library = overload.library
        for fn in library._final_module.functions:
            if not fn.is_declaration:
                address = library.get_pointer_to_function(fn.name)
                if address:
                    addresses[address] = fn.name
    starts = sorted(addresses)
    map_path = f"/tmp/perf-{os.getpid()}.map"
    with open(map_path, "w") as f:
        for a, b in zip(starts, starts[1:] + [starts[-1] + 65536], strict=True):
            f.write(f"{a:x} {min(b - a, 1 << 20):x} {addresses[a]}\n")
    data = os.path.join(cache, "perf.data")
    perf = subprocess.Popen(["perf", "record", "-F", "4000", "-p", str(os.getpid()), "-o",
                             data], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    t0 = time.perf_counter()
    for _ in range(args.runs):
        run = integrate(system, task, options, record=args.record)
    per_run = (time.perf_counter() - t0) / args.runs
    perf.send_signal(2)
    perf.wait()
    script = subprocess.run(["perf", "script", "-i", data, "-F", "ip,sym"],
                            capture_output=True, text=True).stdout
    counts = Counter(short_name(line.split(maxsplit=1)[1]) if len(line.split()) > 1
                     else "[unknown]" for line in script.splitlines() if line.strip())
    total = sum(counts.values())
    print(f"reference task, tube.L_t = {args.tube:g} m, {args.scheme} at rtol {args.rtol:g}: "
          f"{per_run * 1e3:.2f} "
          f"ms a run{', time series kept' if args.record else ''}, {run.n_steps} steps, "
          f"{run.n_fev} evaluations; {total} samples")
    for name, n in counts.most_common(args.top):
        print(f"  {100 * n / total:5.1f} %  {name}")
    os.remove(map_path)
    shutil.rmtree(cache, ignore_errors=True)


if __name__ == "__main__":
    main()
