"""Every output means one quantity in every formulation: the tip displacements are those of
the material tip in the hub frame, foreshortening included, checked against the converged
geometrically exact reference (:func:`fmubeam.studies.reference.load_converged`).

On Kane's spin-up at Ω_s = 4 rad/s the tip moves inwards by up to 9.2e-3 m, nearly all of
it foreshortening (the stretch is 2.3e-4 m): an axial tip output without the
foreshortening is off by its whole size. A formulation with both a stretch and the
foreshortening is off only by its bending error carried through the slope,
δu ≈ v'(L)·δv ≈ 1.5 (v/L)·δv ≈ 1.2e-5 m for the 2e-4 m of four functions, which sets the
tolerance 2e-5 m (0.2 % of the peak).
"""

from __future__ import annotations

import numpy as np
import pytest

from fmubeam.model.assembly import build_model
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.runtime.oracle import simulate_model
from fmubeam.studies.reference.converged import load_converged

WITH_STRETCH_AND_FORESHORTENING = ("kane", "laskin", "exact")


@pytest.mark.parametrize("key", WITH_STRETCH_AND_FORESHORTENING)
def test_axial_tip_displacement_holds_the_foreshortening(key: str) -> None:
    reference = load_converged("kane_4")
    model = build_model(
        key, "kane1987", HubMotion(Omega_s=4.0), Modes(inplane=4, axial=2), outputs=["tip.u"]
    )
    result = simulate_model(model, stop_time=15.0, output_interval=0.01, rtol=1e-10, atol=1e-10)
    assert np.min(reference.tip_u) < -9e-3  # the foreshortening this test is about
    assert np.max(np.abs(result["tip.u"] - reference.tip_u[: len(result)])) < 2e-5


LOADS_AND_ENERGIES = (
    "hub.torque",
    "root.force[1]",
    "root.force[2]",
    "root.moment[3]",
    "energy.kinetic",
    "energy.strain",
    "H",
)


@pytest.mark.parametrize("key", ["kane", "exact"])
def test_loads_and_energies_mean_what_the_reference_means(key: str) -> None:
    """Root loads, hub torque, energies and H against the reference's, each within twice
    the formulation's own relative tip.v error (plus 1e-6): an output of another meaning
    (a missing term, another axis or sign) is off by far more than the deflection error
    that all of them inherit."""
    reference = load_converged("kane_4")
    truth = {
        "hub.torque": reference.torque,
        "root.force[1]": reference.root_force[:, 0],
        "root.force[2]": reference.root_force[:, 1],
        "root.moment[3]": reference.root_moment,
        "energy.kinetic": reference.kinetic_energy,
        "energy.strain": reference.strain_energy,
        "H": reference.H,
        "tip.v": reference.tip_v,
    }
    model = build_model(key, "kane1987", HubMotion(Omega_s=4.0), Modes(inplane=6, axial=3))
    result = simulate_model(model, stop_time=15.0, output_interval=0.01, rtol=1e-10, atol=1e-10)

    def relative_error(name: str) -> float:
        expected = truth[name][: len(result)]
        return float(np.max(np.abs(result[name] - expected)) / np.max(np.abs(expected)))

    tolerance = 2 * relative_error("tip.v") + 1e-6
    for name in LOADS_AND_ENERGIES:
        assert relative_error(name) < tolerance, name
