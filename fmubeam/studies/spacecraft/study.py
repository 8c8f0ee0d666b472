"""A pointing study run end to end: build, run three ways, measure, write the files.

Above :mod:`~fmubeam.studies.spacecraft.pointing` (the studies, their runs and measures)
and :mod:`~fmubeam.studies.spacecraft.pointing_report` (their report and figure), so that
neither of those imports the other's caller.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from fmubeam.studies.cosim import result_units, write_csv, write_ssp
from fmubeam.studies.spacecraft.pointing import (
    RUNS,
    PointingStudy,
    Progress,
    StudyOutcome,
    build_study_units,
    cosimulate_run,
    coupling_error,
    measure,
    quiet,
    simulate_run,
    study_system,
)
from fmubeam.studies.spacecraft.pointing_report import plot_study, write_report


def run_study(
    study: PointingStudy,
    output: str | os.PathLike,
    *,
    cache_dir: str | os.PathLike | None = None,
    progress: Progress = quiet,
    stop_time: float | None = None,
    step_size: float | None = None,
    method: str | None = None,
    extrapolation: str | None = None,
    figure_format: str = "png",
    annotations: tuple[str, ...] = (),
) -> StudyOutcome:
    """Build, run the three ways, measure, and write the study's files into ``output``:
    ``<name>.ssp``, ``result.csv`` (co-simulation), ``monolithic.csv``, ``rigid.csv``,
    ``<name>.<figure_format>`` and ``report.md``; each CSV header names its unit
    (``annotations``: as for :func:`write_ssp`). A run
    that fails keeps what it had recorded and its reason; the others still run and the
    report says what failed."""
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    if stop_time is not None:
        study = dataclasses.replace(study, window=clipped_window(study.window, stop_time))
    units = build_study_units(study, cache_dir=cache_dir, progress=progress)
    system = study_system(study, units)
    files = [write_ssp(system, output / f"{study.name}.ssp", annotations=annotations)]
    progress(f"{study.name}: wrote {files[0]}")
    overrides = {
        "stop_time": stop_time,
        "step_size": step_size,
        "method": method,
        "extrapolation": extrapolation,
    }
    runs = {"co-simulation": cosimulate_run(study, system, overrides, progress)}
    end, step = stop_time or study.stop_time, step_size or study.step_size
    for label, unit in (("monolithic", units.monolithic), ("rigid", units.rigid)):
        progress(f"{study.name}: {label} run")
        runs[label] = simulate_run(label, unit, study, end, step)
    outcome = StudyOutcome(study, runs, files=files)
    units_of = {
        "co-simulation": result_units(units.units),
        "monolithic": result_units({"monolithic": units.monolithic}, prefixed=False),
        "rigid": result_units({"rigid": units.rigid}, prefixed=False),
    }
    for label, csv in zip(RUNS, ("result.csv", "monolithic.csv", "rigid.csv"), strict=True):
        run = runs[label]
        if run.result is not None and len(run.result):
            files.append(write_csv(run.result, output / csv, units_of[label]))
            if len(run.result) > 1:
                outcome.figures[label] = measure(study, run.result)
    cosim, mono = runs["co-simulation"].result, runs["monolithic"].result
    if cosim is not None and mono is not None and len(cosim) > 1:
        outcome.coupling = coupling_error(cosim, mono, study)
    files.append(plot_study(outcome, output / f"{study.name}.{figure_format}"))
    files.append(write_report(outcome, output / "report.md"))
    return outcome


def clipped_window(window: tuple[float, float], stop_time: float) -> tuple[float, float]:
    """The measuring window cut at ``stop_time``; moved to end there, its length kept, if
    the run stops before the window starts."""
    start, stop = window
    if stop_time > start:
        return start, min(stop, stop_time)
    return max(0.0, stop_time - (stop - start)), stop_time
