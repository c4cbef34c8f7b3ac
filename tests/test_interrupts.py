"""Interrupts, termination and the wall-clock budget: prompt, clean, never a crash."""

from __future__ import annotations

import select
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import pneusim
import pneusim.engines.compiled as compiled_engine

LONG = """
name = "long"
[[steps]]
name = "extend"
phase = "extend"
valve = 1.0
until = "x >= extended - 0.0005"
[[steps]]
name = "dwell"
phase = "dwell"
duration = 600.0
[parameters.tube]
segments = 16
[parameters.solver]
dt_out = 0.05
"""
"""Ten minutes of dwell behind finely cut tubes: about a minute of computing."""


def _long_task() -> pneusim.Scenario:
    return pneusim.Scenario("long", (
        pneusim.Step("extend", "extend", valve=1.0, until="x >= extended - 0.0005"),
        pneusim.Step("dwell", "dwell", duration=600.0)))


@pytest.fixture(scope="module", autouse=True)
def _warm_cache() -> None:
    """Compile or load the engine once, so that each signal lands in an integration."""
    subprocess.run([sys.executable, "-c", "import pneusim; pneusim.simulate()"],
                   check=True, capture_output=True, timeout=600)


READY = "import sys\nimport pneusim.cli\nprint('ready', flush=True)\n"
"""What each child runs first, once its imports are done: the signals below are timed from
that line, not from the child's start (importing pneusim alone takes 0.7-2.3 s on the
machines of this project, longer under load)."""
CLI = [sys.executable, "-c", READY + "sys.exit(pneusim.cli.main())"]
"""``python -m pneusim`` with the ready line first (its arguments follow)."""


def _start(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(args, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _signal_and_wait(proc: subprocess.Popen, sig: int, after: float = 2.0
                     ) -> tuple[int, str, str, float]:
    """Send ``sig`` ``after`` seconds after the child's ready line; its code, output, errors
    (the ready line read off) and how long it took to end after the signal."""
    ready, _, _ = select.select([proc.stdout], [], [], 120.0)
    assert ready and proc.stdout.readline() == "ready\n", proc.communicate()
    time.sleep(after)
    assert proc.poll() is None, proc.communicate()
    t0 = time.monotonic()
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, out, err, time.monotonic() - t0


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"),
                                              (signal.SIGTERM, 143, "terminated")])
def test_a_signal_during_a_compiled_run_ends_the_command_promptly_and_cleanly(tmp_path, sig,
                                                                           code, word):
    (tmp_path / "long.toml").write_text(LONG)
    proc = _start([*CLI, "run", "long.toml", "--out", "out"], tmp_path)
    rc, _, err, waited = _signal_and_wait(proc, sig)
    assert rc == code, err
    assert err.strip().splitlines() == [f"pneusim: {word}"]
    assert waited < 10.0
    assert not (tmp_path / "out").exists()
    assert not [p for p in tmp_path.rglob("*") if p.name.endswith(".tmp")]


def test_an_interrupt_through_the_python_api_is_a_keyboard_interrupt_not_a_crash(tmp_path):
    code = textwrap.dedent("""
        import pneusim
        task = pneusim.Scenario("long", (
            pneusim.Step("extend", "extend", valve=1.0, until="x >= extended - 0.0005"),
            pneusim.Step("dwell", "dwell", duration=600.0)))
        system = pneusim.System().with_overrides({"tube.segments": 16})
        try:
            pneusim.simulate(system, task, pneusim.SolverOptions(dt_out=0.05))
        except KeyboardInterrupt as exc:
            print("caught", type(exc).__name__, exc.__context__ is None)
        """)
    proc = _start([sys.executable, "-c", READY + code], tmp_path)
    rc, out, err, waited = _signal_and_wait(proc, signal.SIGINT)
    assert rc == 0, err
    assert out.strip() == "caught KeyboardInterrupt True"
    assert "SystemError" not in err and waited < 10.0


def test_an_interrupted_batch_stops_its_workers_promptly(tmp_path):
    code = textwrap.dedent("""
        import pneusim
        from pneusim.batch import run_batch
        task = pneusim.Scenario("long", (
            pneusim.Step("extend", "extend", valve=1.0, until="x >= extended - 0.0005"),
            pneusim.Step("dwell", "dwell", duration=600.0)))
        try:
            run_batch([{"tube.segments": 16, "load.M_L": m} for m in (1.0, 2.0, 3.0, 4.0)],
                      scenario=task, workers=2)
        except KeyboardInterrupt:
            print("interrupted")
        """)
    proc = _start([sys.executable, "-c", READY + code], tmp_path)
    rc, out, err, waited = _signal_and_wait(proc, signal.SIGINT, after=3.0)
    assert rc == 0 and out.strip() == "interrupted", err
    assert waited < 15.0


def test_an_interrupted_batch_can_keep_the_variants_it_finished(tmp_path):
    code = textwrap.dedent("""
        import pneusim
        from pneusim.batch import run_batch
        task = pneusim.Scenario("out", (
            pneusim.Step("extend", "extend", valve=1.0, until="x >= extended - 0.0005",
                         timeout=600.0),))
        force = [0.0, 0.0, 5000.0, 5000.0]  # the last two cannot extend: 600 s to wait
        result = run_batch([{"tube.segments": 16, "load.F_L": f} for f in force],
                           scenario=task, workers=1, keep_on_interrupt=True)
        print(result.interrupted, list(result.summary.status))
        """)
    proc = _start([sys.executable, "-c", READY + code], tmp_path)
    rc, out, err, waited = _signal_and_wait(proc, signal.SIGINT, after=4.0)
    assert rc == 0, err
    assert out.strip() == ("True ['ok', 'ok', 'not run: interrupted (Ctrl-C)', "
                           "'not run: interrupted (Ctrl-C)']")
    assert waited < 15.0


@pytest.mark.parametrize("engine", ["compiled", "scipy"])
def test_a_run_that_outlasts_its_budget_ends_with_a_diagnosis(engine):
    options = pneusim.SolverOptions(engine=engine, dt_out=0.05, max_seconds=0.5)
    system = pneusim.System().with_overrides({"tube.segments": 16})
    if engine == "compiled":  # load the engine first: the budget is for integrating
        pneusim.simulate(pneusim.System(), pneusim.reference_task())
    t0 = time.monotonic()
    with pytest.raises(pneusim.SimulationError) as info:
        pneusim.simulate(system, _long_task(), options)
    assert time.monotonic() - t0 < 5.0
    text = str(info.value)
    assert "the wall-clock budget of 0.5 s (solver.max_seconds) ran out" in text
    assert "steps averaged" in text and "state x=" in text
    assert 0.0 < info.value.t < 600.0


@pytest.mark.parametrize("scheme", ["trbdf2", "bdf"])
def test_where_the_compiled_calls_pause_does_not_change_the_results(monkeypatch, scheme):
    # the NDF's differences, order and step count are carried across the calls too
    runs = {}
    options = pneusim.SolverOptions(scheme=scheme)
    for chunk in (10**9, 7):
        monkeypatch.setattr(compiled_engine, "CHUNK", chunk)
        runs[chunk] = [pneusim.simulate(pneusim.System().with_overrides(over),
                                        pneusim.reference_task(bridging), options)
                       for over in ({}, {"tube.L_t": 0.0}) for bridging in (False, True)]
    for a, b in zip(runs[10**9], runs[7], strict=True):
        assert np.array_equal(a.timeseries.to_numpy(), b.timeseries.to_numpy())
        assert (a.n_steps, a.n_fev) == (b.n_steps, b.n_fev)


def test_time_excused_for_a_compile_is_not_counted_against_the_budget():
    from pneusim.engines.interrupts import Guard

    spent, excused = Guard(max_seconds=0.05), Guard(max_seconds=0.05)
    excused.excuse(10.0)  # what a compile of the engine took
    time.sleep(0.1)
    assert spent.out_of_time() and not excused.out_of_time()
    assert not Guard().out_of_time()  # no budget: never out of time


def test_a_run_killed_while_simulating_leaves_nothing_and_hinders_nothing(tmp_path):
    (tmp_path / "long.toml").write_text(LONG)
    proc = _start([*CLI, "run", "long.toml", "--out", "out"], tmp_path)
    rc, _, _, _ = _signal_and_wait(proc, signal.SIGKILL)
    assert rc == -signal.SIGKILL
    assert not (tmp_path / "out").exists()
    done = subprocess.run([sys.executable, "-m", "pneusim", "run", "--out", "out", "--set",
                           "solver.rtol=1e-4"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert (tmp_path / "out" / "summary.json").exists()


def test_a_huge_cylinder_behind_a_small_valve_ends_in_seconds_not_minutes():
    # a 2 m bore with a 20 m stroke once failed only after minutes
    system = pneusim.System().with_overrides({"cylinder.D": 2.0, "cylinder.d": 0.5,
                                              "cylinder.L": 20.0})
    task = pneusim.Scenario("push", (pneusim.Step("extend", "extend", valve=1.0,
                                                  until="x >= extended - 0.0005",
                                                  timeout=1.0),))
    t0 = time.monotonic()
    s = pneusim.simulate(system, task, pneusim.SolverOptions(dt_out=0.01)).summary
    assert time.monotonic() - t0 < 30.0
    assert s["extension_status"] == "timed out" and s["supply_air_kg"] > 0.0
