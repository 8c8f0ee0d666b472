"""Linear torsion modes in the modal formulations (fmubeam.model.energies.twist_energies)
against closed forms and the 3D reference rod: the torsional frequency of a clamped shaft
with a tip inertia, (ωL/c) tan(ωL/c) = ρI_p L / I_tip, in every formulation; the static
tip twist under the torque of an offset body, T L / GJ; Kane's spin-up with a panel off
the axis against the converged rod (slow); old models unchanged, bad requests refused."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from fmubeam.model import formulations
from fmubeam.model.assembly import build_model, check_request
from fmubeam.model.beam import preset
from fmubeam.model.hub import HubMotion
from fmubeam.model.linear import equilibrium, linearize, operating_point
from fmubeam.model.modes import Modes
from fmubeam.model.tip import TipBody
from fmubeam.runtime.oracle import simulate_model
from fmubeam.studies.reference.motions import cases_3d

KANE = preset("kane1987")
GJ = KANE.EI / 1.3  # a closed thin-walled tube
RHO_IP = 2 * KANE.rhoA * KANE.EI / KANE.EA  # ρA · 2I/A of a tube
TWISTING = KANE.with_values(GJ=GJ, rhoIp=RHO_IP)
MODAL = [key for key in formulations.KEYS if key != "exact"]


def outputs_at(model, state, inputs) -> dict[str, float]:
    u = [inputs.get(v.name, v.start) for v in model.inputs]
    values = np.array(model.output_function(0.0, state, u, model.parameter_values())).ravel()
    return dict(zip(model.output_names, values, strict=True))


def shaft_frequency(inertia: float) -> float:
    """The first root of (ωL/c) tan(ωL/c) = ρI_p L / I_tip, c = √(GJ/ρI_p)."""
    c, L = math.sqrt(GJ / RHO_IP), KANE.L
    return brentq(
        lambda w: (w * L / c) * math.tan(w * L / c) - RHO_IP * L / inertia,
        1e-9,
        0.49 * math.pi * c / L,
        xtol=1e-14,
    )


@pytest.mark.parametrize("key", MODAL)
def test_torsional_frequency_of_a_shaft_with_a_tip_inertia(key: str) -> None:
    """Four twist functions (the last two the static twists under a uniform and a tip
    torque) put the first torsional frequency within 1e-6 of the closed form (measured
    3.5e-11 in every formulation; 2.0e-8 with two)."""
    inertia = 2.25
    beam = TWISTING.with_values(tip=TipBody(mass=5.0, inertia=(inertia, 0.0, 0.0)))
    model = build_model(
        key, beam, HubMotion(kind="constant", Omega=0.0), Modes(inplane=2, outofplane=2, torsion=4)
    )
    modes = linearize(model, operating_point(model)).modes()
    twist = [m.frequency for m in modes if m.field == "twist"]
    assert min(twist) == pytest.approx(shaft_frequency(inertia), rel=1e-6)


@pytest.mark.parametrize("key", ["kane", "nonlinear"])
def test_static_tip_twist_under_the_torque_of_an_offset_body(key: str) -> None:
    """An out-of-plane acceleration a of the origin pushes a body m offset by e across the
    axis: the torque about the tangent is −m a e, the tip twist −m a e L / GJ, to 1e-6
    (measured 1.4e-7 in kane, 6.3e-8 in nonlinear: the body's potential keeps the products
    of twist and tip slopes, of the order of the tip slopes' 1e-7)."""
    m, e, a = 5.0, 0.5, 0.02
    beam = TWISTING.with_values(tip=TipBody(mass=m, offset=(0.0, e, 0.0), inertia=(1.0, 0.5, 0.5)))
    model = build_model(
        key, beam, HubMotion(kind="input3d"), Modes(inplane=3, outofplane=3, torsion=2)
    )
    inputs = {"hub.accel[3]": a}
    out = outputs_at(model, equilibrium(model, inputs=inputs), inputs)
    assert out["tip.twist"] == pytest.approx(-m * a * e * KANE.L / GJ, rel=1e-6)
    assert out["tip.w"] < 0


def test_without_torsion_the_equations_are_those_of_before() -> None:
    """No twist coordinate, no tip.twist and no GJ parameter without torsion; with it the
    twist states follow the bending ones."""
    panel = TipBody(mass=5.0, offset=(0.5, 0.0, 0.5), inertia=(1.0, 3.0, 2.0))
    rigid = build_model("vigneron", KANE, HubMotion(kind="input3d"), Modes(2, 2), tip=panel)
    names = [v.name for v in (*rigid.states, *rigid.parameters, *rigid.outputs)]
    assert not [n for n in names if "phi" in n or "twist" in n or "GJ" in n or "rhoIp" in n]
    twisting = build_model(
        "vigneron", TWISTING, HubMotion(kind="input3d"), Modes(2, 2, torsion=3), tip=panel
    )
    assert [v.name for v in twisting.states][4:7] == ["q.phi[1]", "q.phi[2]", "q.phi[3]"]
    assert "tip.twist" in twisting.output_names and "beam.GJ" in twisting.parameter_names


def test_a_panel_moment_about_the_tangent_reaches_the_bending() -> None:
    """The linearised equations of kane with torsion couple the twist and the bending
    through the offset panel only: with the panel on the axis, the twist rows of the
    stiffness and mass matrices have no bending entries."""

    def coupling(offset: tuple[float, float, float]) -> float:
        beam = TWISTING.with_values(tip=TipBody(5.0, offset, (1.0, 0.5, 0.5)))
        model = build_model(
            "kane", beam, HubMotion(kind="constant", Omega=0.0), Modes(2, 2, torsion=2)
        )
        n = len(model.mechanics.coordinates)
        Q, Qd = ca.MX.sym("Q", n), ca.MX.sym("Qd", n)
        p = model.parameter_values()[: len(model.mechanics.parameters)]
        motion = {name: ca.MX.zeros(size) for name, size in model.mechanics.motion}
        made = model.mechanics.function(Q=Q, Qd=Qd, p=p, **motion)
        jac = ca.Function("j", [Q, Qd], [made["M"], ca.jacobian(made["rhs"], Q)])
        mass, stiffness = (np.array(x) for x in jac(np.zeros(n), np.zeros(n)))
        twist = slice(n - 2, n)
        return float(np.abs(mass[twist, : n - 2]).max() + np.abs(stiffness[twist, : n - 2]).max())

    assert coupling((0.0, 0.0, 0.0)) == 0.0
    assert coupling((0.0, 0.0, 0.5)) > 1.0  # m e L-scale entries, kg·m


def test_bad_torsion_requests_name_what_is_allowed() -> None:
    with pytest.raises(ValueError, match="'moderate' strain basis"):
        build_model("hanagud_sarkar", TWISTING, None, Modes(2, 2, torsion=2, axial_basis="strain"))
    with pytest.raises(ValueError, match="a planar model"):
        build_model("kane", TWISTING, None, Modes(inplane=2, torsion=2))
    with pytest.raises(ValueError, match="a beam without GJ and rhoIp"):
        build_model("vigneron", KANE, None, Modes(2, 2, torsion=2))
    request = check_request("nonlinear", TWISTING, None, Modes(2, 2, torsion=2), None, None, None)
    assert request.treatment.basis == "complete"  # auto takes a modal basis for torsion


def test_torsion_comparison_refuses_what_it_cannot_run(tmp_path, capsys) -> None:
    """``--torsion`` needs a pointing study; a twist needs a mode (before any build)."""
    from fmubeam.cli import EXIT_USAGE, main
    from fmubeam.studies.spacecraft.craft import CraftDesign
    from fmubeam.studies.spacecraft.torsion import run_torsion_comparison, torsion_designs

    assert main(["-q", "cosim", "slew", "--torsion", "-o", str(tmp_path)]) == EXIT_USAGE
    assert "--torsion needs a pointing study (slew3d, jitter)" in capsys.readouterr().err
    with pytest.raises(ValueError, match="unknown pointing study 'slew'; allowed: slew3d"):
        run_torsion_comparison("slew", tmp_path)
    with pytest.raises(ValueError, match="at least one twist mode"):
        torsion_designs(CraftDesign(), twist_modes=0)
    designs = torsion_designs(CraftDesign())
    assert designs["torsion off"].array.panel().offset == (0.5, 0.0, 0.5)
    assert "tip.twist" in designs["torsion on"].array.model().output_names


@pytest.mark.slow
@pytest.mark.parametrize("section", ["GJ = EI/1.3", "GJ = EI/10"])
def test_kane_spin_up_with_a_panel_off_the_axis_against_the_converged_rod(section) -> None:
    """Kane's spin-up (0–15 s) with a 5 kg panel 0.5 m above the axis, a closed tube
    (GJ = EI/1.3) and an open section (GJ = EI/10): the 3D panel cases of the time-response
    table (their converged rod cached by content, estimated error 5.4e-6 m in v, 1.3e-7 rad
    in twist); kane 4 + 4 with 4 twist functions against the same unit torsionally rigid.
    The rigid unit's twist error is the whole twist (peak 9.5e-3 and 7.9e-2 rad); with
    torsion it is measured 1.7e-4 and 5.8e-3 rad, and tip.v 3.0e-3 and 3.1e-3 m instead of
    4.6e-3 and 1.4e-2 m (what is left is kane's own bending error, 3.4e-3 m in v without a
    panel's twist: docs/accuracy.md)."""
    case = cases_3d()[f"panel spin-up, {section}"]
    truth = case.reference()
    peak = float(np.max(np.abs(truth.tip_twist)))
    errors = {}
    for torsion in (0, 4):
        model = case.model("kane", Modes(inplane=4, outofplane=4, torsion=torsion))
        result = simulate_model(
            model, stop_time=case.t_end, output_interval=0.05, rtol=1e-10, atol=1e-10
        )
        twist = result["tip.twist"] if torsion else 0.0
        errors[torsion] = (
            float(np.max(np.abs(twist - truth.tip_twist))),
            float(np.max(np.abs(result["tip.v"] - truth.tip_v))),
        )
    assert errors[0][0] == pytest.approx(peak)
    assert errors[4][0] < 0.1 * peak  # the twist itself: within a tenth of its peak
    assert errors[4][1] < errors[0][1]  # and the in-plane deflection nearer


@pytest.mark.slow
def test_slew3d_with_twisting_booms_changes_the_pointing_error_by_the_added_compliance(
    tmp_path,
) -> None:
    """slew3d with the panels 0.5 m off the booms' axes (monolithic units). Each panel,
    accelerated across the axis by a = R α (R its distance from the bus's centre, α the
    bus's angular acceleration about z), twists its boom by about φ = m a h L / GJ (up to
    twice that as the acceleration comes on at once) and moves across by h φ: beside the
    bending m a L³ / 3EI, the twist adds c = 3 EI h² / (GJ L²) = 0.075 to the panel's
    lateral compliance, so the pointing error changes by about c times what the booms'
    bending changes it from the rigid craft's (measured 0.085; factor 2 asked). With GJ a
    hundred times larger the change shrinks with c (to within 1/30 asked)."""
    from fmubeam.studies.cosim import read_csv
    from fmubeam.studies.spacecraft.torsion import open_section, run_torsion_comparison

    outcome = run_torsion_comparison("slew3d", tmp_path / "open")
    assert not outcome.failed
    assert 0.5 < (outcome.difference / outcome.flexibility) / outcome.compliance < 2.0
    array = outcome.study.design.array
    off = read_csv(tmp_path / "open" / "torsion_off.csv")
    on = read_csv(tmp_path / "open" / "torsion_on.csv")
    reach = array.root + KANE.L + array.panel_offset
    alpha = float(np.max(np.abs(off["bus.bus.alpha[3]"])))
    estimate = array.panel_mass * reach * alpha * array.panel_height * KANE.L / array.GJ
    twist = max(float(np.max(np.abs(on[n]))) for n in on.dtype.names if n.endswith("tip.twist"))
    assert 0.5 * estimate < twist < 2.0 * estimate
    stiff = run_torsion_comparison("slew3d", tmp_path / "stiff", GJ=100 * open_section()[0])
    assert stiff.difference < outcome.difference / 30
