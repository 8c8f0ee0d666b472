"""The runs of the validation study: every unit and reference, in worker processes.

Units are built in parallel worker processes (one unit per formulation, modes and hub
kind; the spin-up cases share a unit through its parameters) and cached by content hash in
``$FMUBEAM_CACHE``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from multiprocessing import get_context
from typing import TYPE_CHECKING

import numpy as np

from fmubeam.model.axial import COMPLETE, ROD
from fmubeam.studies import metrics

if TYPE_CHECKING:
    from fmubeam.model.modes import Modes

from fmubeam.studies.validation.cases import (
    CASES_BY_KEY,
    COSTLY,
    MODES_CASE,
    SOLVER,
    Case,
    ReferenceRun,
    StudySettings,
    formulation_registry,
    run_reference,
)
from fmubeam.studies.validation.measures import (
    FrequencyCheck,
    Measures,
    closed_form_stretch,
    frequency_check,
    measure,
)


@dataclass(frozen=True)
class RunRequest:
    """One simulation of a unit: a label, parameter values, optionally a torque input."""

    label: str
    start_values: dict[str, float]
    case: str
    free_hub: bool = False


@dataclass(frozen=True)
class UnitRequest:
    """One unit to build (formulation, modes, hub kind) and the runs it serves."""

    formulation: str
    modes: Modes
    case: str  # the case whose beam and hub the unit is built for
    runs: tuple[RunRequest, ...]
    stop_time: float
    output_interval: float
    cache_dir: str | None


@dataclass
class RunResult:
    """Histories of one run (time, tip.v, tip.u when the unit has it, hub.omega, H)."""

    request: RunRequest
    formulation: str
    modes: Modes
    axial_basis: str | None
    histories: dict[str, np.ndarray]
    run_seconds: float
    build_seconds: float
    failure: str | None = None


def _output_names(formulation: str, free_hub: bool) -> list[str]:
    names = ["tip.v", "hub.omega"]
    if formulation_registry().get(formulation).axial != "rigid":
        names.append("tip.u")
    if free_hub:
        names += ["H", "energy.kinetic", "energy.strain"]
    return names


def _torque_table(case: Case, stop_time: float, interval: float) -> np.ndarray:
    """Torque samples held over each communication step: the value at the step's middle,
    so the impulse over every step is right to second order."""
    torque = case.torque()
    times = metrics.time_grid(0.0, stop_time, interval)
    table = np.zeros(times.size, dtype=[("time", float), ("hub.torque", float)])
    table["time"] = times
    table["hub.torque"] = [torque(t + 0.5 * interval) for t in times]
    return table


def run_unit(request: UnitRequest) -> list[RunResult]:
    """Build (or fetch from the cache) one unit and run it for every requested run."""
    from fmubeam.fmu import build_fmu
    from fmubeam.model.assembly import build_model
    from fmubeam.runtime.simulate import UnitCallError, UnitRunner

    case = CASES_BY_KEY[request.case]
    names = _output_names(request.formulation, case.free)
    started = time.perf_counter()
    # a free hub's spin rate is a state, exposed under its own name
    computed = [n for n in names if not (case.free and n == "hub.omega")]
    model = build_model(
        request.formulation, case.beam_properties, case.hub, request.modes, outputs=computed
    )
    path = build_fmu(model, cache_dir=request.cache_dir, solver=SOLVER)
    build_seconds = time.perf_counter() - started
    results = []
    with UnitRunner(path) as runner:
        for run in request.runs:
            started = time.perf_counter()
            signal = (
                _torque_table(CASES_BY_KEY[run.case], request.stop_time, request.output_interval)
                if run.free_hub
                else None
            )
            failure = None
            try:
                data = runner.simulate(
                    start_values=run.start_values,
                    stop_time=request.stop_time,
                    output_interval=request.output_interval,
                    input=signal,
                    output=names,
                )
                histories = {"time": np.array(data["time"])}
                histories.update({n: np.array(data[n]) for n in names})
            except UnitCallError as error:  # a divergent model may stop its solver
                failure = error.reasons[0] if error.reasons else str(error)
                histories = {}
            except Exception as error:  # any other failure of one run is reported too
                failure = f"{type(error).__name__}: {error}"
                histories = {}
            results.append(
                RunResult(
                    run,
                    request.formulation,
                    request.modes,
                    model.summary.axial_basis,
                    histories,
                    time.perf_counter() - started,
                    build_seconds,
                    failure,
                )
            )
    return results


@dataclass
class Study:
    """Everything the report shows."""

    settings: StudySettings
    references: dict[str, ReferenceRun]
    runs: dict[str, dict[str, RunResult]]  # case -> formulation -> run (main modes)
    measures: dict[str, dict[str, Measures]]
    mode_runs: dict[str, dict[int, Measures]]  # formulation -> in-plane modes -> measures
    locking: dict[str, dict[int, Measures]]  # basis -> axial modes -> measures
    frequencies: FrequencyCheck
    closed_form: dict[str, float]  # case -> ρAΩ²L³/(3EA) (prescribed spin only)
    wall_seconds: float = 0.0
    build_seconds: float = 0.0
    run_seconds: float = 0.0
    unit_count: int = 0
    failures: list[str] = field(default_factory=list)


def _unit_requests(settings: StudySettings) -> list[UnitRequest]:
    """The units of the study and the runs each serves, biggest first."""
    from fmubeam.model.modes import Modes

    requests: list[UnitRequest] = []
    spinup = [k for k in settings.cases if not CASES_BY_KEY[k].free]
    free = [k for k in settings.cases if CASES_BY_KEY[k].free]

    def spinup_run(key: str, case_key: str, label: str) -> RunRequest:
        case = CASES_BY_KEY[case_key]
        beam = case.beam_properties
        values = {
            "spinup.Omega_s": case.Omega_s,
            "spinup.T_s": case.T_s,
            "beam.L": beam.L,
            "beam.rhoA": beam.rhoA,
            "beam.EI": beam.EI,
        }
        spec = formulation_registry().get(key)
        if spec.has_axial_field or key == "laskin":
            values["beam.EA"] = beam.EA
        if key == "likins":
            values["likins.Omega"] = case.Omega_s
        return RunRequest(label, values, case_key)

    common = dict(
        stop_time=settings.stop_time,
        output_interval=settings.output_interval,
        cache_dir=settings.cache_dir,
    )
    for key in formulation_registry().KEYS:
        modes = settings.modes(key)
        runs = [spinup_run(key, c, "main") for c in spinup]
        if runs:
            requests.append(UnitRequest(key, modes, spinup[0], tuple(runs), **common))
        for case_key in free:
            run = RunRequest("main", {}, case_key, free_hub=True)
            requests.append(UnitRequest(key, modes, case_key, (run,), **common))
    if MODES_CASE in settings.cases:
        for key in formulation_registry().KEYS:
            if key == "conventional":  # diverges: its error says nothing about the modes
                continue
            for count in settings.mode_study_counts(key):
                if count == settings.inplane_modes:
                    continue  # the main unit's run is reused
                run = spinup_run(key, MODES_CASE, "modes")
                requests.append(
                    UnitRequest(key, settings.modes(key, count), MODES_CASE, (run,), **common)
                )
        for basis in (ROD.name, COMPLETE.name):
            for count in settings.locking_axial_counts:
                modes = Modes(
                    inplane=settings.locking_inplane_modes, axial=count, axial_basis=basis
                )
                run = spinup_run("hanagud_sarkar", MODES_CASE, f"locking:{basis}")
                requests.append(UnitRequest("hanagud_sarkar", modes, MODES_CASE, (run,), **common))
    requests.sort(key=lambda r: -_cost_guess(r))
    return requests


def _cost_guess(request: UnitRequest) -> float:
    """Rough relative build cost, to start the slowest units first."""
    n = request.modes.inplane + request.modes.axial
    return (3.0 if request.formulation in COSTLY else 1.0) * n**2


def _progress(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def run_study(
    settings: StudySettings | None = None, progress: Callable[[str], None] = _progress
) -> Study:
    """Run the whole study: references, every unit and run, frequencies; returns the data."""
    settings = settings or StudySettings()
    started = time.perf_counter()
    requests = _unit_requests(settings)
    total_runs = sum(len(r.runs) for r in requests)
    progress(
        f"validation study: {len(requests)} units, {total_runs} unit runs, "
        f"{len(settings.cases)} reference cases, {settings.workers} workers"
    )
    context = get_context("spawn")
    references: dict[str, ReferenceRun] = {}
    results: list[RunResult] = []
    with ProcessPoolExecutor(max_workers=settings.workers, mp_context=context) as pool:
        reference_jobs: dict[Future, str] = {
            pool.submit(run_reference, key, settings): key for key in settings.cases
        }
        frequency_job = pool.submit(frequency_check, settings)
        unit_jobs = [pool.submit(run_unit, request) for request in requests]
        done = 0
        for job in as_completed([*reference_jobs, frequency_job, *unit_jobs]):
            if job is frequency_job:
                frequencies = job.result()
                progress(f"frequency check: {frequencies.seconds:.1f} s")
                continue
            if job in reference_jobs:
                reference = references[reference_jobs[job]] = job.result()
                progress(
                    f"reference {reference.case}: levels {reference.levels}, estimated peak "
                    f"error {reference.peak_error:.2g} m, {reference.seconds:.1f} s"
                )
                continue
            for result in job.result():
                done += 1
                results.append(result)
                progress(_describe_run(done, total_runs, result))
    study = _assemble(settings, references, results, frequencies)
    study.wall_seconds = time.perf_counter() - started
    progress(f"validation study done in {study.wall_seconds:.0f} s")
    return study


def _describe_run(done: int, total: int, result: RunResult) -> str:
    modes = result.modes
    label = result.request.label
    head = (
        f"[{done:3d}/{total}] {result.request.case:<11} {result.formulation:<15} "
        f"{modes.inplane:2d} in-plane {modes.axial if result.axial_basis else 0:2d} axial "
        f"({label})"
    )
    if result.failure:
        return f"{head}: FAILED {result.failure[:80]}"
    peak = float(np.max(np.abs(result.histories["tip.v"])))
    return (
        f"{head}: build {result.build_seconds:5.1f} s, run {result.run_seconds:5.2f} s, "
        f"max |tip v| {peak:.4g} m"
    )


def _assemble(
    settings: StudySettings,
    references: dict[str, ReferenceRun],
    results: list[RunResult],
    frequencies: FrequencyCheck,
) -> Study:
    runs: dict[str, dict[str, RunResult]] = {key: {} for key in settings.cases}
    measures: dict[str, dict[str, Measures]] = {key: {} for key in settings.cases}
    mode_runs: dict[str, dict[int, Measures]] = {}
    locking: dict[str, dict[int, Measures]] = {ROD.name: {}, COMPLETE.name: {}}
    failures = []
    build_seconds: dict[tuple, float] = {}
    run_seconds = 0.0
    for result in results:
        # the spin-up cases share a unit; modes "auto" and the basis it picks are one unit
        modes = replace(result.modes, axial_basis=result.axial_basis or ROD.name)
        unit = (result.formulation, modes, result.request.free_hub)
        build_seconds[unit] = result.build_seconds
        run_seconds += result.run_seconds
        case_key = result.request.case
        case = CASES_BY_KEY[case_key]
        if result.failure:
            failures.append(f"{case_key} {result.formulation} {result.modes}: {result.failure}")
            continue
        values = measure(result.histories, references[case_key], case.T_s)
        label = result.request.label
        if label == "main":
            runs[case_key][result.formulation] = result
            measures[case_key][result.formulation] = values
            in_study = result.modes.inplane in settings.mode_study_counts(result.formulation)
            if case_key == MODES_CASE and result.formulation != "conventional" and in_study:
                mode_runs.setdefault(result.formulation, {})[result.modes.inplane] = values
        elif label == "modes":
            mode_runs.setdefault(result.formulation, {})[result.modes.inplane] = values
        else:
            locking[label.split(":")[1]][result.modes.axial] = values
    closed_form = {
        key: closed_form_stretch(CASES_BY_KEY[key].beam_properties, CASES_BY_KEY[key].Omega_s)
        for key in settings.cases
        if not CASES_BY_KEY[key].free
    }
    return Study(
        settings,
        references,
        runs,
        measures,
        {
            k: dict(sorted(mode_runs[k].items()))
            for k in formulation_registry().KEYS
            if k in mode_runs
        },
        {k: dict(sorted(v.items())) for k, v in locking.items()},
        frequencies,
        closed_form,
        build_seconds=sum(build_seconds.values()),
        run_seconds=run_seconds,
        unit_count=len(build_seconds),
        failures=failures,
    )
