"""The solver a unit starts with: chosen from the model, stable and within the default
accuracy on the shipped spin-up scene.

The default accuracy (fmubeam.fmu.defaults): over the run, the tip deflection of the unit
with its default settings differs from a run of the same unit with a negligible
integration error by at most 1e-6 of the largest |tip.v| of that run. The run with a
negligible error here is RK4 at a quarter of its stability-limit step (its error is
(1/4)^4 of that of RK4 at the limit, which benchmarks/solver_defaults.py measured at
≤ 6e-8 of the peak against Radau5 at 1e-10).
"""

from __future__ import annotations

import dataclasses
import math

import fmpy
import numpy as np
import pytest

from fmubeam.fmu import build_fmu
from fmubeam.fmu.defaults import RK4_STABLE, choose_solver, largest_eigenvalue
from fmubeam.fmu.solver import SolverMethod, SolverSettings
from fmubeam.model.assembly import build_model
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.runtime.simulate import UnitRunner
from fmubeam.studies.scenes import load_scene

DEFAULT_ACCURACY = 1e-6
STOP_TIME = 20.0  # the spin-up (15 s) and 5 s of steady spin
# Kane's spin-up at 4 rad/s, every formulation; at 10 rad/s (stiffer bending: the spin
# raises the frequencies) those without an axial field, the ones RK4 runs.
# The default tier runs two of these units (kane at 4 rad/s, likins at 10 rad/s), the slow
# tier the others.
FAST_UNITS = (("kane_spinup", "kane"), ("kane_spinup_omega10", "likins"))
UNITS = [
    pytest.param(*unit, id="-".join(unit), marks=() if unit in FAST_UNITS else pytest.mark.slow)
    for unit in [("kane_spinup", key) for key in load_scene("kane_spinup").formulations]
    + [("kane_spinup_omega10", key) for key in ("likins", "vigneron", "banerjee")]
]


@pytest.mark.parametrize(("scene_name", "key"), UNITS)
def test_default_solver_of_each_shipped_unit_is_stable_and_accurate(
    scene_name: str, key: str
) -> None:
    scene = load_scene(scene_name)
    scene = dataclasses.replace(scene, solver=SolverSettings())  # no [solver]: the default
    model = scene.model(key)
    path = build_fmu(model)
    choice = choose_solver(model)
    description = fmpy.read_model_description(str(path))
    assert "chosen from the model's stiffness" in description.description
    start = {v.name: v.start for v in description.modelVariables if v.name == "solver.method"}
    assert start["solver.method"] == str(int(choice.settings.method))
    fine = max(1, math.ceil(model.output_interval * choice.largest_eigenvalue / RK4_STABLE))
    reference = SolverSettings(method=SolverMethod.RK4, substeps=4 * fine, step=0.0)
    values = scene.start_values_for(model)
    options = dict(stop_time=STOP_TIME, output_interval=0.01, output=["tip.v"])
    with UnitRunner(path) as runner:
        default = runner.simulate(start_values=values, **options)["tip.v"]
        tight = runner.simulate(start_values={**values, **reference.values()}, **options)
    assert np.all(np.isfinite(default))
    error = np.max(np.abs(default - tight["tip.v"])) / np.max(np.abs(tight["tip.v"]))
    assert error <= DEFAULT_ACCURACY, (scene_name, key, choice.reason, error)


def test_the_choice_follows_the_stiffness() -> None:
    """An axial mode makes a model stiff (|λ| near the first axial frequency, 759 rad/s on
    Kane's beam with one rod mode: Radau5); without it RK4 with one substep is stable."""
    hub = HubMotion(kind="spinup", Omega_s=4.0, T_s=15.0)
    soft = build_model("vigneron", "kane1987", hub, Modes(inplane=2), outputs=("tip.v",))
    stiff = build_model("kane", "kane1987", hub, Modes(inplane=2, axial=1), outputs=("tip.v",))
    assert choose_solver(soft).settings == SolverSettings(
        method=SolverMethod.RK4, substeps=1, step=soft.output_interval
    )
    assert choose_solver(stiff).settings.method == SolverMethod.RADAU5
    assert 700 < largest_eigenvalue(stiff) < 800
    # a coarser communication step needs more RK4 substeps, and then Radau5
    assert choose_solver(soft, 0.02).settings.substeps == math.ceil(
        0.02 * largest_eigenvalue(soft) / RK4_STABLE
    )
    # and its steps are no longer than the stable one whatever the communication step
    assert choose_solver(soft, 0.02).settings.step * largest_eigenvalue(soft) <= RK4_STABLE
    assert choose_solver(soft, 1.0).settings.method == SolverMethod.RADAU5
    with pytest.raises(ValueError, match="communication step"):
        choose_solver(soft, 0.0)
