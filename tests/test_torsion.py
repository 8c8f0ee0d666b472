"""Torsion in ``exact`` (fmubeam.model.twist) against closed forms and the 3D reference rod:
the torsional frequency of a clamped shaft with a tip inertia, (ωL/c) tan(ωL/c) =
ρI_p L / I_tip; the static tip twist of a beam whose offset tip body is pushed across the
axis, T L / GJ; a spin-up and a slew with a panel off the axis against the converged rod
(slow);
old models unchanged and bad requests refused."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from fmubeam.model.assembly import build_model, check_request, request_text
from fmubeam.model.beam import preset
from fmubeam.model.hub import HubMotion
from fmubeam.model.linear import equilibrium, linearize, operating_point
from fmubeam.model.modes import Modes
from fmubeam.model.tip import TipBody
from fmubeam.runtime.oracle import simulate_model
from fmubeam.studies.reference.motions import cases_3d
from fmubeam.studies.scenes import parse_scene

KANE = preset("kane1987")
GJ = KANE.EI / 1.3  # a closed thin-walled tube
RHO_IP = 2 * KANE.rhoA * KANE.EI / KANE.EA  # ρA · 2I/A of a tube
TWISTING = KANE.with_values(GJ=GJ, rhoIp=RHO_IP)


def outputs_at(model, state, inputs) -> dict[str, float]:
    u = [inputs.get(v.name, v.start) for v in model.inputs]
    values = np.array(model.output_function(0.0, state, u, model.parameter_values())).ravel()
    return dict(zip(model.output_names, values, strict=True))


def test_torsional_frequency_of_a_shaft_with_a_tip_inertia() -> None:
    """Four twist functions (the last the static twist ξ under a tip torque) put the
    frequency within 1e-11 of the closed form (Ritz, measured); 1e-8 asked."""
    inertia = 2.25
    beam = TWISTING.with_values(tip=TipBody(mass=5.0, inertia=(inertia, 0.0, 0.0)))
    model = build_model(
        "exact",
        beam,
        HubMotion(kind="constant", Omega=0.0),
        Modes(inplane=2, outofplane=2, torsion=4),
    )
    c, L = math.sqrt(GJ / RHO_IP), KANE.L
    exact = brentq(
        lambda w: (w * L / c) * math.tan(w * L / c) - RHO_IP * L / inertia,
        1e-9,
        0.49 * math.pi * c / L,
        xtol=1e-14,
    )
    modes = linearize(model, operating_point(model)).modes()
    twist = [m.frequency for m in modes if m.field == "twist"]
    assert min(twist) == pytest.approx(exact, rel=1e-8)


@pytest.mark.parametrize("ratio", [1.0, 10.0])
def test_static_tip_twist_under_the_torque_of_an_offset_body(ratio: float) -> None:
    """An out-of-plane acceleration a of the origin pushes a body m offset by e across the
    axis (in the plane of spin): the torque about the tangent is −m a e cos θ, so the tip
    twists by −m a e L / GJ to 1e-7 here (θ² ~ 1e-7 at the tip), whatever EI_y."""
    m, e, a = 5.0, 0.5, 0.02
    beam = TWISTING.with_values(
        EI_w=ratio * KANE.EI, tip=TipBody(mass=m, offset=(0.0, e, 0.0), inertia=(1.0, 0.5, 0.5))
    )
    model = build_model(
        "exact", beam, HubMotion(kind="input3d"), Modes(inplane=4, outofplane=4, torsion=2)
    )
    inputs = {"hub.accel[3]": a}
    out = outputs_at(model, equilibrium(model, inputs=inputs), inputs)
    assert out["tip.twist"] == pytest.approx(-m * a * e * KANE.L / GJ, rel=1e-6)
    assert out["tip.w"] < 0  # the body and the beam are pushed back by the acceleration


def test_without_torsion_a_request_reads_as_before() -> None:
    """Old models keep their canonical text (their cached units) and equations."""
    request = check_request("exact", KANE, None, Modes(), None, None, None)
    text = request_text(request)
    assert text is not None and "GJ" not in text and "torsion" not in text


def test_bad_torsion_requests_name_what_is_allowed() -> None:
    with pytest.raises(ValueError, match="a beam without GJ and rhoIp"):
        build_model("exact", KANE, None, Modes(inplane=2, outofplane=2, torsion=2))
    with pytest.raises(ValueError, match="a planar model"):
        build_model("exact", TWISTING, None, Modes(inplane=2, torsion=2))
    with pytest.raises(ValueError, match="GJ and rhoIp come together"):
        KANE.with_values(GJ=GJ)


def test_scenes_say_whether_torsion_is_rigid(caplog) -> None:
    rigid = {"formulation": "exact", "beam": {"preset": "kane1987"}, "hub": {"kind": "spinup"}}
    with caplog.at_level(logging.INFO, logger="fmubeam.studies.scenes.reading"):
        parse_scene(rigid, source="rigid.toml")
    assert "torsionally rigid" in caplog.text
    twisting = {
        "formulation": "exact",
        "beam": {"preset": "kane1987", "GJ": GJ, "rhoIp": RHO_IP},
        "hub": {"kind": "spinup"},
        "modes": {"inplane": 2, "outofplane": 2, "torsion": 3},
    }
    scene = parse_scene(twisting, source="twisting.toml")
    assert (scene.beam.GJ, scene.beam.rhoIp, scene.modes.torsion) == (GJ, RHO_IP, 3)


PANEL_CASES = [name for name, case in cases_3d().items() if case.torsion]


@pytest.mark.slow
@pytest.mark.parametrize("name", PANEL_CASES)
def test_panel_off_the_axis_against_the_converged_rod(name: str) -> None:
    """Kane's boom with a 5 kg panel 0.5 m above its axis, on the spin-up (0–15 s) and on
    a rest-to-rest slew of 1 rad in 10 s about (1, 1, 1)/√3 (root 1 m from the hub's
    centre), for a closed tube (GJ = EI/1.3), an open section (GJ = EI/10) and the open
    section with EI_y = 10 EI_z: exact with 6 + 6 bending, 3 axial and 4 twist functions
    against the converged 3D rod (4, 8, 16 elements, cached by content; its estimated
    error at most 5.5e-6 m in v, 3e-7 rad in twist), within the targets 1e-5 m and
    1e-4 rad (measured at most 1.8e-6 m and 1.2e-7 rad; a torsionally rigid unit is
    1.5e-3 to 1.9e-2 m off on the spin-up)."""
    case = cases_3d()[name]
    truth = case.reference()
    assert max(truth.error.values()) < 1e-5  # the reference is good enough to judge by
    assert np.max(np.abs(truth.tip_twist)) > 1e-3  # the case twists the boom
    model = case.model("exact", Modes(inplane=6, outofplane=6, axial=3, torsion=4))
    result = simulate_model(
        model, stop_time=case.t_end, output_interval=0.05, rtol=1e-10, atol=1e-10
    )
    for output in ("tip.u", "tip.v", "tip.w"):
        error = np.max(np.abs(result[output] - getattr(truth, output.replace(".", "_"))))
        assert error < 1e-5, output
    assert np.max(np.abs(result["tip.twist"] - truth.tip_twist)) < 1e-4
