"""Batches: many variants of a system and task, run in parallel on the compiled engine.

A batch is a table of overrides, one row per variant (columns ``PART.NAME``, as in
:meth:`pneusim.System.with_overrides`). Every row is validated before anything runs; the
variants then run on the compiled engine in as many threads as there are cores (the engine
releases Python's lock while it integrates). Memory grows with what is kept: one summary row
per variant by default, a decimated time series per variant only on request.

A variant whose integration fails does not stop the batch: its row says ``failed`` with the
reason, and its figures are empty.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

import pandas as pd

from .analysis import simulate, summarise
from .params import System
from .scenario import Scenario, reference_task
from .solver import SimulationError, SolverOptions


@dataclass
class BatchResult:
    """One summary row per variant and, on request, each variant's time series."""

    summary: pd.DataFrame
    series: list[pd.DataFrame | None] | None = None


def _rows(variants: pd.DataFrame | Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    if isinstance(variants, pd.DataFrame):
        return [{k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}
                for row in variants.to_dict(orient="records")]
    return [dict(v) for v in variants]


def run_batch(variants: pd.DataFrame | Iterable[Mapping[str, Any]],
              system: System | None = None, scenario: Scenario | None = None,
              options: SolverOptions | None = None, *, series: bool = False,
              series_dt: float = 0.01, workers: int | None = None) -> BatchResult:
    """Run every variant (a row of overrides) of ``system`` on ``scenario``.

    ``series=True`` keeps each variant's time series, sampled every ``series_dt`` seconds.
    ``workers`` threads run the variants (default: one per core).
    """
    system = System() if system is None else system
    scenario = reference_task(False) if scenario is None else scenario
    options = SolverOptions() if options is None else options
    options = replace(options, engine="compiled",
                      dt_out=series_dt if series else options.dt_out)
    rows = _rows(variants)
    systems = [system.with_overrides(r) for r in rows]  # validate all before running
    from .engine import CompiledRun

    def one(i: int) -> tuple[dict[str, Any], pd.DataFrame | None]:
        sys_i = systems[i]
        try:
            if series:
                res = simulate(sys_i, scenario, options)
                return {"status": "ok", **res.summary}, res.timeseries
            run = CompiledRun(sys_i, scenario, options, record=False)
            summary = summarise(sys_i, scenario, run.steps, run.y0, run.y)
            return {"status": "ok", **summary, "n_steps": run.n_steps}, None
        except SimulationError as exc:
            return {"status": f"failed: {exc}"}, None

    results = _parallel(one, len(systems), workers)
    table = pd.DataFrame([{**rows[i], **results[i][0]} for i in range(len(rows))])
    return BatchResult(table, [r[1] for r in results] if series else None)


def _parallel(one: Callable[[int], Any], n: int, workers: int | None) -> list[Any]:
    """``[one(i) for i in range(n)]`` in threads (the first alone: it loads the engine)."""
    if n == 0:
        return []
    first = one(0)  # compile or load the engine once, before the threads start
    with ThreadPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool:
        return [first, *pool.map(one, range(1, n))]


def run_scenarios(scenarios: Sequence[Scenario], system: System | None = None,
                  options: SolverOptions | None = None, *,
                  workers: int | None = None) -> pd.DataFrame:
    """Run several scenarios on one system in parallel; one summary row per scenario.

    Each row has ``status`` (``ok`` or ``failed: reason``) and the figures of
    :func:`pneusim.analysis.summarise`.
    """
    system = System() if system is None else system
    options = SolverOptions() if options is None else options
    options = replace(options, engine="compiled")
    from .engine import CompiledRun

    def one(i: int) -> dict[str, Any]:
        try:
            run = CompiledRun(system, scenarios[i], options, record=False)
        except SimulationError as exc:
            return {"status": f"failed: {exc}"}
        summary = summarise(system, scenarios[i], run.steps, run.y0, run.y)
        return {"status": "ok", **summary, "n_steps": run.n_steps}

    return pd.DataFrame(_parallel(one, len(scenarios), workers))
