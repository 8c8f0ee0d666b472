"""Every output means one quantity in every formulation: the tip displacements are those of
the material tip in the hub frame, foreshortening included, checked against the converged
geometrically exact reference (:func:`fmubeam.studies.reference.load_converged`).

On Kane's spin-up at Ω_s = 4 rad/s the tip moves inwards by up to 9.2e-3 m, nearly all of
it foreshortening (the stretch is 2.3e-4 m): an axial tip output without the
foreshortening is off by its whole size. A formulation with both a stretch and the
foreshortening is off only by its bending error carried through the slope,
δu ≈ v'(L)·δv ≈ 1.5 (v/L)·δv ≈ 1.2e-5 m for the 2e-4 m of four functions, which sets the
tolerance 2e-5 m (0.2 % of the peak). Out of the plane of spin too: a slew about a skew
axis against the 3D rod, for every formulation.
"""

from __future__ import annotations

import numpy as np
import pytest

from fmubeam.model.assembly import build_model
from fmubeam.model.formulations import KEYS
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.runtime.oracle import simulate_model
from fmubeam.studies.reference.converged import load_converged
from fmubeam.studies.reference.motions import KANE, SLEW, Case3d, rigid_section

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


SLEW_CASE = Case3d(
    "slew of the bare boom",
    rigid_section(KANE),
    SLEW,
    t_end=10.0,
    R=1.0,
    torsion=False,
    nominal_spin=0.0,
)


@pytest.mark.slow
@pytest.mark.parametrize("key", KEYS)
def test_tip_outputs_in_and_out_of_plane_mean_the_rods(key: str) -> None:
    """Kane's boom on a rest-to-rest slew of 1 rad in 10 s about the hub axis (1, 1, 1)/√3, root
    1 m from the hub's centre: every formulation's tip.u, tip.v and tip.w (those it has)
    against the converged 3D rod with a torsionally rigid section (GJ = 1000 EI, no rotary
    inertia to speak of), the deflection in the plane of spin and out of it alike. An output
    of another meaning (another axis or sign, the stretch without the foreshortening) is off
    by its whole size; the slew turns at most 0.2 rad/s, against 2.3 rad/s of the first
    bending mode, so where the formulations differ (the centrifugal stiffening, (Ω/ω₁)² ≈
    1 %) and their bending error with 4 functions stay below 5 % of each output's peak
    (measured: at most 0.36 %, the w of conventional and likins, which do not stiffen; 0.28 %
    for vigneron's tip.u; peaks 0.042 m, 0.044 m and 1.7e-4 m). ``conventional``'s tip.u
    is left out: its u is the displacement of linear elasticity, whose strain u' never feels
    the bending, so the model has no foreshortening to give (its value, the stretch alone,
    is the model's error, shown in the 3D table of docs/validation.md). The tip twist is
    checked against the rod on the panel cases by tests/test_torsion.py."""
    truth = SLEW_CASE.reference()
    assert np.max(np.abs(truth.tip_v)) > 1e-2 and np.max(np.abs(truth.tip_w)) > 1e-2
    assert np.max(np.abs(truth.tip_u)) > 1e-4  # the foreshortening this test is about
    model = SLEW_CASE.model(key, Modes(inplane=4, outofplane=4, axial=3))
    result = simulate_model(model, stop_time=SLEW_CASE.t_end, output_interval=0.05)
    checked = [name for name in ("tip.u", "tip.v", "tip.w") if name in model.output_names]
    if key == "conventional":
        checked.remove("tip.u")
    assert {"tip.v", "tip.w"} <= set(checked)
    for name in checked:
        expected = getattr(truth, name.replace(".", "_"))
        error = np.max(np.abs(result[name] - expected))
        assert error < 0.05 * np.max(np.abs(expected)), name
