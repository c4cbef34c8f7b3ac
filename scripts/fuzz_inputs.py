"""Fuzz the input files and ``--set`` values (issue 5): many more cases than the tests.

The generators and the oracle of ``tests/test_fuzz_inputs.py`` (imported from there), with
the inputs of the known bugs drawn too (unless ``--no-known``)::

    python scripts/fuzz_inputs.py --cases 20000 --main 300 --budget 300 --seed 1

``--cases`` cases go to the loaders (``files.load_parameters``, ``files.load_scenario``,
``files.parse_set``); ``--main`` more go through the command line (``cli.main``
in-process, valid runs stopped at their first step by ``--set solver.max_steps=1``). Each
is ``loaded`` (for a command line: accepted, and its run stopped or finished),
``rejected`` (the documented error: one line, naming the source) or ``bad`` (anything
else: another exception, a traceback, a message of several lines, a hang). The script
prints how many were tried, loaded and rejected, and every bad one, grouped by the known
bug it matches (F1-F6 of the tests) or as new, with a short reproducer. Exit status 1 if
anything new was found.
"""

from __future__ import annotations

import argparse
import collections
import random
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import test_fuzz_inputs as fz  # noqa: E402


def _show(kind: str, payload: Any, limit: int = 400) -> str:
    text = repr(payload)
    if len(text) > limit:
        text = text[: limit // 2] + f" ...({len(text)} chars)... " + text[-limit // 2:]
    return f"{kind}: {text}"


def main(argv: list[str] | None = None) -> int:
    """Run the fuzzer; print the figures; return 1 if anything new was found."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=5000, help="cases through the loaders")
    p.add_argument("--main", type=int, default=200, help="cases through cli.main")
    p.add_argument("--budget", type=float, default=300.0, help="wall-clock budget, s")
    p.add_argument("--seed", type=int, default=int(time.time()) % 100000)
    p.add_argument("--no-known", action="store_true",
                   help="draw only what the CI tests draw (no inputs of known bugs)")
    p.add_argument("--show", type=int, default=3, help="reproducers shown per group")
    a = p.parse_args(argv)
    known = not a.no_known
    print(f"input fuzz: seed {a.seed}, {a.cases} loader cases, {a.main} command lines, "
          f"budget {a.budget:g} s, known-bug inputs {'drawn' if known else 'not drawn'}",
          flush=True)
    rng = random.Random(a.seed)
    tmp = Path(tempfile.mkdtemp(prefix="pneusim-fuzz-"))
    t0 = time.perf_counter()
    counts: collections.Counter[tuple[str, str, str]] = collections.Counter()
    groups: dict[str, list[str]] = collections.defaultdict(list)
    slow: list[tuple[float, str]] = []
    try:
        plan = [("loaders", i) for i in range(a.cases)] + [("main", i) for i in range(a.main)]
        # The loaders get half the budget when command lines follow, these the rest.
        for where, i in plan:
            elapsed = time.perf_counter() - t0
            if where == "loaders" and elapsed > a.budget / (2 if a.main else 1):
                continue
            if where == "main" and elapsed > a.budget:
                break
            kind, payload = fz.make_case(rng, known)
            c0 = time.perf_counter()
            if where == "loaders":
                v = fz.check_case(kind, payload, tmp)
            else:
                case_dir = tmp / f"main{i}"
                case_dir.mkdir()
                argv_, out = fz.main_argv(kind, payload, case_dir)
                v = fz.check_main(argv_, out)
                shutil.rmtree(case_dir, ignore_errors=True)
            dt = time.perf_counter() - c0
            slow.append((dt, f"{where} {kind}"))
            counts[(where, kind, v.status)] += 1
            if v.status == "bad":
                bug = fz.known_bug(v.detail) or "new"
                groups[bug].append(f"{where} {v.detail}\n      {_show(kind, payload)}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    wall = time.perf_counter() - t0
    print()
    total = sum(counts.values())
    print(f"tried {total} inputs in {wall:.0f} s (seed {a.seed})")
    for where in ("loaders", "main"):
        sub = {k: n for k, n in counts.items() if k[0] == where}
        if not sub:
            continue
        by_status = collections.Counter()
        for (_, _, status), n in sub.items():
            by_status[status] += n
        kinds = collections.Counter()
        for (_, kind, _), n in sub.items():
            kinds[kind] += n
        print(f"  {where:<8} {sum(sub.values()):6d}: "
              + ", ".join(f"{by_status[s]} {s}" for s in ("loaded", "rejected", "bad"))
              + "  (" + ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) + ")")
    slow.sort(reverse=True)
    print("slowest: " + ", ".join(f"{dt:.2f} s ({what})" for dt, what in slow[:3]))
    names = {"F1": "huge integer literal", "F2": "integer of more than 4300 digits",
             "F3": "deep nesting", "F4": "slow regular expression (hang)",
             "F5": "extreme accepted value crashes the run",
             "F6": "line break in an unknown key: error of several lines", "new": "NEW"}
    for bug in sorted(groups, key=lambda b: (b == "new", b)):
        items = groups[bug]
        print(f"\n{bug} ({names.get(bug, bug)}): {len(items)} input(s)")
        for line in items[: a.show if bug != "new" else 20]:
            print(f"    {line}")
    new = len(groups.get("new", []))
    print(f"\nfound: {sum(len(v) for v in groups.values())} bad inputs, {new} new")
    return 1 if new else 0


if __name__ == "__main__":
    sys.exit(main())
