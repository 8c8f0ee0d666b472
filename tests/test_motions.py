"""Prescribed three-axis motions (fmubeam.studies.reference.motions): the closed forms are
the motions they name (the slew turns by its angle and ends at rest, each rate's
derivative is its acceleration), a prescribed model is the model fed the same inputs, the
shipped scene's signals are the same as closed forms; the rod's cache returns what it
stored and keys by content; the reports keep each other's sections; exact against the 3D
rod on the cases without a panel (slow)."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import quad

from fmubeam.model.assembly import build_model
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.runtime.oracle import simulate_model
from fmubeam.studies.reference.motions import (
    ROLLING_SPINUP,
    SLEW,
    BaseMotion,
    cases_3d,
    slew_rate,
)
from fmubeam.studies.reference.rod import Rod
from fmubeam.studies.reference.rod_run import cached_converged_rod
from fmubeam.studies.scenes import load_scene
from fmubeam.studies.validation.report import (
    KEPT_BEGIN,
    KEPT_END,
    RESPONSE_3D,
    kept_sections,
    replace_section,
)
from tests.test_reference_rod import GJ, KANE, RHO_IP

SCENE_MOTION = BaseMotion(
    dict(load_scene(Path(__file__).parents[1] / "models" / "kane_base_motion_3d.toml").inputs)
)


def test_the_slew_turns_by_its_angle_and_ends_at_rest() -> None:
    angle, duration = 1.0, 10.0
    turned, _ = quad(lambda t: slew_rate(t, angle, duration), 0.0, 15.0, points=[duration])
    assert turned == pytest.approx(angle, rel=1e-8)  # quad's own relative tolerance
    assert slew_rate(duration, angle, duration) == 0.0 and slew_rate(12.0, angle, duration) == 0.0


@pytest.mark.parametrize("motion", [SLEW, ROLLING_SPINUP], ids=["slew", "rolling spin-up"])
def test_each_acceleration_is_the_derivative_of_its_rate(motion: BaseMotion) -> None:
    rates, h = motion.rates(), 1e-5
    for t in (0.7, 4.2, 9.3, 13.0):
        slope = (rates(t + h)[0] - rates(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(rates(t)[1], slope, atol=1e-8)


def test_a_prescribed_model_is_the_model_fed_the_same_inputs() -> None:
    model = build_model("kane", "kane1987", HubMotion(kind="input3d"), Modes(2, 2, 1))
    prescribed = SLEW.prescribe(model)
    assert prescribed.inputs == () and prescribed.state_names == model.state_names
    t, x = 3.7, np.linspace(0.01, 0.05, len(model.states))
    values = dict(zip(("omega", "alpha", "accel"), SLEW.rates()(t), strict=True))
    u = {f"hub.{g}[{i + 1}]": values[g][i] for g in values for i in range(3)}
    p = model.parameter_values()
    fed = ca.Function("f", [model.t, model.x, model.u, model.p], [model.xdot])
    own = ca.Function("g", [prescribed.t, prescribed.x, prescribed.p], [prescribed.xdot])
    expected = fed(t, x, [u[v.name] for v in model.inputs], p)
    np.testing.assert_allclose(np.array(own(t, x, p)), np.array(expected), rtol=1e-14, atol=1e-14)


def test_the_scene_signals_as_closed_forms_are_the_scene_signals() -> None:
    scene = load_scene(Path(__file__).parents[1] / "models" / "kane_base_motion_3d.toml")
    t, times = ca.MX.sym("t"), np.linspace(0.0, 20.0, 41)
    for signal in scene.inputs.values():
        closed = ca.Function("s", [t], [signal(t)])
        np.testing.assert_allclose(np.array(closed(times.reshape(1, -1))).ravel(), signal(times))


def test_bad_motions_are_refused_with_what_is_allowed() -> None:
    with pytest.raises(ValueError, match=r"allowed: hub\.omega"):
        BaseMotion({"hub.torque": np.sin})
    planar = build_model("kane", "kane1987", HubMotion(), Modes(2, 0, 1))
    with pytest.raises(ValueError, match="hub kind 'input3d'"):
        SLEW.prescribe(planar)


def test_every_case_has_a_name_and_the_scene_case_its_final_spin() -> None:
    cases = cases_3d(SCENE_MOTION)
    assert len(cases) == 8
    assert cases["3D base-motion scene"].hub.Omega_s == pytest.approx(2.0)
    assert cases["panel slew, GJ = EI/10"].hub.Omega_s == 0.0


def test_the_rod_cache_returns_what_it_stored_and_keys_by_content(tmp_path) -> None:
    rod = Rod(KANE, GJ=GJ, rhoIp=RHO_IP)
    options = {"levels": ((1, 0.1), (2, 0.05)), "t_end": 0.2, "output_interval": 0.1}
    first = cached_converged_rod(rod, SLEW.rates(), cache_dir=tmp_path, **options)
    again = cached_converged_rod(rod, SLEW.rates(), cache_dir=tmp_path, **options)
    assert len(list(tmp_path.glob("*.npz"))) == 1
    np.testing.assert_array_equal(again.tip_v, first.tip_v)
    assert again.error == first.error and np.max(np.abs(first.tip_v)) > 0
    cached_converged_rod(rod, ROLLING_SPINUP.rates(), cache_dir=tmp_path, **options)
    assert len(list(tmp_path.glob("*.npz"))) == 2  # another motion, another entry


def test_each_report_keeps_the_other_generators_sections() -> None:
    text = replace_section("# report\n", (KEPT_BEGIN, KEPT_END), ["floors"])
    text = replace_section(text, RESPONSE_3D, ["3D table"])
    text = replace_section(text, RESPONSE_3D, ["3D table, again"])
    kept = kept_sections(text)
    assert "floors" in kept and "3D table, again" in kept and "3D table\n" not in kept
    assert kept.index("floors") < kept.index("3D table")


RIGID_CASES = [name for name, case in cases_3d(SCENE_MOTION).items() if not case.torsion]


@pytest.mark.slow
@pytest.mark.parametrize("name", RIGID_CASES)
def test_exact_on_the_3d_cases_without_a_panel(name: str) -> None:
    """Kane's spin-up while the hub rolls about the beam, and the shipped base-motion scene
    (spin-up, roll wobble, the origin shaken out of plane): exact with 6 + 6 bending and
    3 axial functions against the converged 3D rod of a torsionally rigid section (its
    estimated error at most 2e-6 m) within 1e-5 m in u, v and w (measured: 2.6e-7 /
    3.0e-7 m and 1.8e-7 / 7.0e-7 m in v / w)."""
    case = cases_3d(SCENE_MOTION)[name]
    truth = case.reference()
    assert max(truth.error[k] for k in ("tip_u", "tip_v", "tip_w")) < 5e-6
    assert np.max(np.abs(truth.tip_w)) > 0.1  # out of the plane of spin
    model = case.model("exact", Modes(inplane=6, outofplane=6, axial=3))
    result = simulate_model(
        model, stop_time=case.t_end, output_interval=0.05, rtol=1e-10, atol=1e-10
    )
    for output in ("tip.u", "tip.v", "tip.w"):
        error = np.max(np.abs(result[output] - getattr(truth, output.replace(".", "_"))))
        assert error < 1e-5, output
