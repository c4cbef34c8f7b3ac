"""Batches agree row by row with single runs, controllers included, and fail row by row."""

import numpy as np
import pandas as pd
import pytest

import pneusim
from pneusim.batch import run_batch, run_scenarios
from pneusim.controllers import PID, StateFeedback

FIGURES = ("supply_air_kg", "exhaust_air_kg", "cycle_time_s")


def _move(controller):
    return pneusim.Scenario("move", (pneusim.Step("move", controller=controller,
                                                  duration=0.4),))


def _check_rows_match_single_runs(table, variants, task_of):
    for i, over in enumerate(variants):
        assert table.status[i] == "ok", table.status[i]
        single = pneusim.simulate(pneusim.System().with_overrides(over), task_of())
        for key in FIGURES:
            assert table[key][i] == pytest.approx(single.summary[key], rel=1e-9, abs=1e-15), \
                (i, key)


def test_identical_variants_of_a_controlled_move_give_identical_rows_equal_to_simulate():
    task = _move(StateFeedback(0.05))
    variants = [{"load.M_L": 1.0}] * 6
    table = run_batch(pd.DataFrame(variants), scenario=task, workers=2).summary
    assert table.supply_air_kg.nunique() == 1
    _check_rows_match_single_runs(table, variants, lambda: task)


def test_every_row_of_a_mixed_controlled_batch_equals_its_single_run():
    task = _move(PID(0.03))
    variants = [{"load.M_L": m, "supply.Ps": p}
                for m, p in zip([0.5, 4.0, 1.0, 8.0, 2.0, 0.0], [7e5, 6e5, 8e5, 7e5, 5e5, 6e5],
                                strict=True)]
    table = run_batch(variants, scenario=task, workers=2).summary
    _check_rows_match_single_runs(table, variants, lambda: task)


def test_the_users_controller_is_not_touched_by_a_batch():
    ctrl = StateFeedback(0.05)
    run_batch([{}, {}], scenario=_move(ctrl))
    assert not hasattr(ctrl, "integral")  # reset() ran only on the copies


def test_a_task_can_be_given_as_a_function_building_a_new_scenario_per_variant():
    built = []

    def task():
        built.append(1)
        return _move(StateFeedback(0.05))

    variants = [{"load.M_L": 1.0}, {"load.M_L": 3.0}]
    table = run_batch(variants, scenario=task).summary
    assert len(built) == 2
    _check_rows_match_single_runs(table, variants, task)


def test_a_controller_that_cannot_be_copied_fails_its_rows_with_the_way_out():
    import threading

    class Locked(StateFeedback):
        def __init__(self):
            super().__init__(0.05)
            self.lock = threading.Lock()

    table = run_batch([{}], scenario=_move(Locked())).summary
    assert table.status[0].startswith("failed: scenario 'move': its controller cannot be "
                                      "copied")
    assert "function that builds a new Scenario" in table.status[0]


def test_run_scenarios_copies_a_controlled_scenario_listed_twice():
    task = _move(StateFeedback(0.05))
    table = run_scenarios([task, task, task], workers=2)
    assert table.supply_air_kg.nunique() == 1
    single = pneusim.simulate(pneusim.System(), task)
    assert table.supply_air_kg[0] == pytest.approx(single.summary["supply_air_kg"], rel=1e-9)


class _Raises(pneusim.Controller):
    sample_time = 1e-3

    def __init__(self, exc):
        self.exc = exc

    def update(self, m):
        if m.t > 0.01:
            raise self.exc
        return pneusim.Command(valve=0.5)


@pytest.mark.parametrize("exc, text", [
    (ZeroDivisionError("float division by zero"), "ZeroDivisionError: float division"),
    (np.linalg.LinAlgError("Singular matrix"), "LinAlgError: Singular matrix"),
    (pneusim.ScenarioError("a bad step"), "failed: a bad step"),
])
def test_an_exception_in_one_variant_is_its_own_row(exc, text):
    def task():
        return _move(_Raises(exc))

    res = run_scenarios([pneusim.reference_task(False), task, pneusim.reference_task(True)])
    assert list(res.status[[0, 2]]) == ["ok", "ok"]
    assert res.status[1].startswith("failed: ") and text in res.status[1]


def test_an_initial_state_outside_one_variants_stroke_is_its_own_row():
    task = pneusim.Scenario("start", (pneusim.Step("dwell", "dwell", duration=0.05),),
                            pneusim.Initial(x=0.09))
    table = run_batch([{"cylinder.L": 0.2}, {"cylinder.L": 0.1}], scenario=task).summary
    assert table.status[0] == "ok"
    assert table.status[1].startswith("failed: initial.x = 0.09 m: must lie within")
