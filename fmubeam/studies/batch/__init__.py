"""Batch runs: parameter sweeps of units, in worker processes or on Dask.

    from fmubeam.studies.batch import build_units, sweep

    units = build_units(["kane", "vigneron"], beam="kane1987")   # built once, here
    rows = sweep(units, grid={"spinup.Omega_s": [4.0, 6.0, 10.0]}, stop_time=30.0,
                 output="sweep.csv", workers=2)
    rows[0]["peak_tip_v"], rows[0]["status"], rows[0]["wall_time"]

One row per run: the unit, the parameters, summary values (signed peaks of the tip
deflections and the hub torque, the residual amplitude of tip.v after the settle time,
all as :mod:`fmubeam.studies.metrics` defines them, the final hub rate, outputs at chosen
times), the status ("ok" or "failed" with a message), the time reached, the wall and CPU
time of the run (their ratio shows how much other work on the machine slowed it) and the
worker.

Rows go to the CSV file as they arrive (its header gives each column's unit,
``peak_tip_v [m]``, ``spinup.Omega_s [rad/s]``; the rows use the bare names); calling
:func:`sweep` again with the same file skips the runs already in it (a run is identified
by a hash of its unit label, the unit's GUID, its start values and the run settings), so
an interrupted sweep resumes. A worker process that crashes is replaced; the runs it had
in flight are rerun one at a time, and only a run that crashes a worker on its own is
recorded as failed.

Each worker extracts a unit once and reuses one instance: reset, set, initialise, step.
(No FMU-state snapshot: these units compute nothing at initialisation, so reset + set +
initialise costs microseconds; see benchmarks/README.md.) Runs travel in chunks to
amortise the cost of a task. ``workers=1`` runs in this process; ``workers > 1`` uses a
process pool, whose workers get the path of the unit; ``scheduler="local"`` or an address
uses a Dask cluster (``pip install "fmubeam[dask]"``), whose workers get the unit itself:
its bytes, sent once per worker and kept in the worker's unit cache under their SHA-256,
so that workers on other machines need only fmubeam installed (docs/cluster.md).

The modules: :mod:`~.plan` (settings, runs and their keys, columns), :mod:`~.executors`
(the worker's unit session; this process, a process pool or Dask), :mod:`~.results` (the
CSV file, progress, other formats, the plot).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from fmubeam.studies.batch.executors import (
    RunFailed,
    UnitSession,
    run_chunk,
    run_in_pool,
    run_in_process,
    run_on_dask,
    session_for,
)
from fmubeam.studies.batch.plan import (
    FAILED,
    OK,
    STATUS_COLUMNS,
    SUMMARY_COLUMNS,
    SUMMARY_NAMES,
    TEXT_COLUMNS,
    Row,
    Run,
    RunSettings,
    chunked,
    column_units,
    default_chunk_size,
    grid_points,
    plan_runs,
    run_key,
    sample_column,
)
from fmubeam.studies.batch.results import (
    ResultsFile,
    SweepBusyError,
    parse_value,
    plot_sweep,
    to_pandas,
    to_structured_array,
    write_parquet,
)
from fmubeam.studies.progress import Progress

__all__ = [
    "FAILED",
    "OK",
    "STATUS_COLUMNS",
    "SUMMARY_COLUMNS",
    "SUMMARY_NAMES",
    "Row",
    "Run",
    "RunFailed",
    "RunSettings",
    "SweepBusyError",
    "UnitSession",
    "build_units",
    "check_names",
    "column_units",
    "grid_points",
    "plan_runs",
    "plot_sweep",
    "run_chunk",
    "run_key",
    "sample_column",
    "session_for",
    "sweep",
    "to_pandas",
    "to_structured_array",
    "unit_models",
    "write_parquet",
]


def sweep(
    units: Mapping[str, str | os.PathLike] | str | os.PathLike,
    grid: Mapping[str, Sequence[float]] | None = None,
    parameter_sets: Sequence[Mapping[str, float | int]] | None = None,
    *,
    stop_time: float | None = None,
    output_interval: float | None = None,
    start_time: float = 0.0,
    bounds: Mapping[str, float] | None = None,
    samples: Mapping[str, Sequence[float]] | None = None,
    settle_time: float | None = None,
    time_limit: float | None = None,
    unit_values: Mapping[str, Mapping[str, float | int]] | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    chunk_size: int | None = None,
    output: str | os.PathLike | None = None,
    retry_failed: bool = False,
    progress: bool = False,
    on_rows: Callable[[list[Row]], None] | None = None,
) -> list[Row]:
    """Run every unit at every parameter set; one row per run, in plan order.

    units           {label: path of a .fmu} (a single path is labelled by its file name)
    grid            {name: values}: every combination; combined with ``parameter_sets``
                    (each set extended by each grid point) when both are given
    stop_time, output_interval
                    communication grid (default: the unit's default experiment)
    bounds          {output: largest |value|}: a run past it fails as diverged
    samples         {output: times}: columns "<output>@<time>" with the value at each time
    settle_time     start of the residual (default: the run's spinup.T_s)
    time_limit      wall seconds after which a run is stopped and recorded as failed
    unit_values     {label: {name: value}}: start values of each unit under the swept ones
    workers         1: this process; more: a process pool of that size
    scheduler       "local" (a Dask LocalCluster of ``workers``) or a Dask scheduler address;
                    a LocalCluster spawns its workers, so a script calls this under
                    ``if __name__ == "__main__":``
    chunk_size      runs per task (default: about eight tasks per worker, at most 32)
    output          CSV file: rows appended as they arrive; the runs already in it are not
                    redone (``retry_failed`` redoes the failed ones). The file is locked
                    while the sweep runs: a second sweep into it raises SweepBusyError
    progress        a progress line on stderr
    on_rows         called in this process with each batch of new rows, after writing them
    """
    if isinstance(units, str | os.PathLike):
        units = {Path(units).stem: units}
    if not units:
        raise ValueError("give at least one unit")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    points = grid_points(grid or {})
    sets = [dict(s) for s in parameter_sets] if parameter_sets is not None else [{}]
    combined = [{**s, **p} for s in sets for p in points]
    settings = RunSettings(
        stop_time=None if stop_time is None else float(stop_time),
        output_interval=None if output_interval is None else float(output_interval),
        start_time=float(start_time),
        bounds=tuple((name, float(limit)) for name, limit in (bounds or {}).items()),
        samples=tuple((name, float(at)) for name, times in (samples or {}).items() for at in times),
        settle_time=None if settle_time is None else float(settle_time),
        time_limit=None if time_limit is None else float(time_limit),
    )
    if stop_time is not None:
        late = [at for _, at in settings.samples if not start_time <= at <= stop_time]
        if late:
            raise ValueError(f"sample times {late} lie outside [{start_time}, {stop_time}]")
    runs, types = plan_runs(units, combined, settings, unit_values)
    columns = ["key", "unit", *types, *SUMMARY_NAMES,
               *(sample_column(n, t) for n, t in settings.samples), *STATUS_COLUMNS]  # fmt: skip
    column_types: dict[str, type] = {c: float for c in columns}
    column_types.update({c: str for c in TEXT_COLUMNS})
    column_types.update(types)

    results = None
    if output is not None:
        results = ResultsFile(output, columns, column_units(units, columns))
    finished: dict[str, Row] = {}
    if results is not None:
        scan = Progress(len(results.rows), progress and len(results.rows) > 0,
                        what="sweep: reading the finished runs", unit="row")  # fmt: skip
        for key, stored in results.rows.items():
            scan.update()
            if retry_failed and stored["status"] != OK:
                continue
            finished[key] = {c: parse_value(stored[c], column_types[c]) for c in columns}
        scan.done()
    todo = [run for run in runs if run.key not in finished]
    todo = list({run.key: run for run in todo}.values())  # identical runs once
    size = chunk_size or default_chunk_size(len(todo), workers)
    chunks = chunked(todo, size)
    if scheduler is not None:
        batches = run_on_dask(chunks, settings, workers, scheduler)
    elif workers == 1:
        batches = run_in_process(chunks, settings)
    else:
        batches = run_in_pool(chunks, settings, workers)

    bar = Progress(len(todo), progress, what="sweep", unit="run")
    failed = 0
    try:
        for rows in batches:
            for row in rows:
                finished[row["key"]] = row
                if results is not None:
                    results.append(row)
            failed += sum(row["status"] != OK for row in rows)
            bar.update(len(rows), failed=failed)
            if on_rows is not None:
                on_rows(rows)
        table = [{c: finished[run.key].get(c, math.nan) for c in columns} for run in runs]
        if output is not None:  # still under the lock of the CSV file
            write_parquet(table, Path(output).with_suffix(".parquet"))
    finally:
        close = getattr(batches, "close", None)
        if close is not None:
            close()  # shuts the pool or the cluster down
        bar.done()
        if results is not None:
            results.close()
    return table


def unit_models(
    formulations: Sequence[str],
    *,
    beam: str = "kane1987",
    hub: Any = None,
    modes: Any = None,
    outputs: Sequence[str] | None = ("tip.u", "tip.v", "hub.omega", "hub.torque"),
) -> dict[str, Any]:
    """The model of each formulation that :func:`build_units` builds (nothing compiled):
    bad keys, beams and modes fail here, before any build."""
    from fmubeam.model.assembly import build_model

    return {
        key: build_model(
            key, beam, hub=hub, modes=modes, outputs=list(outputs) if outputs is not None else None
        )
        for key in formulations
    }


def check_names(
    models: Mapping[str, Any],
    settable: Sequence[str] | Mapping[str, Sequence[float]] = (),
    recorded: Sequence[str] = (),
) -> None:
    """Every swept name is a settable variable (state, input, parameter, ``solver.*``) and
    every bounded or sampled name a recorded one (output or state) of every model; a
    ValueError names the unit, the name, the closest allowed names and all of them. When
    ``settable`` maps the names to their swept values, each value must lie in the
    variable's declared range (a ValueError names the unit, the value and the range)."""
    import difflib

    from fmubeam.fmu.solver import BY_NAME, SOLVER_PARAMETER_NAMES

    for label, model in models.items():
        states = list(model.state_names)
        allowed = {
            "settable": [*model.parameter_names, *model.input_names, *states,
                         *SOLVER_PARAMETER_NAMES],
            "recorded": [*model.output_names, *states],
        }  # fmt: skip
        for what, names in (("settable", settable), ("recorded", recorded)):
            for name in names:
                if name in allowed[what]:
                    continue
                close = difflib.get_close_matches(name, allowed[what], n=3)
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                raise ValueError(
                    f"unit {label!r} has no {what} variable {name!r}{hint}; {what}: "
                    f"{', '.join(allowed[what])}"
                )
        if not isinstance(settable, Mapping):
            continue
        declared = {v.name: v for v in model.states + model.inputs + model.parameters}
        for name, values in settable.items():
            for value in values:
                if name in BY_NAME:
                    BY_NAME[name].check(value)
                    continue
                problem = declared[name].range_error(value)
                if problem:
                    raise ValueError(f"unit {label!r}: {problem}")


def build_units(
    formulations: Sequence[str],
    *,
    beam: str = "kane1987",
    hub: Any = None,
    modes: Any = None,
    outputs: Sequence[str] | None = ("tip.u", "tip.v", "hub.omega", "hub.torque"),
    cache_dir: str | os.PathLike | None = None,
    solver: Mapping[str, float] | None = None,
    models: Mapping[str, Any] | None = None,
) -> dict[str, Path]:
    """Build (or take from the cache) one unit per formulation, here, before a sweep
    (``models``: those of :func:`unit_models`, if already made)."""
    from fmubeam.fmu import build_fmu

    if models is None:
        models = unit_models(formulations, beam=beam, hub=hub, modes=modes, outputs=outputs)
    return {
        key: build_fmu(model, cache_dir=cache_dir, solver=dict(solver or {}))
        for key, model in models.items()
    }
