"""What the whole test session shares."""

import os
import subprocess
import sys
from collections.abc import Callable

import pytest

import pneusim


@pytest.fixture(scope="session", autouse=True)
def _engine_compiled_once() -> None:
    """Compile the engine (or find it in the cache) once, before any test runs.

    Without this the first test to call the compiled engine would pay its compile (about
    20 s on an idle machine, a minute or more under load), and a check with a time limit
    that happened to run first would fail for it. In a child process, so that the cache is
    written and each test process, and every worker a test starts, loads it. Nothing to do
    when numba is told not to compile (``NUMBA_DISABLE_JIT=1``).
    """
    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        return
    done = subprocess.run([sys.executable, "-c", "import pneusim; pneusim.simulate().timeseries"],
                          capture_output=True, text=True, timeout=1800)
    if done.returncode != 0:
        pytest.fail(f"the compiled engine could not be built:\n{done.stderr}")


@pytest.fixture(scope="session")
def reference_run() -> Callable[[str, bool], pneusim.Result]:
    """``simulate()`` of the reference task on an engine at its default options, run once.

    Called as ``reference_run(engine, bridging)``. Several files check the same run (scipy's
    with its tubes takes 10-15 s); each gets the one result, which no test may change.
    """
    runs: dict[tuple[str, bool], pneusim.Result] = {}

    def run(engine: str, bridging: bool = False) -> pneusim.Result:
        if (engine, bridging) not in runs:
            runs[engine, bridging] = pneusim.simulate(
                scenario=pneusim.reference_task(bridging),
                options=pneusim.SolverOptions(engine=engine))
        return runs[engine, bridging]

    return run
