"""The tip section's attitude ``tip.attitude[1..3]`` (z-y'-x'' roll, pitch, yaw from the hub
frame) against closed forms of a clamped cantilever under static tip loads: a uniform
acceleration a of the origin loads the tip body m and the beam ρA, so the tip slope is
a (m L²/2 + ρA L³/6) / EI (a tip force and a uniform load), and a body offset by e across
the axis adds the torque m a e about the tangent, so the tip twists by m a e L / GJ; the
outputs are opt-in (old units unchanged) and planar models have the yaw alone; at large
deflection, against the 3D reference rod's tip section; on a short slew, against the
converged rod (slow)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fmubeam.model.assembly import build_model
from fmubeam.model.beam import preset
from fmubeam.model.hub import HubMotion
from fmubeam.model.linear import equilibrium
from fmubeam.model.modes import Modes
from fmubeam.model.outputs import OPT_IN, available_outputs
from fmubeam.model.tip import TipBody
from fmubeam.runtime.oracle import simulate_model
from fmubeam.studies.reference.motions import cases_3d
from fmubeam.studies.reference.rod import Rod, RodMesh, static_state

KANE = preset("kane1987")
GJ = KANE.EI / 1.3
RHO_IP = 2 * KANE.rhoA * KANE.EI / KANE.EA
MASS, ACCEL = 5.0, 0.02  # a 0.1 N load on the body: tip slopes below 1e-3 (linear range)


def slope(EI: float) -> float:
    """The closed-form tip slope of the cantilever under the origin's acceleration ACCEL."""
    return ACCEL * (MASS * KANE.L**2 / 2 + KANE.rhoA * KANE.L**3 / 6) / EI


def static_outputs(formulation: str, beam, modes: Modes, inputs: dict) -> dict[str, float]:
    hub = HubMotion(kind="input3d")
    outputs = [o for o in OPT_IN if o in available_outputs(formulation, hub, modes)]
    model = build_model(formulation, beam, hub, modes, outputs=outputs)
    state = equilibrium(model, inputs=inputs)
    u = [inputs.get(v.name, v.start) for v in model.inputs]
    values = np.array(model.output_function(0.0, state, u, model.parameter_values())).ravel()
    return dict(zip(model.output_names, values, strict=True))


def test_attitude_is_opt_in_and_planar_models_have_the_yaw_alone() -> None:
    """A model built without ``outputs`` has the outputs it had before (same unit, same
    cached content); a planar model has only the in-plane angle, as it has no tip.w."""
    model = build_model("exact", KANE, HubMotion(kind="input3d"), Modes(inplane=2, outofplane=2))
    assert not set(OPT_IN) & set(model.output_names)
    planar = available_outputs("exact", HubMotion(), Modes(inplane=2))
    assert [o for o in planar if o in OPT_IN] == ["tip.attitude[3]"]
    with pytest.raises(ValueError, match=r"tip.attitude\[2\].*do not exist"):
        build_model("exact", KANE, HubMotion(), Modes(inplane=2), outputs=["tip.attitude[2]"])
    # without torsion a modal formulation carries the body in the twist-free frame: no roll
    modal = available_outputs("kane", HubMotion(kind="input3d"), Modes(inplane=2, outofplane=2))
    assert "tip.attitude[1]" not in modal and "tip.attitude[2]" in modal
    with pytest.raises(ValueError, match="do not exist"):  # mass points without tip angles
        build_model(
            "nonlinear", KANE, HubMotion(kind="input3d"), Modes(inplane=2, outofplane=2),
            outputs=["tip.attitude[3]"],
        )  # fmt: skip


@pytest.mark.parametrize("axis", [2, 3])
def test_exact_tip_slope_of_a_cantilever_under_a_tip_force(axis: int) -> None:
    """In plane (origin accelerated along y: yaw −slope) and out of plane (along z, with
    EI_y = 10 EI_z: pitch +slope, since the section turns by −θ about y); to 1e-6
    relative: the neglected geometric terms are of order slope² ~ 4e-7."""
    beam = KANE.with_values(EI_w=10 * KANE.EI, tip=TipBody(mass=MASS))
    inputs = {f"hub.accel[{axis}]": ACCEL}
    out = static_outputs("exact", beam, Modes(inplane=4, outofplane=4), inputs)
    if axis == 2:
        assert out["tip.attitude[3]"] == pytest.approx(-slope(KANE.EI), rel=1e-6)
        assert abs(out["tip.attitude[2]"]) < 1e-12
    else:
        assert out["tip.attitude[2]"] == pytest.approx(slope(10 * KANE.EI), rel=1e-6)
        assert abs(out["tip.attitude[3]"]) < 1e-12
    assert abs(out["tip.attitude[1]"]) < 1e-12  # no torque, one plane bent: χ = 0


@pytest.mark.parametrize("formulation", ["exact", "kane"])
def test_tip_roll_is_the_twist_under_a_tip_torque(formulation: str) -> None:
    """A body offset by e in the plane of spin, the origin accelerated out of it: the
    torque −m a e about the tangent twists the tip by −m a e L / GJ (1e-6 relative: θ²
    ~ 4e-9 and the static twist ξ is in the basis), the roll is that twist."""
    e = 0.5
    beam = KANE.with_values(
        GJ=GJ, rhoIp=RHO_IP, tip=TipBody(mass=MASS, offset=(0.0, e, 0.0), inertia=(1.0, 0.5, 0.5))
    )
    modes = Modes(inplane=4, outofplane=4, torsion=2)
    model_outputs = static_outputs(formulation, beam, modes, {"hub.accel[3]": ACCEL})
    expected = -MASS * ACCEL * e * KANE.L / GJ
    assert model_outputs["tip.attitude[1]"] == pytest.approx(expected, rel=1e-6)


def test_modal_tip_slope_converges_to_the_closed_form() -> None:
    """``kane``'s clamped-free modes reach the tip slope slowly (the series of a slope
    under a tip force converges like n⁻²): within 5e-3 with 4 modes, 2e-3 with 8, and
    closer with 8 than with 4, out of plane as in plane."""
    beam = KANE.with_values(tip=TipBody(mass=MASS))
    errors = []
    for count in (4, 8):
        inputs = {"hub.accel[2]": ACCEL, "hub.accel[3]": ACCEL}
        out = static_outputs("kane", beam, Modes(inplane=count, outofplane=count), inputs)
        errors.append(
            max(abs(out["tip.attitude[3]"] / -slope(KANE.EI) - 1),
                abs(out["tip.attitude[2]"] / slope(KANE.EI) - 1))
        )  # fmt: skip
    assert errors[0] < 5e-3 and errors[1] < 2e-3 and errors[1] < errors[0] / 2


def test_exact_composed_rotation_under_force_and_torque() -> None:
    """Both planes loaded and the offset body twisting the tip: the section's rotation
    Rz(yaw)·Ry(pitch)·Rx(roll) from the outputs is the composition of the closed-form
    yaw −s_z, pitch +s_y and roll −m a e L / GJ, within the second-order terms the linear
    closed forms leave out: the out-of-plane force at the lever of the in-plane tip
    deflection (m a |v| L / GJ ~ 4e-7 rad), χ ~ s_z s_y, and the offset's lever e·s_z
    on the in-plane moment (e s_z / L of the slope)."""
    e = 0.5
    beam = KANE.with_values(
        GJ=GJ, rhoIp=RHO_IP, EI_w=10 * KANE.EI,
        tip=TipBody(mass=MASS, offset=(0.0, e, 0.0), inertia=(1.0, 0.5, 0.5)),
    )  # fmt: skip
    inputs = {"hub.accel[2]": ACCEL, "hub.accel[3]": ACCEL}
    out = static_outputs("exact", beam, Modes(inplane=4, outofplane=4, torsion=2), inputs)
    yaw, pitch = -slope(KANE.EI), slope(10 * KANE.EI)
    roll = -MASS * ACCEL * e * KANE.L / GJ
    expected = Rotation.from_euler("ZYX", [yaw, pitch, roll])
    measured = Rotation.from_euler(
        "ZYX", [out["tip.attitude[3]"], out["tip.attitude[2]"], out["tip.attitude[1]"]]
    )
    deflection = ACCEL * (MASS * KANE.L**3 / 3 + KANE.rhoA * KANE.L**4 / 8) / KANE.EI
    tolerance = 2 * (
        MASS * ACCEL * deflection * KANE.L / GJ + abs(yaw * pitch) + e * yaw**2 / KANE.L
    )
    assert (measured.inv() * expected).magnitude() < tolerance
    assert tolerance < 0.05 * abs(roll)  # the check sees the twist, not only the bending


def test_exact_attitude_against_the_3d_rod_at_large_deflection() -> None:
    """Tip slopes of 0.16 rad and a twist of 0.11 rad (open section, GJ = EI/10, the offset
    body under a steady acceleration of the origin across and out of the plane): exact's
    three angles against the 3D reference rod's material tip section, within the rod's
    estimated error |16 − 8 elements| (it converges like h⁴ or faster, so that bounds the
    16-element error); the rod's roll read off its frame is its own tip twist."""
    gj = KANE.EI / 10
    beam = KANE.with_values(
        GJ=gj, rhoIp=RHO_IP, tip=TipBody(mass=MASS, offset=(0.0, 0.5, 0.0), inertia=(1.0, 0.5, 0.5))
    )
    accel = (0.0, 5.0, 5.0)
    rod = []
    for elements in (8, 16):
        mesh = RodMesh(Rod(beam, GJ=gj, rhoIp=RHO_IP), 0.0, elements)
        q = static_state(mesh, accel=accel)
        rod.append(np.array(mesh.tip_attitude(q)))
        assert rod[-1][0] == pytest.approx(mesh.tip(q)[3], abs=1e-12)
    error = np.abs(rod[1] - rod[0])
    assert np.all(error < 1e-4) and np.all(np.abs(rod[1]) > 0.1)  # converged, nonlinear
    inputs = {"hub.accel[2]": accel[1], "hub.accel[3]": accel[2]}
    out = static_outputs("exact", beam, Modes(inplane=4, outofplane=4, axial=3, torsion=2), inputs)
    measured = np.array([out[f"tip.attitude[{i}]"] for i in (1, 2, 3)])
    assert np.all(np.abs(measured - rod[1]) < error)


@pytest.mark.slow
def test_exact_attitude_against_the_converged_rod_on_a_short_slew() -> None:
    """The first 4 s of the rest-to-rest slew about (1, 1, 1)/√3 with the panel 0.5 m off
    the axis and GJ = EI/10 (angles up to 1.5e-2 rad): the converged 3D rod (4, 8, 16
    elements; its estimated error must stay below 1e-7 rad to judge by) against exact with
    6 + 6 bending and 4 twist functions, within 1e-6 rad: the issue's 1e-5 m target on the
    tip of a 10 m beam as a slope (measured 2.3e-8, 2.9e-8, 5.1e-8 rad)."""
    case = replace(cases_3d()["panel slew, GJ = EI/10"], t_end=4.0)
    truth = case.reference()
    beam = case.rod.beam.with_values(GJ=case.rod.GJ, rhoIp=case.rod.rhoIp)
    modes = Modes(inplane=6, outofplane=6, axial=3, torsion=4)
    model = case.motion.prescribe(build_model("exact", beam, case.hub, modes, outputs=OPT_IN))
    result = simulate_model(
        model, stop_time=case.t_end, output_interval=0.05, rtol=1e-10, atol=1e-10
    )
    for output, key in zip(OPT_IN, ("tip_twist", "tip_pitch", "tip_yaw"), strict=True):
        assert truth.error[key] < 1e-7
        assert np.max(np.abs(getattr(truth, key))) > 5e-3  # the slew turns the section
        assert np.max(np.abs(result[output] - getattr(truth, key))) < 1e-6, output
