"""The geometrically exact formulation and the strain-basis DF-1 formulations against the
converged geometrically exact reference shipped with the package
(:func:`fmubeam.studies.reference.load_converged`, estimated tip errors below 1e-8 m).
The models have their default axial field, strain coordinates as (stiff) states, unless a
test builds another.

Targets: ``exact`` within 1e-5 m in max |tip.v error| over 0–30 s; the error falls with the
number of bending functions; its condensed (quasi-static) stretch gives what the stiff
stretch states give; ``hanagud_sarkar`` and ``nonlinear`` with 6 modes within 10 % of their
own floor (the error left with 8 modes: their strain measure's, not the discretisation's);
the shipped Wu & Haug scene builds a valid ``exact`` unit that meets the target at Ω_s = 4
and 10.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from fmubeam.model.assembly import build_model
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.runtime.oracle import simulate_model
from fmubeam.runtime.simulate import simulate
from fmubeam.studies.reference.converged import load_converged
from fmubeam.studies.scenes import build_scene_units, load_scene

BEAMS = {"kane": "kane1987", "wu_haug": "wu_haug1988"}
TOLERANCE = 1e-10
FLOOR_MODES = 8  # the DF-1 formulations reach their floor from 4 modes on (docs/validation.md)


def reference(case: str) -> dict[str, np.ndarray]:
    """t, tip_u, tip_v of a benchmark case (0–30 s every 0.01 s) and their error estimate."""
    data = load_converged(case)
    estimate = data.error.error
    return {"t": data.t, "tip_u": data.tip_u, "tip_v": data.tip_v, "error": estimate}


def run(
    key: str, case: str, modes: Modes, stop_time: float = 30.0, tolerance: float = TOLERANCE
) -> np.ndarray:
    beam, omega = case.rsplit("_", 1)
    model = build_model(
        key, BEAMS[beam], HubMotion(Omega_s=float(omega)), modes, outputs=["tip.u", "tip.v"]
    )
    return simulate_model(
        model, stop_time=stop_time, output_interval=0.01, rtol=tolerance, atol=tolerance
    )


def max_error(result: np.ndarray, case: str, name: str = "tip.v") -> float:
    truth = reference(case)[name.replace(".", "_")][: len(result)]
    return float(np.max(np.abs(result[name] - truth)))


def test_the_reference_data_are_good_enough_to_check_1e_5_m() -> None:
    for case in ("kane_4", "wu_haug_10"):
        assert reference(case)["error"]["tip_v"] < 1e-6


def test_exact_error_falls_with_the_number_of_bending_functions() -> None:
    """Over the spin-up (0–15 s), where every basis makes its largest error of the run."""
    errors = [
        max_error(run("exact", "wu_haug_4", Modes(inplane=n, axial=2), 15.0), "wu_haug_4")
        for n in (2, 4, 6)
    ]
    assert errors[0] > 3 * errors[1] > 9 * errors[2]
    assert errors[2] < 1e-5


def test_quasi_static_stretch_gives_what_the_stretch_states_give() -> None:
    """The condensed stretch (algebraic, axial inertia dropped) against the same model with
    the stretch as stiff states, over the spin-up peak of the hardest case, where the
    stretch moves the tip by about 3e-4 m."""
    quasi_static = Modes(inplane=4, axial=3, axial_field="quasi_static")
    condensed = run("exact", "wu_haug_10", quasi_static, stop_time=10.0)
    stiff = run("exact", "wu_haug_10", Modes(inplane=4, axial=3, axial_field="dynamic"), 10.0)
    assert np.max(np.abs(condensed["tip.v"] - stiff["tip.v"])) < 1e-6
    assert np.max(np.abs(condensed["tip.u"] - stiff["tip.u"])) < 1e-7


@pytest.fixture(scope="module")
def df1_errors() -> dict[tuple[str, int], float]:
    return {
        (key, n): max_error(run(key, "kane_4", Modes(inplane=n, axial=3), tolerance=1e-8), "kane_4")
        for key in ("hanagud_sarkar", "nonlinear")
        for n in (6, FLOOR_MODES)
    }


@pytest.mark.slow
@pytest.mark.parametrize("key", ["hanagud_sarkar", "nonlinear"])
def test_strain_basis_df1_formulations_reach_their_floor_with_six_modes(key, df1_errors) -> None:
    """No membrane locking: 6 modes are within 10 % of the error with many modes, and that
    floor is the strain measure's (about 7e-4 m on Kane's beam at 4 rad/s), not the 2e-3 m
    of the locked modal axial field. (Solver tolerance 1e-8: its error is far below 1e-5 of
    the floor.)"""
    floor = df1_errors[key, FLOOR_MODES]
    assert 5e-4 < floor < 9e-4
    assert abs(df1_errors[key, 6] - floor) < 0.1 * floor


def test_the_wu_haug_scene_builds_an_exact_unit_that_meets_the_target(fmu_cache_dir) -> None:
    """The shipped scene's unit (6 bending functions, Radau at 1e-8) with the final spin set
    at run time; at 10 rad/s the peak deflection is 1.08 m, 14 % of the length."""
    scene = load_scene("wu_haug_spinup").only(["exact"])
    units = build_scene_units(scene, cache_dir=str(fmu_cache_dir))
    path = str(units["exact"].path)
    assert validate_fmu(path) == []
    for omega in (4.0, 10.0):
        result = simulate(
            path,
            stop_time=30.0,
            output_interval=0.01,
            start_values={"spinup.Omega_s": omega},
            output=["tip.u", "tip.v"],
        )
        assert max_error(result, f"wu_haug_{omega:g}") < 1e-5
        assert max_error(result, f"wu_haug_{omega:g}", "tip.u") < 2e-6
