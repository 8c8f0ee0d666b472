"""The cheapest formulation, solver and number of modes for an error budget, from measurements.

    from fmubeam.studies.recommend import recommend, within_budget

    choice = recommend(1e-3)                  # Kane's spin-up, Ω_s = 4 and 10 rad/s
    choice["formulation"], choice["modes"], choice["solver"]
    model = build_model(choice["formulation"], modes=Modes(**choice["modes"]), ...)
    build_fmu(model, solver=choice["solver"])
    scene, choice = within_budget(load_scene("wu_haug_spinup"), 1e-2)   # the scene's own case

The table (package data ``recommendations.json``, next to this module) is written by
``benchmarks/work_precision.py`` from the measured work-precision grid over 30 s: for each
tabulated budget (1e-2 down to 1e-6 m), the unit with the smallest C integration time
whose largest tip-deflection error against the converged reference stays within
:data:`BUDGET_MARGIN` (one half) of the budget, so that the same unit built for a scene
(other outputs, compiler, machine) keeps it with margin. A budget between two tabulated
ones gets the entry of the next smaller (stricter) one, so the promise is kept.

A measurement only holds for the beam and motion it was made on. :func:`within_budget`
therefore first finds the converged reference case (:mod:`fmubeam.studies.reference`) that
has the scene's beam and hub motion; with none it refuses. For Kane's beam at 4 and
10 rad/s it uses the shipped table (if the pick is one of the scene's formulations and the
scene runs no longer than the table measured); otherwise it measures the scene's own
formulations on a small grid of modes and solvers against that reference, once, and keeps
the result in the unit cache (``$FMUBEAM_CACHE/measurements/``), with the same margin.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import replace
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from fmubeam.fmu.solver import SolverMethod
from fmubeam.model import formulations
from fmubeam.model.hub import SPINUP, SPINUP_DRIVE
from fmubeam.model.modes import Modes
from fmubeam.model.outputs import available_outputs
from fmubeam.studies import metrics
from fmubeam.studies.scenes import Scene

RECOMMENDATIONS_FILE = "recommendations.json"
# A pick's measured error is at most this fraction of its budget: the same unit built for
# a scene (other outputs, other compiler or machine) takes other rounding and other solver
# steps, and an error measured just under the budget would not be kept with margin.
BUDGET_MARGIN = 0.5
# The shipped table's cases, and the converged reference case (beam and motion) of each.
TABLE_CASES = {"kane_spinup_Omega4": "kane_4", "kane_spinup_Omega10": "kane_10"}
MEASUREMENT_VERSION = 2  # of the on-demand grid below; part of the cache key


@cache
def measurements() -> dict:
    """The measured table: ``{"stop_time": ..., "cases": {case: {budget: entry}}}``."""
    text = resources.files(__package__).joinpath(RECOMMENDATIONS_FILE).read_text("utf-8")
    return json.loads(text)


def cases() -> list[str]:
    """The hub motions with measurements."""
    return list(measurements()["cases"])


def _pick(entry: dict, budget: float, case: str) -> dict:
    """The choice of a measured ``entry`` (a table entry or a measured row) for ``budget``."""
    return {
        "formulation": entry["formulation"],
        "modes": dict(entry["modes"]),
        "solver": dict(entry["solver"]),
        "budget": budget,
        "measured_error": entry["max_error_m"],
        "case": case,
    }


def recommend(error_budget: float, case: str = "kane_spinup") -> dict:
    """``dict(formulation, modes, solver, ...)``: the cheapest unit measured to stay within
    ``error_budget`` (metres, largest in-plane tip-deflection error) for ``case``.

    ``modes`` holds keyword arguments of :class:`fmubeam.model.modes.Modes`; ``solver`` the
    start values of the unit's ``solver.*`` parameters (``build_fmu(solver=...)``). Raises
    ValueError if no measured unit meets the budget.
    """
    if not (
        isinstance(error_budget, int | float) and math.isfinite(error_budget) and error_budget > 0
    ):
        raise ValueError(f"error_budget must be a finite number > 0 (metres), got {error_budget!r}")
    table = measurements()["cases"].get(case)
    if table is None:
        raise ValueError(f"no measurements for case {case!r}; known: {', '.join(cases())}")
    budgets = sorted((float(b) for b in table), reverse=True)
    within = [b for b in budgets if b <= error_budget * (1 + 1e-12)]
    if not within:
        raise ValueError(
            f"error budget {error_budget:g} m is below the smallest tabulated budget "
            f"{budgets[-1]:g} m for {case!r}"
        )
    for budget in within:  # loosest tabulated budget that is still within the request
        entry = table[f"{budget:g}"]
        if entry["reachable"]:
            return _pick(entry, budget, case)
    floor = table[f"{within[0]:g}"]["error_floor"]
    raise ValueError(
        f"no measured unit reaches {error_budget:g} m for {case!r}: the smallest error "
        f"measured is {floor:.2e} m"
    )


def reference_case(scene: Scene) -> str:
    """The converged reference case with the scene's beam and hub motion; a ValueError that
    says what differs and which cases exist otherwise (no measurement can be carried over
    to another beam or motion)."""
    from fmubeam.studies.reference.converged import CASES

    problems = []
    if scene.parameters:
        problems.append(f"it sets parameters at run time ({', '.join(scene.parameters)})")
    if scene.start != "rest" or scene.start_values:
        problems.append("it does not start from rest")
    if scene.hub.R != 0:
        problems.append(f"its hub radius is {scene.hub.R:g} m")
    if scene.inputs:
        problems.append("its hub motion is given by input signals")
    for name, case in CASES.items():
        if problems:
            break
        beam = case.beam
        same_beam = all(
            getattr(scene.beam, key) == getattr(beam, key)
            for key in ("L", "rhoA", "EI", "EA", "rhoA_shape", "EI_shape", "EA_shape")
        )
        if case.free_hub_J is None:
            same_hub = scene.hub.type is SPINUP
        else:
            driven = scene.hub.type.free and scene.hub.drive_type is SPINUP_DRIVE
            same_hub = driven and math.isclose(scene.hub.J, case.free_hub_J)
        same_profile = (scene.hub.Omega_s, scene.hub.T_s) == (case.Omega_s, case.T_s)
        if same_beam and same_hub and same_profile and scene.stop_time <= 30.0:
            return name
    what = f"beam {scene.beam.name}, hub {scene.hub.kind}"
    if scene.hub.type.spins_up:
        what += f" to {scene.hub.Omega_s:g} rad/s in {scene.hub.T_s:g} s"
    why = f" ({'; '.join(problems)})" if problems else ""
    known = "; ".join(f"{name}: {case.title}" for name, case in CASES.items())
    raise ValueError(
        f"no error measurements for scene {scene.name} ({what}){why}: an error budget is "
        f"only kept for a beam and motion measured against the converged reference, and "
        f"those are (R = 0, from rest, up to 30 s) {known}. Build without --error-budget "
        "and choose the formulation and modes from docs/validation.md."
    )


def within_budget(
    scene: Scene,
    error_budget: float,
    case: str | None = None,
    cache_dir: str | os.PathLike | None = None,
    progress: Callable[[str], None] | None = None,
):
    """The scene reduced to the cheapest unit measured within the budget on the scene's own
    beam and motion, and the pick (``case``: a table case to use instead, which must be
    the scene's own).

    The scene keeps its beam, hub and simulation; its formulations, modes and solver become
    the measured cheapest ones, its outputs those the chosen formulation has.
    """
    if not (
        isinstance(error_budget, int | float) and math.isfinite(error_budget) and error_budget > 0
    ):
        raise ValueError(f"error_budget must be a finite number > 0 (metres), got {error_budget!r}")
    own = reference_case(scene)
    tables = [name for name, reference in TABLE_CASES.items() if reference == own]
    if case is not None and case not in tables:
        raise ValueError(
            f"case {case!r} is not scene {scene.name}'s beam and motion (that is reference "
            f"case {own}; tables measured on it: {', '.join(tables) or 'none'})"
        )
    covered = scene.stop_time <= measurements()["stop_time"] + 1e-9
    if case is not None and not covered:
        raise ValueError(
            f"case {case!r} was measured over {measurements()['stop_time']:g} s, scene "
            f"{scene.name} runs {scene.stop_time:g} s: drop --case to measure the scene's own "
            "formulations over its stop time"
        )
    choice = None
    if tables and covered:  # the shipped table of this case (its verdict if nothing meets it)
        picked = recommend(error_budget, case=case or tables[0])
        if picked["formulation"] in scene.formulations:
            choice = {**picked, "stop_time": measurements()["stop_time"]}
    if choice is None:  # measure the scene's own formulations
        rows = measure_scene(scene, own, cache_dir=cache_dir, progress=progress)
        choice = cheapest_measured(rows, error_budget, own, scene.stop_time)
    key, modes = choice["formulation"], Modes(**choice["modes"])
    outputs = scene.outputs
    if outputs is not None:
        outputs = tuple(o for o in outputs if o in available_outputs(key, scene.hub, modes))
    reduced = replace(
        scene,
        formulations=(key,),
        modes=modes,
        outputs=outputs,
        solver=scene.solver.updated(choice["solver"]),
    )
    return reduced, choice


# -- measuring a scene's own candidates on demand ----------------------------------------

_RK4, _DOPRI5, _RADAU5 = SolverMethod.RK4, SolverMethod.DOPRI5, SolverMethod.RADAU5
# (name, solver.* start values): the candidates of a formulation without and with an
# axial field (whose axial modes, hundreds of rad/s and more, need the implicit solver)
EXPLICIT_SOLVERS = (
    ("RK4", {"solver.method": int(_RK4), "solver.step": 0.01, "solver.substeps": 1}),
    ("RK4", {"solver.method": int(_RK4), "solver.step": 0.0025, "solver.substeps": 1}),
    ("DOPRI5", {"solver.method": int(_DOPRI5), "solver.rtol": 1e-6, "solver.atol": 1e-8}),
    ("DOPRI5", {"solver.method": int(_DOPRI5), "solver.rtol": 1e-8, "solver.atol": 1e-10}),
)
IMPLICIT_SOLVERS = tuple(
    ("Radau5", {"solver.method": int(_RADAU5), "solver.rtol": rtol, "solver.atol": rtol * 1e-2})
    for rtol in (1e-5, 1e-6, 1e-7, 1e-8)
)
COUPLED_STRAIN = ("moderate", "green")  # axial strains that need axial = in-plane modes
# Axial functions of the others: two (exact with 6 bending functions on Wu & Haug's beam at
# 4 rad/s: 4.7e-7 m with one, 2.5e-7 m with two, no closer with four).
UNCOUPLED_AXIAL = 2


def candidates(scene: Scene) -> list[tuple[str, Modes, str, dict]]:
    """(formulation, modes, solver name, solver values) of the on-demand grid: the scene's
    formulations, 2, 4 and the scene's number of in-plane modes, the solvers above."""
    grid = []
    n = scene.modes.inplane
    for key in scene.formulations:
        spec = formulations.get(key)
        for inplane in sorted({min(2, n), min(4, n), n}):
            axial = 0
            if spec.has_axial_field:
                coupled = spec.axial_strain in COUPLED_STRAIN
                axial = inplane if coupled else min(UNCOUPLED_AXIAL, scene.modes.axial)
            modes = Modes(inplane=inplane, outofplane=0, axial=max(axial, 1))
            solvers = IMPLICIT_SOLVERS if spec.has_axial_field else EXPLICIT_SOLVERS
            grid += [(key, modes, name, values) for name, values in solvers]
    return grid


def _cache_file(scene: Scene, case: str, cache_dir: str | os.PathLike | None) -> Path:
    from fmubeam.fmu import default_cache_dir

    grid = [(k, m.inplane, m.axial, n, sorted(v.items())) for k, m, n, v in candidates(scene)]
    text = json.dumps([MEASUREMENT_VERSION, case, scene.stop_time, grid], sort_keys=True)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    return folder / "measurements" / f"{case}-{digest}.json"


def measure_scene(
    scene: Scene,
    case: str,
    cache_dir: str | os.PathLike | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[dict]:
    """Every candidate of :func:`candidates` run over the scene's stop time (output every
    0.01 s, the reference's grid): its largest |tip.v − reference| and its CPU time (least
    of two runs). Read from the cache when measured before."""
    from fmubeam.fmu import build_fmu
    from fmubeam.runtime.instance import UnitCallError
    from fmubeam.runtime.simulate import UnitRunner
    from fmubeam.studies.reference.converged import load_converged

    path = _cache_file(scene, case, cache_dir)
    if path.is_file():
        return json.loads(path.read_text("utf-8"))["rows"]
    reference = load_converged(case)
    upto = reference.t <= scene.stop_time + 1e-9
    t_ref, tip_ref = reference.t[upto], reference.tip_v[upto]
    rows = []
    units: dict[tuple[str, int, int], Path] = {}  # one unit per model; solvers set at run time
    for key, modes, name, values in candidates(scene):
        if progress:
            progress(f"measuring {key}, {modes.inplane} modes, {name} against {case}")
        single = replace(scene, formulations=(key,), modes=modes, outputs=("tip.v",))
        which = (key, modes.inplane, modes.axial)
        if which not in units:
            units[which] = build_fmu(single.model(key), cache_dir=cache_dir, solver=scene.solver)
        row = {"formulation": key, "modes": {"inplane": modes.inplane, "outofplane": 0,
               "axial": modes.axial}, "solver": dict(values), "solver_name": name}  # fmt: skip
        seconds = []
        try:
            with UnitRunner(units[which]) as runner:
                for _ in range(2):
                    started = time.process_time()
                    result = runner.simulate(start_values=values, stop_time=scene.stop_time,
                                             output_interval=0.01, output=["tip.v"])  # fmt: skip
                    seconds.append(time.process_time() - started)
            error = metrics.max_difference(result["time"], result["tip.v"], t_ref, tip_ref)
            row.update(max_error_m=error if np.isfinite(error) else math.inf,
                       cpu_seconds=min(seconds))  # fmt: skip
        except UnitCallError as failure:
            row.update(max_error_m=math.inf, cpu_seconds=math.inf, failed=str(failure))
        rows.append(row)
    path.parent.mkdir(parents=True, exist_ok=True)
    stored = {"case": case, "stop_time": scene.stop_time, "rows": rows}
    path.write_text(json.dumps(stored, indent=1) + "\n", encoding="utf-8")
    return rows


def cheapest_measured(
    rows: list[dict], error_budget: float, case: str, stop_time: float | None = None
) -> dict:
    """The least CPU time among the measured rows within the budget with margin (measured
    error ≤ :data:`BUDGET_MARGIN` × ``error_budget``; a ValueError naming the smallest
    error measured otherwise), in :func:`recommend`'s form."""
    within = [r for r in rows if r["max_error_m"] <= BUDGET_MARGIN * error_budget]
    if not within:
        best = min(rows, key=lambda r: r["max_error_m"])
        raise ValueError(
            f"no unit measured on {case} reaches {error_budget:g} m with margin (measured "
            f"error ≤ {BUDGET_MARGIN:g} × the budget): the smallest error measured is "
            f"{best['max_error_m']:.2e} m ({best['formulation']}, "
            f"{best['modes']['inplane']} modes, {best['solver_name']})"
        )
    best = min(within, key=lambda r: r["cpu_seconds"])
    return {**_pick(best, error_budget, case), "stop_time": stop_time, "measured_on_demand": True}
