"""The solver a unit starts with, chosen from its model: how stiff the equations are.

At build time the equations are linearised, d xdot / dx, at the start state at t = 0 and
at the same state at half the model's stop time (for Kane's spin-up profile, whose stop
time is 2 T_s, that is the spun-up hub at full rate). The largest eigenvalue magnitude
|λ| of the two says how stiff the unit is: an explicit method needs h |λ| within its
stability region, whatever accuracy is asked. With the communication step h (the model's
output interval):

- RK4 with ``ceil(h |λ| / RK4_STABLE)`` substeps (and that step as ``solver.step``, the
  largest, so a longer communication step takes more steps) when that is at most
  :data:`RK4_MOST_SUBSTEPS` (RK4 is stable up to h |λ| = 2.83 on the imaginary axis,
  where the undamped vibration modes of a beam lie; :data:`RK4_STABLE` keeps a margin);
- Radau IIA (order 5, implicit) at the unit's default tolerances otherwise: its cost
  barely depends on |λ|.

:data:`RK4_MOST_SUBSTEPS` comes from the measurements of ``benchmarks/solver_defaults.py``
(the C loop of every formulation of the shipped spin-up scenes with each solver; see
benchmarks/README.md): on those units RK4 at its stability limit is cheaper than Radau5
up to that many substeps, and more expensive beyond. The unit's default accuracy, which
both choices were measured to meet on those units, is an integration error of the tip
deflection of at most the default relative tolerance (1e-6) of its largest magnitude over
the run, against a run of the same unit with a negligible integration error (Radau5 at
rtol = atol = 1e-10 in the benchmark; RK4 at a quarter of its stability-limit step in
``tests/test_solver_defaults.py``).

The choice fills only the settings the caller leaves open: settings given to
``build_fmu`` (or a scene's ``[solver]`` table) take precedence, and every setting stays
a parameter of the unit, changeable at run time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from fmubeam.fmu.solver import SolverMethod, SolverSettings
from fmubeam.model.contract import Model
from fmubeam.model.formulations.base import REGISTRY

RK4_STABLE = 2.5  # h |λ| per RK4 step: below the stability limit 2.83 (imaginary axis)
RK4_MOST_SUBSTEPS = 2  # beyond this many substeps Radau5 was measured to be cheaper


@dataclass(frozen=True)
class SolverChoice:
    """The solver settings chosen for a model and why."""

    settings: SolverSettings
    largest_eigenvalue: float  # largest |λ| of d xdot / dx at the two states [1/s]
    interval: float  # the communication step the choice is for [s]

    @property
    def reason(self) -> str:
        """One line: the choice and the figures it rests on."""
        method = self.settings.method
        load = self.interval * self.largest_eigenvalue
        if method == SolverMethod.RK4:
            what = f"RK4, {self.settings.substeps} substep(s) per {self.interval:g} s"
        else:
            what = f"Radau5 at rtol {self.settings.rtol or 1e-6:g}"
        return (
            f"{what}: largest |eigenvalue| {self.largest_eigenvalue:.3g} 1/s, "
            f"h |eigenvalue| = {load:.3g} at h = {self.interval:g} s"
        )


# The relative tolerance of a unit whose Model Exchange interface has no stiff states and
# whose model error can be far below a truncated formulation's: the exact kinematics
# (axial strain "exact") converge to the reference as functions are added (docs/accuracy.md:
# 3.3e-6 m with 4 bending functions on Kane's spin-up to 4 rad/s, 1e-8 m with 10), while
# every other formulation stops at its own error, 2e-4 m or more on every benchmark case
# (about 1e-3 of the peak deflection). An importer's BDF solver at a relative tolerance of
# 1e-6 (FMPy's CVode, with absolute tolerances of the tolerance times the state nominals)
# is about 1e-4 m off on that spin-up: as much as the truncated formulations' own error,
# thirty times the exact one's; at 1e-8 it is 5e-7 m off. The tolerance is the unit's
# DefaultExperiment tolerance, which importers such as FMPy take when none is given.
EXACT_MODEL_EXCHANGE_RTOL = 1e-8


def model_exchange_rtol(model: Model) -> float | None:
    """The unit's default relative tolerance chosen for its Model Exchange interface, or
    None to keep the solver's default: :data:`EXACT_MODEL_EXCHANGE_RTOL` for a beam with
    exact kinematics whose axial field is not a set of stiff states (module text above)."""
    summary = model.summary
    if summary is None or summary.axial_field == "dynamic":
        return None
    formulation = REGISTRY.get(summary.formulation)
    if formulation is None or formulation.axial_strain != "exact":
        return None
    return EXACT_MODEL_EXCHANGE_RTOL


def model_exchange_note(model: Model, largest: float, derivatives: bool) -> str:
    """What the unit's description says about its Model Exchange interface: how stiff the
    state equations are an importer's solver integrates, and what makes them less so."""
    text = (
        f"Model Exchange: largest |eigenvalue| {largest:.3g} 1/s, so an explicit solver "
        f"needs steps below {RK4_STABLE / largest if largest > 0 else math.inf:.2g} s"
    )
    summary = model.summary
    if summary is not None and summary.axial_field == "dynamic":
        text += (
            " (the axial field's states, stiff; built with axial_field = quasi_static the "
            "unit has no axial states and suits an importer's default solver)"
        )
    elif summary is not None and summary.axial_field == "quasi_static":
        text += (
            " (no stiff states: the axial field is quasi-static, solved in every evaluation "
            "of the derivatives, which evaluates the mechanics twice and differentiates one "
            "of them)"
        )
    if derivatives:
        text += "; directional derivatives give an implicit solver its Jacobian"
    return text + "."


def linearisation_points(model: Model) -> list[float]:
    """The times of the two linearisations: t = 0 and half the stop time."""
    return [0.0, 0.5 * float(model.stop_time)]


def largest_eigenvalue(model: Model) -> float:
    """The largest |λ| of d xdot / dx at the start state, at t = 0 and at half the stop time
    (inputs and parameters at their start values)."""
    if not model.states:
        return 0.0
    jacobian = ca.Function(
        "jacobian", [model.t, model.x, model.u, model.p], [ca.jacobian(model.xdot, model.x)]
    )
    x = [v.start for v in model.states]
    u = [v.start for v in model.inputs]
    p = [v.start for v in model.parameters]
    largest = 0.0
    for t in linearisation_points(model):
        matrix = np.asarray(jacobian(t, x, u, p), dtype=float)
        if not np.all(np.isfinite(matrix)):
            raise ValueError(
                f"model {model.name!r}: the Jacobian of the equations is not finite at "
                f"t = {t:g} s and the start state; cannot estimate its stiffness"
            )
        largest = max(largest, float(np.max(np.abs(np.linalg.eigvals(matrix)))))
    return largest


def choose_solver(model: Model, interval: float | None = None) -> SolverChoice:
    """The cheapest solver the measurements say meets the default accuracy (module text)."""
    step = float(interval if interval is not None else model.output_interval)
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"the communication step must be a number > 0, got {interval!r}")
    largest = largest_eigenvalue(model)
    substeps = max(1, math.ceil(step * largest / RK4_STABLE))
    if substeps <= RK4_MOST_SUBSTEPS:
        # the step too, so that a longer communication step (FMPy's default is the stop
        # time / 500) takes more RK4 steps rather than leaving the stability region
        settings = SolverSettings(method=SolverMethod.RK4, substeps=substeps, step=step / substeps)
    else:
        settings = SolverSettings(method=SolverMethod.RADAU5)
    return SolverChoice(settings=settings, largest_eigenvalue=largest, interval=step)
