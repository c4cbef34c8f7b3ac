"""Regressions of inputs that once crashed, hung or misled: each now gets its one line.

Every case is one that a user, or a user's machine, met: a traceback where exit code 2 and
one line were promised, a read that blocked for ever, a message that hid the rule, a run
that failed where the other engine went through.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

import pneusim
from pneusim.analysis import check_rows
from pneusim.cli import main


def _error(capsys: pytest.CaptureFixture[str], argv: list[str], out: Path,
           needles: list[str], seconds: float = 30.0) -> str:
    """Run ``argv``: exit 2 within ``seconds``, one error line naming ``needles``, no files."""
    t0 = time.monotonic()
    rc = main([*argv, "--out", str(out)])
    took = time.monotonic() - t0
    captured = capsys.readouterr()
    assert rc == 2, captured
    lines = [line for line in captured.err.splitlines() if "compiling" not in line]
    assert len(lines) == 1 and lines[0].startswith("pneusim: error: "), captured.err
    assert "Traceback" not in captured.err
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert took < seconds
    try:
        assert not out.exists() or not any(out.iterdir())
    except OSError:  # a name the file system refuses: nothing can have been written there
        pass
    return lines[0]


@pytest.mark.parametrize("setting, needles", [
    ("tube.D_t=1e-300", ["tube.D_t = 1e-300 m", ">= 0.0001"]),
    ("cylinder.V01=1e-300", ["cylinder.V01 = 1e-300 m^3", ">= 1e-09"]),
    ("solver.max_steps=1e30", ["solver.max_steps", "<= 1e+12"]),
    ("solver.max_rows=100000000000000000000", ["solver.max_rows", "<= 1e+09"]),
    ("valve.n_h=1000000000000000000000000000000", ["valve.n_h", "integer >= 1 and <= 1000"]),
    ("valve.n_h=2.5", ["valve.n_h = 2.5: must be an integer"]),
    ("gas.kappa=1.7", ["gas.kappa = 1.7", "<= 1.6666666666666667"]),
])
def test_absurd_settings_are_refused_up_front_with_the_rule(tmp_path, capsys, setting,
                                                            needles):
    _error(capsys, ["run", "--set", setting], tmp_path / "out", needles, seconds=5.0)


@pytest.mark.parametrize("line, needles", [
    ("P1 = 1e300", ["initial.P1 = 1e+300 Pa", "[1, 1e+08] Pa"]),
    ("P2 = 1e-300", ["initial.P2 = 1e-300 Pa", "[1, 1e+08] Pa"]),
    ("T1 = 1e300", ["initial.T1 = 1e+300 K", "[1, 2000] K"]),
    ("T2 = 1e-300", ["initial.T2 = 1e-300 K", "[1, 2000] K"]),
    ("v = 1e300", ["initial.v = 1e+300 m/s", "[-100, 100] m/s"]),
    ("v = -1e10", ["initial.v = -1e+10 m/s"]),
])
def test_extreme_initial_values_are_refused(tmp_path, capsys, line, needles):
    path = tmp_path / "task.toml"
    path.write_text(f'name = "x"\n[initial]\n{line}\n[[steps]]\nname = "d"\nduration = 0.01\n')
    _error(capsys, ["run", str(path)], tmp_path / "out", needles, seconds=5.0)


def test_a_command_just_outside_its_range_is_shown_with_every_digit(tmp_path, capsys):
    path = tmp_path / "task.toml"
    path.write_text('name = "x"\n[[steps]]\nname = "d"\nvalve = 1.0000001\nduration = 0.01\n')
    _error(capsys, ["run", str(path)], tmp_path / "out", ["valve = 1.0000001", "[-1, 1]"])


def test_a_parameter_file_that_is_a_fifo_or_a_device_is_refused_not_read(tmp_path, capsys):
    fifo = tmp_path / "params.toml"
    os.mkfifo(fifo)
    _error(capsys, ["run", "--params", str(fifo)], tmp_path / "out",
           ["params.toml", "not a regular file"], seconds=5.0)
    _error(capsys, ["run", "--params", "/dev/zero"], tmp_path / "out",
           ["/dev/zero", "not a regular file"], seconds=5.0)


def test_an_oversized_parameter_file_is_refused(tmp_path, capsys):
    path = tmp_path / "huge.toml"
    path.write_bytes(b"# " + b"x" * 11_000_000 + b"\n")
    _error(capsys, ["run", "--params", str(path)], tmp_path / "out", ["huge.toml", "bytes"])


def test_output_paths_that_cannot_be_folders_are_refused_plainly(tmp_path, capsys):
    long = tmp_path / ("a" * 300)
    line = _error(capsys, ["run"], long, ["file name too long"], seconds=5.0)
    assert len(line) < 200
    link = tmp_path / "dangling"
    link.symlink_to(tmp_path / "nowhere" / "at-all")
    _error(capsys, ["run"], link, ["symbolic link to nothing", "nowhere"], seconds=5.0)


@pytest.mark.parametrize("args, needles", [
    (["optimise", "--limit", "1.45", "--richer", "-1"], ["--richer -1"]),
    (["optimise", "--limit", "1.45", "--max-seconds", "0"], ["--max-seconds 0"]),
    (["optimise", "--limit", "1.45", "--max-seconds", "nan"], ["--max-seconds nan"]),
    (["optimise", "--limit", "1.45", "--max-seconds", "-5"], ["--max-seconds -5"]),
    (["optimise", "--limit", "nan"], ["--limit nan"]),
    (["compare", "--retract-bridge", "1e308"], ["retract_bridge = 1e+308 s", "[0, 3600]"]),
])
def test_bad_design_options_are_refused_before_any_run(tmp_path, capsys, args, needles):
    _error(capsys, args, tmp_path / "out", needles, seconds=5.0)


def test_a_row_count_in_a_refusal_is_short():
    hour = pneusim.Scenario("long", (pneusim.Step("dwell", "dwell", duration=3600.0),) * 40)
    with pytest.raises(pneusim.ParameterError) as info:
        check_rows(hour, pneusim.SolverOptions(dt_out=1e-9, max_rows=10))
    assert "1.44e+14 rows" in str(info.value)


@pytest.mark.parametrize("engine", ["compiled", pytest.param("scipy", marks=pytest.mark.slow)])
def test_a_dead_volume_at_its_lower_limit_runs_on_both_engines(engine):  # scipy: 12 s
    # The piston, stopping hard against a chamber of 1 mm^3, once overshot its stop in one
    # step by more than the chamber is long; that step is now retried shorter.
    system = pneusim.System().with_overrides({"cylinder.V01": 1e-9, "cylinder.V02": 1e-9})
    s = pneusim.simulate(system, options=pneusim.SolverOptions(engine=engine)).summary
    assert s["completed"]
    assert s["extension_time_s"] == pytest.approx(0.1417, rel=2e-3)
    assert s["retraction_time_s"] == pytest.approx(0.1771, rel=2e-3)


@pytest.mark.parametrize("settings, needles", [
    (["tube.L_t=1e-6"], ["tube.L_t = 1e-06 m", "shorter than 0.01 m", "give 0"]),
    (["tube.L_t=1e-3", "tube.segments=64"], ["tube.L_t = 0.001 m"]),
    (["tube.L_t=0.02", "tube.segments=64"], ["0.312 mm long", "fewer segments"]),
])
def test_a_tube_whose_delay_would_bound_every_step_to_nanoseconds_is_refused(
        tmp_path, capsys, settings, needles):
    # once ran for minutes: no step may exceed one segment's delay
    args = ["run"] + [a for s in settings for a in ("--set", s)]
    _error(capsys, args, tmp_path / "out", needles, seconds=5.0)


class _Sampled(pneusim.Controller):
    sample_time = 1e-3

    def __init__(self, command=0.5):
        self.command = command

    def update(self, m):
        return pneusim.Command(valve=self.command)


def _controlled(ctrl, duration=0.05):
    return pneusim.Scenario("c", (pneusim.Step("c", controller=ctrl, duration=duration),))


def test_a_sample_time_changed_after_the_step_was_made_is_checked_again():
    ctrl = _Sampled()
    task = _controlled(ctrl)
    ctrl.sample_time = 0.0  # once looped for ever, memory growing
    with pytest.raises(pneusim.ControllerError, match="sample_time = 0.0"):
        pneusim.simulate(scenario=task)


def test_a_command_beyond_the_float_range_is_a_controller_error():
    with pytest.raises(pneusim.ControllerError, match="not a finite number"):
        pneusim.simulate(scenario=_controlled(_Sampled(10**400)))


def test_a_controller_that_would_keep_millions_of_samples_is_refused_up_front():
    fast = _Sampled()
    fast.sample_time = 1e-6
    task = _controlled(fast, duration=3600.0)
    t0 = time.monotonic()
    with pytest.raises(pneusim.ParameterError, match="3.6e\\+09 samples"):
        pneusim.simulate(scenario=task, options=pneusim.SolverOptions(dt_out=10.0))
    assert time.monotonic() - t0 < 1.0


def test_a_task_of_thousands_of_steps_runs_and_plots_in_seconds(tmp_path, capsys):
    # 5,000 one-millisecond steps once took 196 s and 574 MB, most of it the plot drawing a
    # line and a label per step on every axis.
    steps = "".join(f'[[steps]]\nname = "s{i}"\nvalve = {1.0 if i % 2 else -1.0}\n'
                    'duration = 0.001\n' for i in range(3000))
    path = tmp_path / "many.toml"
    path.write_text('name = "many"\n[initial]\nx = "mid"\nP1 = "ambient"\nP2 = "ambient"\n'
                    + steps)
    t0 = time.monotonic()
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    assert time.monotonic() - t0 < 60.0
    assert (tmp_path / "out" / "run.png").stat().st_size > 1000
    capsys.readouterr()


# --- writers ----------------------------------------------------------------------------

SHORT_TASK = """
name = "short"
[initial]
x = "80 mm"
[[steps]]
name = "extend"
phase = "extend"
valve = 1.0
until = "x >= extended - 0.0005"
timeout = 1.0
"""


def test_four_writers_on_one_folder_leave_one_complete_consistent_set(tmp_path):
    import json
    import subprocess
    import sys

    (tmp_path / "short.toml").write_text(SHORT_TASK)
    procs = [subprocess.Popen([sys.executable, "-m", "pneusim", "run", "short.toml", "--out",
                               "out", "--set", f"load.M_L={m}"], cwd=tmp_path,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for m in (1.0, 2.0, 3.0, 4.0)]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    out = tmp_path / "out"
    names = sorted(p.name for p in out.iterdir())
    assert names == [".pneusim-results", "cycles.csv", "inputs.toml", "run.png",
                     "summary.json", "timeseries.csv"]
    summary = json.loads((out / "summary.json").read_text())
    last = (out / "timeseries.csv").read_text().splitlines()[-1].split(",")
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    m_sup = float(last[header.index("m_sup")])
    assert m_sup == pytest.approx(summary["supply_air_kg"], rel=1e-8)  # one run's set
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".out.")]
    assert leftovers == []


def test_a_folder_holding_other_files_is_refused_not_replaced(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    t0 = time.monotonic()
    assert main(["run", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds files that are not results" in err and "notes.txt" in err
    assert time.monotonic() - t0 < 5.0  # refused before the simulation
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    assert (out / "notes.txt").read_text() == "keep me"


def test_the_folder_the_command_runs_in_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc = main(["run", "--out", "."])
    assert rc == 2 and "the folder this command runs in" in capsys.readouterr().err


def test_a_failed_write_leaves_the_previous_results_whole(tmp_path, capsys, monkeypatch):
    from pneusim import outputs

    out = tmp_path / "out"
    assert main(["run", "--out", str(out), "--set", "solver.rtol=1e-4"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def disk_full(*args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(outputs, "write_json", disk_full)
    assert main(["run", "--out", str(out), "--set", "load.M_L=4"]) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    capsys.readouterr()


def test_a_writer_killed_midway_leaves_no_partial_results_under_the_final_name(tmp_path):
    import subprocess
    import sys

    code = (
        "import os, signal, pneusim\n"
        "from pneusim import outputs\n"
        "r = pneusim.simulate(options=pneusim.SolverOptions(rtol=1e-4))\n"
        "real = outputs.write_json\n"
        "def dying(*a):\n"
        "    real(*a)\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
        "outputs.write_json = dying\n"
        "outputs.write_outputs(r, 'out')\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          timeout=300)
    assert proc.returncode == -9
    assert not (tmp_path / "out").exists()
    # the next run is not hindered by what the killed one left (a hidden folder)
    assert main(["run", "--out", str(tmp_path / "out"), "--set", "solver.rtol=1e-4"]) == 0
    assert (tmp_path / "out" / "summary.json").exists()
