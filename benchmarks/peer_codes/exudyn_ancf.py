"""Exudyn with ANCF cable elements on fmubeam's spin-up cases: a finite-element peer.

A general multibody code, used the way its users model a beam clamped to a driven hub, on
the same cases as fmubeam's units: Kane's or Wu & Haug's beam clamped at the hub axis, the
hub spun up along Kane's profile, 30 s from rest and undeformed, the tip displacement in
the hub frame every 0.01 s. :func:`run_exudyn` runs one case and measures its CPU time;
``main`` runs the convergence study (elements × step sizes) and writes
``benchmarks/results/exudyn_*.csv``.

Model, in the inertial frame (Exudyn 1.13):

- beam: ``elements`` equal ``ObjectANCFCable2D`` elements on ``NodePoint2DSlope1`` nodes
  (coordinates x, y, x', y'). Euler-Bernoulli without shear: position and slope are cubic
  Hermite interpolated, the axial strain is ε = |r'| − 1 and the bending strain the
  material curvature κ = (r' × r'')/|r'|², so large displacements and rotations are
  exact; Exudyn integrates the virtual work with its default Gauss orders (9 axial,
  5 bending) and uses the consistent (constant) mass matrix;
- hub: a planar rigid body (``NodeRigidBody2D`` + ``ObjectRigidBody2D``) pinned to the
  ground at the origin (``RevoluteJoint2D``); its rotation coordinate is prescribed by a
  ``CoordinateConstraint`` whose offset is θ(t) = ∫ω dt of Kane's profile, an Exudyn
  *symbolic* user function (an expression tree evaluated in C++, no Python call per
  Newton iteration);
- clamp: a ``GenericJoint`` between a ``MarkerNodeRigid`` on the root node and a rigid
  marker on the hub at (R, 0), constraining x, y and the rotation about z: the root
  position and the direction of the root tangent follow the hub, the root stretch is free;
- output: a node sensor on the last node, position every ``output_interval``; the tip in
  the hub frame is R(−θ)·p − (R + L, 0), with θ from the same profile.

Time integration: Exudyn's implicit generalised-α method (index-3 constraints) with
spectral radius ρ∞ = 0.9 (Exudyn's default), a constant step ``step`` (step cuts off: a
Newton failure stops the run), full Newton with the analytic Jacobian and a sparse LU
(``EigenSparse``). Settings that differ from Exudyn's defaults, and why (measured on Wu &
Haug's beam, Ω_s = 4 rad/s, 8 elements, 5 ms; ``--settings``, table in ``README.md``
beside this file):

- Newton's absolute tolerance 1e-6 instead of 1e-10: with EA of 1e6–1e7 N the residual
  stalls at about 1e-8 from round-off. With Exudyn's defaults Newton "fails" again and
  again, the step controller cuts the step (150 000 steps instead of 6000) and the run
  costs 34× the CPU time; with a constant step it stops at the first step, with 1e-8
  within the first second. 1e-6 and 1e-5 give errors equal to 2e-8 m;
- full Newton (``useModifiedNewton = False``): 1.9 iterations per step against 8 for the
  modified Newton; sparse LU: the dense one costs 1.3× the CPU time;
- no undamped alternative: ρ∞ = 1, Exudyn's index-2 trapezoidal rule
  (``TrapezoidalIndex2``) and index-2 Newmark stopped with Newton failures before 30 s
  (the stiff axial modes need the numerical damping).

Exudyn is an optional dependency (extra ``bench``): ``pip install "fmubeam[bench]"``.

    python -m benchmarks peer_codes.exudyn_ancf              # convergence study, all four cases
    python -m benchmarks peer_codes.exudyn_ancf --quick      # a few runs per case
    python -m benchmarks peer_codes.exudyn_ancf --settings   # each setting against the defaults
    python -m benchmarks peer_codes.exudyn_ancf --help
"""

from __future__ import annotations

import argparse
import csv
import itertools
import math
import os
import platform
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.outputs import RESULTS_DIR

# Everything taken from fmubeam, in one place.
from fmubeam.model.beam import BeamProperties, preset
from fmubeam.model.hub import kane_spinup
from fmubeam.studies.reference import load_converged

# The cases of the study: name -> (beam preset, Ω_s).
CASES: dict[str, tuple[str, float]] = {
    "wu_haug_4": ("wu_haug1988", 4.0),
    "wu_haug_10": ("wu_haug1988", 10.0),
    "kane_4": ("kane1987", 4.0),
    "kane_10": ("kane1987", 10.0),
}
ELEMENTS = (4, 8, 16, 32)
STEPS = (0.01, 0.005, 0.0025, 0.00125, 0.000625, 0.0003125)
TARGETS = (1e-4, 1e-5, 2e-6)
# Beyond the grid: at 10 rad/s 2e-6 m needs a step below the grid's smallest.
EXTRA_POINTS: dict[str, tuple[tuple[int, float], ...]] = {
    "wu_haug_10": ((32, 0.00015625),),
    "kane_10": ((32, 0.00015625),),
}
LINEAR_SOLVERS = ("sparse", "dense")
OFFSET_FUNCTIONS = ("symbolic", "python")

# Exudyn's rigid hub body: its mass and inertia do not enter the beam's motion (the
# rotation is prescribed, the centre pinned); any positive value keeps the equations regular.
HUB_MASS = 1.0
HUB_INERTIA = 1.0


@dataclass(frozen=True)
class PeerResult:
    """One Exudyn run: the tip in the hub frame on the output grid, and what it cost.

    ``cpu_seconds``: ``time.process_time`` around ``SolveDynamic`` alone;
    ``cpu_seconds_total``: around building the system, assembling and solving.
    ``settings``: every setting that defines the run; ``statistics``: steps taken and
    Newton iterations, as Exudyn counts them.
    """

    t: np.ndarray
    tip_u: np.ndarray
    tip_v: np.ndarray
    cpu_seconds: float
    cpu_seconds_total: float
    wall_seconds: float
    settings: dict[str, Any]
    statistics: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class ReferenceTip:
    """The reference tip displacement (hub frame) of one case on the 0.01 s grid."""

    t: np.ndarray
    tip_u: np.ndarray
    tip_v: np.ndarray
    source: str


class OffGridError(RuntimeError):
    """The run finished but its samples are not on the output grid (Exudyn cut the step);
    ``cpu_seconds`` and ``statistics`` say what the run cost."""

    def __init__(self, message: str, cpu_seconds: float, statistics: dict[str, int]) -> None:
        super().__init__(message)
        self.cpu_seconds = cpu_seconds
        self.statistics = statistics


def _beam_properties(beam: str | BeamProperties) -> BeamProperties:
    if isinstance(beam, BeamProperties):
        if not beam.uniform:
            raise ValueError("the Exudyn peer models uniform beams only; got a tapered beam")
        return beam
    return preset(beam)


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return float(value)


def _check_grid(step: float, output_interval: float, t_end: float) -> None:
    """The output times must be step times: output_interval a whole multiple of step."""
    ratio = output_interval / step
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise ValueError(
            f"output_interval ({output_interval:g} s) must be a whole multiple of step "
            f"({step:g} s), e.g. step = {output_interval:g} / 2**k"
        )
    intervals = t_end / output_interval
    if abs(intervals - round(intervals)) > 1e-9 * intervals:
        raise ValueError(
            f"t_end ({t_end:g} s) must be a whole multiple of output_interval "
            f"({output_interval:g} s)"
        )


def _import_exudyn() -> Any:
    try:
        import exudyn
    except ImportError as error:
        raise ImportError(
            'the Exudyn peer needs Exudyn: pip install "fmubeam[bench]" (or pip install exudyn)'
        ) from error
    return exudyn


def _spin_angle(cos: Any, if_then_else: Any, Omega_s: float, T_s: float) -> Any:
    """θ(t) of Kane's profile as an Exudyn offset function, written with the given ``cos``
    and ``if_then_else``: Exudyn's symbolic ones (an expression tree evaluated in C++) or
    Python's (a Python call from the solver at every evaluation)."""
    rate = Omega_s / T_s
    period = (T_s / (2 * math.pi)) ** 2

    def offset(mbs: Any, t: Any, item_number: Any, offset_value: Any) -> Any:
        during = rate * (0.5 * t * t + period * (cos((2 * math.pi / T_s) * t) - 1.0))
        after = Omega_s * (t - 0.5 * T_s)
        return if_then_else(t < T_s, during, after)

    return offset


def _python_if(condition: bool, then: float, otherwise: float) -> float:
    return then if condition else otherwise


def run_exudyn(
    beam: str | BeamProperties,
    Omega_s: float,
    elements: int,
    step: float,
    *,
    T_s: float = 15.0,
    R: float = 0.0,
    t_end: float = 30.0,
    output_interval: float = 0.01,
    spectral_radius: float = 0.9,
    newton_absolute_tolerance: float = 1e-6,
    newton_relative_tolerance: float = 1e-8,
    modified_newton: bool = False,
    linear_solver: str = "sparse",
    offset_function: str = "symbolic",
    adaptive_step: bool = False,
) -> PeerResult:
    """Spin up ``beam`` (preset name or uniform properties) on Kane's profile with Exudyn.

    ``elements`` ANCF cable elements, generalised-α with constant step ``step`` (s) and
    spectral radius ``spectral_radius``; the tip (hub frame, relative to the undeformed
    tip) every ``output_interval`` s from 0 to ``t_end``. The hub rotates about the origin
    with θ(t) = ∫ω, ω(t) = (Ω_s/T_s)[t − (T_s/2π) sin(2πt/T_s)] for t < T_s, Ω_s after;
    the beam is clamped at (R, 0) on it. ``linear_solver``: ``"sparse"`` (EigenSparse) or
    ``"dense"`` (Exudyn's dense LU). ``offset_function``: θ(t) as an Exudyn
    ``"symbolic"`` user function or a ``"python"`` one. ``adaptive_step``: let Exudyn cut
    the step when Newton fails (its default); off, a Newton failure stops the run. Raises
    ``RuntimeError`` if Exudyn's solver stops, :class:`OffGridError` if it cut the step so
    that the samples left the output grid.
    """
    properties = _beam_properties(beam)
    Omega_s = float(Omega_s)
    if not math.isfinite(Omega_s) or Omega_s < 0:
        raise ValueError(f"Omega_s must be a finite number >= 0, got {Omega_s!r}")
    if isinstance(elements, bool) or not isinstance(elements, int) or elements < 1:
        raise ValueError(f"elements must be an integer >= 1, got {elements!r}")
    step = _positive("step", step)
    T_s = _positive("T_s", T_s)
    t_end = _positive("t_end", t_end)
    output_interval = _positive("output_interval", output_interval)
    if not math.isfinite(R) or R < 0:
        raise ValueError(f"R must be a finite number >= 0, got {R!r}")
    if not 0.0 <= spectral_radius < 1.0:
        raise ValueError(
            f"spectral_radius must be in [0, 1) (1 is unstable here), got {spectral_radius!r}"
        )
    if linear_solver not in LINEAR_SOLVERS:
        raise ValueError(f"linear_solver must be one of {LINEAR_SOLVERS}, got {linear_solver!r}")
    if offset_function not in OFFSET_FUNCTIONS:
        raise ValueError(
            f"offset_function must be one of {OFFSET_FUNCTIONS}, got {offset_function!r}"
        )
    _check_grid(step, output_interval, t_end)
    exu = _import_exudyn()
    from exudyn import itemInterface as item
    from exudyn.utilities import CreateSymbolicUserFunction

    settings = {
        "beam": properties.name,
        "L": properties.L,
        "rhoA": properties.rhoA,
        "EI": properties.EI,
        "EA": properties.EA,
        "R": R,
        "Omega_s": Omega_s,
        "T_s": T_s,
        "elements": elements,
        "step": step,
        "t_end": t_end,
        "output_interval": output_interval,
        "integrator": "generalized-alpha (index 3)",
        "spectral_radius": spectral_radius,
        "newton": "modified" if modified_newton else "full",
        "newton_absolute_tolerance": newton_absolute_tolerance,
        "newton_relative_tolerance": newton_relative_tolerance,
        "linear_solver": linear_solver,
        "offset_function": offset_function,
        "adaptive_step": adaptive_step,
        "exudyn": exu.__version__,
    }

    cpu_start = time.process_time()
    wall_start = time.perf_counter()
    container = exu.SystemContainer()
    mbs = container.AddSystem()
    ground = mbs.AddObject(item.ObjectGround())
    length = properties.L / elements
    nodes = [
        mbs.AddNode(item.NodePoint2DSlope1(referenceCoordinates=[R + i * length, 0.0, 1.0, 0.0]))
        for i in range(elements + 1)
    ]
    for first, second in itertools.pairwise(nodes):
        mbs.AddObject(
            item.ObjectANCFCable2D(
                length=length,
                massPerLength=properties.rhoA,
                bendingStiffness=properties.EI,
                axialStiffness=properties.EA,
                nodeNumbers=[first, second],
            )
        )
    hub_node = mbs.AddNode(item.NodeRigidBody2D(referenceCoordinates=[0.0, 0.0, 0.0]))
    hub = mbs.AddObject(
        item.ObjectRigidBody2D(nodeNumber=hub_node, mass=HUB_MASS, inertia=HUB_INERTIA)
    )
    hub_centre = mbs.AddMarker(item.MarkerBodyRigid(bodyNumber=hub, localPosition=[0, 0, 0]))
    hub_clamp = mbs.AddMarker(item.MarkerBodyRigid(bodyNumber=hub, localPosition=[R, 0, 0]))
    root = mbs.AddMarker(item.MarkerNodeRigid(nodeNumber=nodes[0]))
    mbs.AddObject(
        item.ObjectJointGeneric(markerNumbers=[root, hub_clamp], constrainedAxes=[1, 1, 0, 0, 0, 1])
    )
    origin = mbs.AddMarker(item.MarkerBodyRigid(bodyNumber=ground, localPosition=[0, 0, 0]))
    mbs.AddObject(item.ObjectJointRevolute2D(markerNumbers=[hub_centre, origin]))
    ground_node = mbs.AddNode(item.NodePointGround())
    fixed = mbs.AddMarker(item.MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))
    spin = mbs.AddMarker(item.MarkerNodeCoordinate(nodeNumber=hub_node, coordinate=2))
    if offset_function == "symbolic":
        angle = CreateSymbolicUserFunction(
            mbs,
            _spin_angle(exu.symbolic.cos, exu.symbolic.IfThenElse, Omega_s, T_s),
            "offsetUserFunction",
            itemTypeName="ObjectConnectorCoordinate",
        )
    else:
        angle = _spin_angle(math.cos, _python_if, Omega_s, T_s)
    mbs.AddObject(item.CoordinateConstraint(markerNumbers=[fixed, spin], offsetUserFunction=angle))
    tip = mbs.AddSensor(
        item.SensorNode(
            nodeNumber=nodes[-1],
            outputVariableType=exu.OutputVariableType.Position,
            storeInternal=True,
            writeToFile=False,
        )
    )
    mbs.Assemble()

    simulation = exu.SimulationSettings()
    simulation.timeIntegration.endTime = t_end
    simulation.timeIntegration.numberOfSteps = round(t_end / step)
    simulation.timeIntegration.verboseMode = 0
    simulation.timeIntegration.adaptiveStep = adaptive_step
    simulation.timeIntegration.generalizedAlpha.spectralRadius = spectral_radius
    simulation.timeIntegration.newton.useModifiedNewton = modified_newton
    simulation.timeIntegration.newton.absoluteTolerance = newton_absolute_tolerance
    simulation.timeIntegration.newton.relativeTolerance = newton_relative_tolerance
    simulation.linearSolver.solverType = (
        exu.LinearSolverType.EigenSparse
        if linear_solver == "sparse"
        else exu.LinearSolverType.EXUdense
    )
    simulation.solution.file.write = False
    simulation.solution.sensors.writePeriod = output_interval
    simulation.show.computationTime = False

    solve_start = time.process_time()
    try:
        mbs.SolveDynamic(simulation, solverType=exu.DynamicSolverType.GeneralizedAlpha)
    except exu.SolverError as error:
        stopped = mbs.sys["dynamicSolver"].it.currentTime
        raise RuntimeError(
            f"Exudyn's solver stopped at t = {stopped:.4g} s ({error}); settings: {settings}"
        ) from error
    cpu_end = time.process_time()
    wall = time.perf_counter() - wall_start

    solver = mbs.sys["dynamicSolver"]
    statistics = {
        "steps": int(solver.it.currentStepIndex) - 1,
        "newton_iterations": int(solver.it.newtonStepsCount),
    }
    data = np.asarray(mbs.GetSensorStoredData(tip))
    t = data[:, 0]
    expected = np.arange(round(t_end / output_interval) + 1) * output_interval
    if len(t) != len(expected) or not np.allclose(t, expected, atol=1e-9):
        raise OffGridError(
            f"Newton failed and Exudyn cut the step: {statistics['steps']} steps instead of "
            f"{round(t_end / step)}, the sensor samples are off the {output_interval:g} s grid",
            cpu_end - solve_start,
            statistics,
        )
    theta = np.asarray(kane_spinup(expected, Omega_s, T_s)[0], dtype=float)
    cos, sin = np.cos(theta), np.sin(theta)
    x, y = data[:, 1], data[:, 2]
    return PeerResult(
        t=expected,
        tip_u=cos * x + sin * y - (R + properties.L),
        tip_v=-sin * x + cos * y,
        cpu_seconds=cpu_end - solve_start,
        cpu_seconds_total=cpu_end - cpu_start,
        wall_seconds=wall,
        settings=settings,
        statistics=statistics,
    )


# -- the reference ---------------------------------------------------------------------


def reference_tip(case: str) -> ReferenceTip:
    """The reference tip of ``case`` (a key of :data:`CASES`) on the 0.01 s grid, 0-30 s:
    the converged trajectory shipped with fmubeam (estimated error <= 1e-8 m)."""
    if case not in CASES:
        raise ValueError(f"unknown case {case!r}; cases are: {', '.join(CASES)}")
    converged = load_converged(case)
    return ReferenceTip(converged.t, converged.tip_u, converged.tip_v, "converged (shipped)")


def tip_errors(result: PeerResult, reference: ReferenceTip) -> dict[str, float]:
    """Errors against the reference on the common grid.

    ``tip_v``, ``tip_u``: the largest |peer − reference| over the run; ``peak_v``: the
    difference of the largest |tip.v| of the two.
    """
    n = len(result.t)
    if len(reference.t) < n or not np.allclose(reference.t[:n], result.t, atol=1e-9):
        raise ValueError("the run's output grid is not the reference's 0.01 s grid")
    return {
        "tip_v": float(np.max(np.abs(result.tip_v - reference.tip_v[:n]))),
        "tip_u": float(np.max(np.abs(result.tip_u - reference.tip_u[:n]))),
        "peak_v": float(abs(np.max(np.abs(result.tip_v)) - np.max(np.abs(reference.tip_v[:n])))),
    }


# -- the convergence study -------------------------------------------------------------


def machine() -> dict[str, str]:
    """CPU model, core count, Python and Exudyn versions, and the load right now."""
    model = platform.processor() or "unknown"
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in lscpu.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return {
        "cpu": model,
        "cores": str(os.cpu_count()),
        "python": platform.python_version(),
        "exudyn": _import_exudyn().__version__,
        "load": " ".join(f"{value:.2f}" for value in os.getloadavg()),
    }


def measure(case: str, elements: int, step: float, repeats: int, **options: Any) -> PeerResult:
    """Run one point; repeat runs under 3 s of CPU and keep the one of least solve CPU time.

    ``options`` go to :func:`run_exudyn`.
    """
    beam, Omega_s = CASES[case]
    best = run_exudyn(beam, Omega_s, elements, step, **options)
    for _ in range(repeats - 1):
        if best.cpu_seconds > 3.0:
            break
        again = run_exudyn(beam, Omega_s, elements, step, **options)
        if again.cpu_seconds < best.cpu_seconds:
            best = again
    return best


# Variants of the settings, each against run_exudyn's defaults, for --settings.
EXUDYN_DEFAULTS = {
    "newton_absolute_tolerance": 1e-10,
    "modified_newton": True,
    "linear_solver": "dense",
    "adaptive_step": True,
}
SETTING_VARIANTS: dict[str, dict[str, Any]] = {
    "this module's defaults": {},
    "Exudyn's defaults (Newton abs. tol. 1e-10, modified Newton, dense LU, step cuts)": (
        EXUDYN_DEFAULTS
    ),
    "Newton abs. tol. 1e-10 (Exudyn's), step cuts allowed": {
        "newton_absolute_tolerance": 1e-10,
        "adaptive_step": True,
    },
    "Newton abs. tol. 1e-10 (Exudyn's), constant step": {"newton_absolute_tolerance": 1e-10},
    "Newton abs. tol. 1e-8": {"newton_absolute_tolerance": 1e-8},
    "Newton abs. tol. 1e-5": {"newton_absolute_tolerance": 1e-5},
    "modified Newton": {"modified_newton": True},
    "dense LU": {"linear_solver": "dense"},
    "Python offset function": {"offset_function": "python"},
    "spectral radius 0.5": {"spectral_radius": 0.5},
    "spectral radius 0.8": {"spectral_radius": 0.8},
    "spectral radius 0.95": {"spectral_radius": 0.95},
}
SETTINGS_COLUMNS = (
    "variant", "case", "elements", "step", "status", "error_tip_v", "error_tip_u",
    "cpu_solve_s", "cpu_median_s", "runs", "steps", "newton_iterations", "load",
)  # fmt: skip


def settings_study(case: str, elements: int, step: float, repeats: int) -> list[dict[str, Any]]:
    """Each of :data:`SETTING_VARIANTS` on one point: error and CPU time.

    The variants run in turn, ``repeats`` rounds (runs over 3 s of CPU and failed ones
    once), so that a change of the machine's load hits all of them alike; each row keeps
    its least solve CPU time and the median of its runs.
    """
    reference = reference_tip(case)
    beam, Omega_s = CASES[case]
    rows: dict[str, dict[str, Any]] = {}
    times_of: dict[str, list[float]] = {}
    for round_index in range(repeats):
        for variant, options in SETTING_VARIANTS.items():
            previous = rows.get(variant)
            if previous is not None and (
                previous["status"] != "ok" or previous["cpu_solve_s"] > 3.0
            ):
                continue
            row: dict[str, Any] = {
                "variant": variant, "case": case, "elements": elements, "step": step,
            }  # fmt: skip
            try:
                result = run_exudyn(beam, Omega_s, elements, step, **options)
            except OffGridError as error:
                row.update(status=f"failed: {error}", cpu_solve_s=error.cpu_seconds)
                row.update(error.statistics)
            except RuntimeError as error:
                row.update(status=f"failed: {error}".split("; settings")[0])
            else:
                errors = tip_errors(result, reference)
                row.update(
                    status="ok",
                    error_tip_v=errors["tip_v"],
                    error_tip_u=errors["tip_u"],
                    cpu_solve_s=result.cpu_seconds,
                    load=f"{os.getloadavg()[0]:.2f}",
                    **result.statistics,
                )
            times = [*times_of.get(variant, []), row.get("cpu_solve_s", math.nan)]
            times_of[variant] = times
            if previous is None or row["cpu_solve_s"] < previous["cpu_solve_s"]:
                rows[variant] = row
            rows[variant]["cpu_median_s"] = float(np.median(times))
            rows[variant]["runs"] = len(times)
            print(round_index, row, flush=True)
    return list(rows.values())


COLUMNS = (
    "case", "beam", "Omega_s", "elements", "step", "status", "error_tip_v", "error_tip_u",
    "error_peak_v", "cpu_solve_s", "cpu_total_s", "wall_s", "steps", "newton_iterations",
    "load", "reference",
)  # fmt: skip


def study(
    cases: list[str],
    elements: list[int],
    steps: list[float],
    repeats: int,
    extra: dict[str, tuple[tuple[int, float], ...]] | None = None,
) -> list[dict[str, Any]]:
    """Every case × elements × step, then the case's ``extra`` (elements, step) points:
    errors against the reference and CPU times."""
    rows = []
    for case in cases:
        reference = reference_tip(case)
        beam, Omega_s = CASES[case]
        points = [(count, step) for count in elements for step in steps]
        points += [point for point in (extra or {}).get(case, ()) if point not in points]
        for count, step in points:
            row: dict[str, Any] = {
                "case": case, "beam": beam, "Omega_s": Omega_s, "elements": count,
                "step": step, "reference": reference.source,
            }  # fmt: skip
            try:
                result = measure(case, count, step, repeats)
            except RuntimeError as error:
                row.update(status=f"failed: {error}".split("; settings")[0])
                rows.append(row)
                continue
            errors = tip_errors(result, reference)
            row.update(
                status="ok",
                error_tip_v=errors["tip_v"],
                error_tip_u=errors["tip_u"],
                error_peak_v=errors["peak_v"],
                cpu_solve_s=result.cpu_seconds,
                cpu_total_s=result.cpu_seconds_total,
                wall_s=result.wall_seconds,
                load=f"{os.getloadavg()[0]:.2f}",
                **result.statistics,
            )
            rows.append(row)
            print(
                f"{case:10s} {count:3d} el  step {step:<9g} tip.v {errors['tip_v']:.2e}  "
                f"tip.u {errors['tip_u']:.2e}  peak {errors['peak_v']:.2e}  "
                f"CPU {result.cpu_seconds:.3f} s (total {result.cpu_seconds_total:.3f} s)  "
                f"steps {result.statistics['steps']}  load {row['load']}",
                flush=True,
            )
    return rows


def cheapest(rows: list[dict[str, Any]], case: str, target: float) -> dict[str, Any] | None:
    """The run of ``case`` with the least solve CPU time whose tip.v error is ≤ ``target``
    and stays so at every smaller step with the same elements (so that a lucky
    cancellation of space and time errors at one step does not count)."""

    def within(row: dict[str, Any]) -> bool:
        return row["status"] == "ok" and row["error_tip_v"] <= target

    own = [row for row in rows if row["case"] == case]
    fitting = [
        row
        for row in own
        if within(row)
        and all(
            within(other)
            for other in own
            if other["elements"] == row["elements"] and other["step"] < row["step"]
        )
    ]
    return min(fitting, key=lambda row: row["cpu_solve_s"], default=None)


def write_csv(rows: list[dict[str, Any]], path: Path, columns: tuple[str, ...]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def matrix(rows: list[dict[str, Any]], case: str) -> list[str]:
    """One case as a markdown table: elements down, steps across, "tip.v error (CPU s)"."""
    own = [row for row in rows if row["case"] == case]
    steps = sorted({row["step"] for row in own}, reverse=True)
    counts = sorted({row["elements"] for row in own})
    lines = [
        "| elements | " + " | ".join(f"{1000 * step:g} ms" for step in steps) + " |",
        "|---" * (len(steps) + 1) + "|",
    ]
    for count in counts:
        cells = []
        for step in steps:
            row = next((r for r in own if r["elements"] == count and r["step"] == step), None)
            if row is None:
                cells.append("")
            elif row["status"] != "ok":
                cells.append("fails")
            else:
                cells.append(f"{row['error_tip_v']:.1e} ({row['cpu_solve_s']:.2f})")
        lines.append(f"| {count} | " + " | ".join(cells) + " |")
    return lines


def markdown(rows: list[dict[str, Any]], cases: list[str]) -> str:
    """Per case: the error/CPU matrix, every run, then the cheapest run per target."""
    lines = []
    for case in cases:
        lines += [
            f"### {case}",
            "",
            "Max |tip.v error| in m (solve CPU in s):",
            "",
            *matrix(rows, case),
            "",
            "| elements | step (s) | max abs tip.v error (m) | max abs tip.u error (m) "
            "| peak error (m) | CPU solve (s) | CPU build+solve (s) | steps |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for row in rows:
            if row["case"] != case:
                continue
            if row["status"] != "ok":
                reason = row["status"].split("; settings")[0]
                lines.append(f"| {row['elements']} | {row['step']:g} | {reason} |||||")
                continue
            lines.append(
                f"| {row['elements']} | {row['step']:g} | {row['error_tip_v']:.2e} "
                f"| {row['error_tip_u']:.2e} | {row['error_peak_v']:.2e} "
                f"| {row['cpu_solve_s']:.3f} | {row['cpu_total_s']:.3f} | {row['steps']} |"
            )
        lines += ["", "| target (m) | cheapest run | tip.v error (m) | CPU solve (s) |",
                  "|---|---|---|---|"]  # fmt: skip
        for target in TARGETS:
            best = cheapest(rows, case, target)
            if best is None:
                lines.append(f"| {target:g} | not reached in the grid | | |")
            else:
                lines.append(
                    f"| {target:g} | {best['elements']} elements, step {best['step']:g} s "
                    f"| {best['error_tip_v']:.2e} | {best['cpu_solve_s']:.3f} |"
                )
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="Exudyn ANCF cable elements on the spin-up cases: convergence in "
        "elements and step size against fmubeam's reference, with CPU times. Writes "
        "results/exudyn_convergence.csv, results/exudyn_cheapest.csv and "
        "results/exudyn_convergence.md."
    )
    parser.add_argument(
        "--cases",
        nargs="+",
        choices=list(CASES),
        default=list(CASES),
        help="cases to run (default: all)",
    )
    parser.add_argument(
        "--elements",
        nargs="+",
        type=int,
        default=list(ELEMENTS),
        help=f"element counts (default: {' '.join(map(str, ELEMENTS))})",
    )
    parser.add_argument(
        "--steps",
        nargs="+",
        type=float,
        default=list(STEPS),
        help=f"time steps in s (default: {' '.join(map(str, STEPS))})",
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=2,
        help="repeats of runs under 3 s CPU, least CPU kept (default 2)",
    )
    parser.add_argument(
        "--quick", action="store_true", help="8 and 16 elements, steps 5 and 2.5 ms, one repeat"
    )
    parser.add_argument(
        "--settings",
        action="store_true",
        help="instead of the study: each setting variant on wu_haug_4, 8 elements, 5 ms",
    )
    parser.add_argument(
        "--results", type=Path, default=RESULTS_DIR, help=f"output folder (default {RESULTS_DIR})"
    )
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    elements, steps, repeats = args.elements, args.steps, args.repeats
    if args.quick:
        elements, steps, repeats = [8, 16], [0.005, 0.0025], 1
    suffix = "_quick" if args.quick else ""

    before = machine()
    print(f"machine: {before}", flush=True)
    if args.settings:
        rows = settings_study("wu_haug_4", 8, 0.005, repeats)
        write_csv(rows, args.results / "exudyn_settings.csv", SETTINGS_COLUMNS)
        print(f"load at the end: {machine()['load']}")
        return
    default_grid = elements == list(ELEMENTS) and steps == list(STEPS)
    rows = study(args.cases, elements, steps, repeats, EXTRA_POINTS if default_grid else None)
    write_study(rows, args.cases, before, machine(), args.results, suffix)


def write_study(
    rows: list[dict[str, Any]],
    cases: list[str],
    before: dict[str, str],
    after: dict[str, str],
    folder: Path,
    suffix: str = "",
) -> None:
    """Write the study's rows, the cheapest run per target and the markdown tables."""
    write_csv(rows, folder / f"exudyn_convergence{suffix}.csv", COLUMNS)
    best_rows = []
    for case in cases:
        for target in TARGETS:
            best = cheapest(rows, case, target)
            found = best or {"case": case, "status": "not reached"}
            best_rows.append({"target": target, **found})
    write_csv(best_rows, folder / f"exudyn_cheapest{suffix}.csv", ("target", *COLUMNS))
    text = (
        f"Machine: {before['cpu']}, {before['cores']} cores, Python {before['python']}, "
        f"Exudyn {before['exudyn']}; load average (1, 5, 15 min) {before['load']} at the "
        f"start, {after['load']} at the end.\n\n" + markdown(rows, cases)
    )
    (folder / f"exudyn_convergence{suffix}.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
