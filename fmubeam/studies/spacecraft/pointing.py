"""The three-axis pointing studies of ``fmubeam cosim``: ``slew3d`` and ``jitter``.

Each study is a :class:`PointingStudy` (the craft, the command, the run settings, how its
figures are measured) run three ways by :func:`~fmubeam.studies.spacecraft.study.run_study`:

- **co-simulation**: one unit per model of :class:`~.craft.CraftDesign`, stepped by
  fmubeam's master (the system is also written as an SSP file that libcosim and
  ``fmpy.ssp`` run as it is);
- **monolithic**: the same models composed into one unit
  (:func:`~fmubeam.studies.cosim.monolithic.compose_models`), one solver, no coupling
  error: the reference of the co-simulation;
- **rigid**: the craft with rigid arrays (their inertia added to the bus), composed the
  same way: what the flexibility changes.

All three name their columns ``<unit>.<variable>``, so one function compares them
(:func:`~fmubeam.studies.cosim.results.compare_results`), and every figure of the report
comes from :mod:`fmubeam.studies.metrics` (:func:`measure`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fmubeam.fmu import build_fmu
from fmubeam.fmu.solver import SolverSettings
from fmubeam.runtime.instance import UnitCallError, UnitLoadError
from fmubeam.runtime.simulate import simulate
from fmubeam.studies import metrics
from fmubeam.studies.cosim import (
    CoSimulation,
    CoSimulationError,
    System,
    compare_results,
    compose_models,
    monolithic_start_values,
)
from fmubeam.studies.spacecraft.craft import (
    CraftDesign,
    eigen_axis_rotation,
    reference_start_values,
)
from fmubeam.studies.spacecraft.systems import PRECISE_SOLVER

Progress = Callable[[str], None]
RUNS = ("co-simulation", "monolithic", "rigid")
SLEW_AXIS = (1.0, 1.0, 1.0)
SLEW_ANGLE = 0.5


def quiet(message: str) -> None:
    """The default progress report: none."""


@dataclass(frozen=True)
class PointingStudy:
    """A craft, what it is commanded to do, how it is run and how it is measured.

    ``settle_band``: the pointing error (rad) within which the craft counts as settled;
    ``window``: the time window (s) over which jitter and the pointing error are measured;
    ``start_values``: start values of the units beyond the commanded attitude; the master
    settings: ``step_size``, ``method`` and ``extrapolation`` of fmubeam's run, and
    ``explicit_step_size`` for explicit masters (the SSP file's, for other tools).
    """

    name: str
    description: str
    design: CraftDesign
    commanded: tuple[float, float, float, float]
    stop_time: float
    settle_band: float
    window: tuple[float, float]
    start_values: dict[str, dict[str, float]] = field(default_factory=dict)
    step_size: float = 0.01
    method: str = "jacobi"
    extrapolation: str = "linear"
    explicit_step_size: float = 0.01

    def unit_start_values(self) -> dict[str, dict[str, float]]:
        """Every start value of the co-simulated units, by unit."""
        values = {unit: dict(v) for unit, v in self.design.start_values().items()}
        for unit, more in self.start_values.items():
            values.setdefault(unit, {}).update(more)
        values.setdefault("controller", {}).update(reference_start_values(self.commanded))
        return values

    def bus_start(self, state: str) -> tuple[float, ...]:
        """Start values of the bus unit's states ``bus.<state>[i]`` (``"q"``: the attitude,
        ``"omega"``: the body rate): the model's, or the study's where it sets them."""
        given = self.unit_start_values().get("bus", {})
        states = self.design.models()["bus"].states
        prefix = f"bus.{state}["
        return tuple(given.get(v.name, v.start) for v in states if v.name.startswith(prefix))


def axis_text(axis: tuple[float, ...]) -> str:
    """An axis as written, with its normalisation: (1, 1, 1)/√3."""
    components = ", ".join(f"{a:g}" for a in axis)
    square = sum(a * a for a in axis)
    return f"({components})" if square == 1 else f"({components})/√{square:g}"


def slew3d_study(design: CraftDesign | None = None) -> PointingStudy:
    """Eigen-axis slew by :data:`SLEW_ANGLE` about :data:`SLEW_AXIS` from rest, with the
    design's flexible arrays."""
    design = design or CraftDesign()
    return PointingStudy(
        name="slew3d",
        description=(
            f"eigen-axis slew by {SLEW_ANGLE:g} rad about {axis_text(SLEW_AXIS)} of a bus with "
            f"{design.arrays} flexible solar arrays, star tracker and gyro, {design.wheels} "
            "reaction wheels"
        ),
        design=design,
        commanded=eigen_axis_rotation(SLEW_AXIS, SLEW_ANGLE),
        stop_time=80.0,
        settle_band=1e-3,
        window=(70.0, 80.0),
        explicit_step_size=0.005,  # Jacobi with inputs held is stable to 0.011 s here
    )


def jitter_study(
    design: CraftDesign | None = None, wheel_speed: float = 3.0, imbalance: float = 1e-3
) -> PointingStudy:
    """Fine pointing at the start attitude while wheel 1, spinning at ``wheel_speed``
    (rad/s relative to the bus) with a dynamic ``imbalance`` (kg·m²), shakes the craft; the
    four wheels are biased at ±``wheel_speed`` in the null space of the mounting matrix (no
    net momentum), so that the disturbance turns near the arrays' first bending frequency."""
    design = design or CraftDesign()
    if design.wheels != 4:
        raise ValueError("the jitter study biases four wheels in the null space; give wheels=4")
    biased = [wheel_speed, -wheel_speed, wheel_speed, -wheel_speed]
    return PointingStudy(
        name="jitter",
        description=(
            f"fine pointing with wheel 1 at {wheel_speed:g} rad/s carrying a dynamic imbalance "
            f"of {imbalance:g} kg·m², a bus with {design.arrays} flexible solar arrays"
        ),
        design=design,
        commanded=(1.0, 0.0, 0.0, 0.0),
        stop_time=60.0,
        settle_band=1e-6,
        window=(30.0, 60.0),
        start_values={
            "wheels": {
                "wheel[1].imbalance": imbalance,
                **{f"wheel[{i + 1}].Omega": speed for i, speed in enumerate(biased)},
            }
        },
    )


STUDIES: dict[str, Callable[[], PointingStudy]] = {"slew3d": slew3d_study, "jitter": jitter_study}


@dataclass(frozen=True)
class StudyUnits:
    """The units of a study: the co-simulated ones by unit name, the two composed ones."""

    units: dict[str, Path]
    monolithic: Path
    rigid: Path


def build_study_units(
    study: PointingStudy,
    cache_dir: str | os.PathLike | None = None,
    solver: SolverSettings | None = None,
    progress: Progress = quiet,
) -> StudyUnits:
    """Build (or take from the cache) every unit a study runs."""
    design, solver = study.design, solver or PRECISE_SOLVER

    def build(label: str, model) -> Path:
        started = time.perf_counter()
        path = build_fmu(model, cache_dir=cache_dir, solver=solver)
        progress(f"{study.name}: unit {label} ready ({time.perf_counter() - started:.1f} s)")
        return path

    units = {}
    built: dict[int, Path] = {}
    for name, model in design.models(flexible=True).items():
        if id(model) not in built:  # the arrays share one model
            built[id(model)] = build(name, model)
        units[name] = built[id(model)]
    # named after the craft, not the study: studies of one craft share these units
    monolithic = compose_models("craft_monolithic", design.models(True), design.connections(True))
    rigid = compose_models("craft_rigid", design.models(False), design.connections(False))
    return StudyUnits(units, build("monolithic", monolithic), build("rigid", rigid))


def study_system(study: PointingStudy, units: StudyUnits) -> System:
    """The co-simulated craft as a System (what the SSP file holds)."""
    return System(
        name=study.name,
        description=study.description,
        units=units.units,
        connections=study.design.connections(True),
        start_values=study.unit_start_values(),
        stop_time=study.stop_time,
        step_size=study.step_size,
        method=study.method,
        extrapolation=study.extrapolation,
        explicit_step_size=study.explicit_step_size,
    )


def attitude(result: np.ndarray) -> np.ndarray:
    """The bus's attitude quaternions of a result, N × 4."""
    return np.column_stack([result[f"bus.bus.q[{i}]"] for i in (1, 2, 3, 4)])


def measure(study: PointingStudy, result: np.ndarray) -> dict[str, float]:
    """The figures of a run (every one from :mod:`fmubeam.studies.metrics`).

    ``pointing error``: largest angle to the commanded attitude in the window;
    ``settling time``: when that angle enters ``settle_band`` for good; ``jitter``: RMS of
    the angle's variation over the window; the largest sampled body rate, wheel speed and
    array tip deflection (in or out of plane) over the whole run.
    """
    t = result["time"]
    error = metrics.pointing_error(attitude(result), study.commanded)
    start, stop = study.window
    rate = np.sqrt(sum(result[f"bus.bus.omega[{i}]"] ** 2 for i in (1, 2, 3)))
    figures = {
        "pointing error": metrics.largest_deviation(t, error, start),
        "settling time": metrics.settling_time(t, error, study.settle_band),
        "jitter": metrics.jitter(t, error, start, stop),
        "peak rate": metrics.largest_deviation(t, rate, t[0]),
    }
    speeds = [
        n for n in result.dtype.names if n.startswith("wheels.wheel[") and n.endswith("speed")
    ]
    figures["peak wheel speed"] = max(metrics.largest_deviation(t, result[n], t[0]) for n in speeds)
    tips = [n for n in result.dtype.names if n.endswith((".tip.v", ".tip.w"))]
    if tips:
        figures["peak tip deflection"] = max(
            metrics.largest_deviation(t, result[n], t[0]) for n in tips
        )
    return figures


@dataclass
class Run:
    """One run of a study: its result (partial if it failed), wall time and failure."""

    label: str
    result: np.ndarray | None = None
    seconds: float = 0.0
    failure: str | None = None
    note: str = ""


@dataclass
class StudyOutcome:
    """What :func:`~fmubeam.studies.spacecraft.study.run_study` did: the runs, their
    figures, the coupling error, the files."""

    study: PointingStudy
    runs: dict[str, Run]
    figures: dict[str, dict[str, float]] = field(default_factory=dict)
    coupling: dict[str, float] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)

    @property
    def failed(self) -> bool:
        return any(run.failure for run in self.runs.values())


def coupling_error(result: np.ndarray, reference: np.ndarray, study: PointingStudy) -> dict:
    """The co-simulation's largest differences from the monolithic run: of the pointing
    error (rad), of the body rates (rad/s), of the wheel speeds (rad/s), of the tip
    deflections (m), on the monolithic run's time points."""
    with_error = [
        _with_pointing_error(run, study) for run in (result, reference)
    ]  # one more column in each, the same naming
    differences = compare_results(*with_error)
    groups = {
        "pointing error": ["pointing.error"],
        "rate": [f"bus.bus.omega[{i}]" for i in (1, 2, 3)],
        "wheel speed": [n for n in differences if n.startswith("wheels.wheel[") and "speed" in n],
        "tip deflection": [n for n in differences if n.endswith((".tip.v", ".tip.w"))],
    }
    return {group: max(differences[n] for n in names) for group, names in groups.items() if names}


def _with_pointing_error(result: np.ndarray, study: PointingStudy) -> np.ndarray:
    names = [*result.dtype.names, "pointing.error"]
    extended = np.zeros(len(result), dtype=[(n, float) for n in names])
    for name in result.dtype.names:
        extended[name] = result[name]
    extended["pointing.error"] = metrics.pointing_error(attitude(result), study.commanded)
    return extended


def cosimulate_run(
    study: PointingStudy, system: System, overrides: dict, progress: Progress
) -> Run:
    run = Run("co-simulation")
    stop_time = overrides.get("stop_time") or study.stop_time
    next_report = [0.1]

    def report(now: float, end: float) -> None:
        if now >= next_report[0] * end - 1e-9 or now >= end:
            progress(f"{study.name}: co-simulation at t = {now:g} of {end:g} s")
            next_report[0] += 0.1

    started = time.perf_counter()
    try:
        with CoSimulation(system) as master:
            run.result = master.run(
                stop_time,
                overrides.get("step_size"),
                overrides.get("method"),
                overrides.get("extrapolation"),
                progress=report,
            )
            statistics = master.statistics
        run.note = (
            f"{system.method if not overrides.get('method') else overrides['method']}, "
            f"{statistics.macro_steps} macro steps, {statistics.iterations} coupling iterations"
        )
    except CoSimulationError as error:
        run.result, run.failure = error.partial, str(error)
    run.seconds = time.perf_counter() - started
    return run


def simulate_run(
    label: str, unit: Path, study: PointingStudy, stop_time: float, step: float
) -> Run:
    run = Run(label)
    present = study.design.models(flexible=label != "rigid")
    values = {k: v for k, v in study.unit_start_values().items() if k in present}
    started = time.perf_counter()
    try:
        run.result = simulate(
            unit,
            start_values=monolithic_start_values(values),
            stop_time=stop_time,
            output_interval=step,
        )
    except (UnitCallError, UnitLoadError) as error:
        run.failure = str(error)
    run.seconds = time.perf_counter() - started
    return run
