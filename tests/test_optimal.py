"""Optimal spin-up: convergence, constraints, replay on the unit, infeasible requests."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fmubeam.cli import main
from fmubeam.studies.optimal import (
    OptimalControlError,
    SpinupProblem,
    Transcription,
    compare_profiles,
    predict,
    residual_measure,
    solve_spinup,
)

# Kane's beam on a 400 kg·m² hub, 2 in-plane modes and 1 axial mode (kane keeps the
# stretch), spun to 4 rad/s in 5 s: short enough that Kane's profile leaves a clear
# residual vibration (about 0.1 J), small enough to solve in about a second.
SMALL = SpinupProblem(T=5.0, Omega_s=4.0, torque_max=1000.0, inplane_modes=2, axial_modes=1)
INTERVALS = 30


@pytest.fixture(scope="module")
def small_model():
    return SMALL.model()


@pytest.fixture(scope="module")
def small_result(small_model):
    return solve_spinup(SMALL, Transcription(intervals=INTERVALS, print_level=0), small_model)


@pytest.fixture(scope="module")
def small_comparison(small_result, fmu_cache_dir):
    return compare_profiles(small_result, cache_dir=fmu_cache_dir)


def test_ipopt_converges_and_constraints_hold(small_result):
    result = small_result
    assert result.stats["success"], result.stats
    assert result.stats["iterations"] < 100
    n = len(result.state_names) // 2
    assert np.max(np.abs(result.torque)) <= SMALL.torque_max * (1 + 1e-6)
    assert result.torque[0] == pytest.approx(0.0, abs=1e-6)
    assert result.torque[-1] == pytest.approx(0.0, abs=1e-6)
    assert np.allclose(result.states[:, 0], 0.0, atol=1e-9)
    assert result.hub_rate[-1] == pytest.approx(SMALL.Omega_s, abs=1e-8)
    assert result.states[n, -1] == result.hub_rate[-1]
    # the optimiser's own claim: far below Kane's profile (checked by replay below)
    assert result.residual_energy < 1e-3 * result.kane_residual_energy


def test_optimum_leaves_less_vibration_than_kane_when_replayed(small_comparison):
    optimal = small_comparison.replay_named("optimal")
    kane = small_comparison.replay_named("Kane")
    bang = small_comparison.replay_named("bang-bang")
    assert kane.residual_energy > 0.05  # J: Kane's profile in 5 s leaves vibration
    assert optimal.residual_energy < 0.01 * kane.residual_energy
    assert optimal.residual_deviation < 0.1 * kane.residual_deviation
    assert bang.residual_energy > kane.residual_energy
    # every profile delivers the same angular momentum; a vibrating beam carries more
    # inertia on average (v² terms), so the bang-bang pulse ends a little slower
    assert optimal.final_rate == pytest.approx(SMALL.Omega_s, rel=1e-4)
    assert kane.final_rate == pytest.approx(SMALL.Omega_s, rel=1e-3)
    assert bang.final_rate == pytest.approx(SMALL.Omega_s, rel=1e-2)


def test_unit_replay_matches_prediction_within_collocation_error(
    small_model, small_result, small_comparison
):
    """The collocation error of the prediction is measured by solving the same torque's
    collocation equations on a mesh twice as fine: at order p the coarse error is about
    |coarse − fine| · 2^p / (2^p − 1), at most 2x that difference for p ≥ 1. The unit
    (Radau IIA, rtol 1e-9) and its step-averaged input add far less (about 1e-6 m).
    A factor 3 on the measured difference plus 1e-5 m is therefore the tolerance."""
    result = small_result
    fine_mesh = np.linspace(0.0, result.T, 2 * INTERVALS + 1)
    fine_torque = np.interp(fine_mesh, result.mesh, result.torque)
    fine = predict(
        small_model, fine_mesh, fine_torque, result.transcription, SMALL.torque_max, SMALL.Omega_s
    )
    output = small_model.output_function.map(fine_mesh.size)
    y = np.array(
        output(fine_mesh[None, :], fine, fine_torque[None, :], small_model.parameter_values())
    )
    fine_tip = y[small_model.output_names.index("tip.v")][::2]
    collocation_error = float(np.max(np.abs(fine_tip - result.tip_deflection)))
    peak = float(np.max(np.abs(result.tip_deflection)))
    assert collocation_error < 0.01 * peak  # the mesh resolves the motion
    assert small_comparison.prediction_error["tip.v"] <= 3 * collocation_error + 1e-5
    assert small_comparison.prediction_error["hub.omega"] <= 1e-3


def test_multiple_shooting_on_a_formulation_without_axial_field():
    problem = SpinupProblem(formulation="vigneron", T=5.0, Omega_s=4.0, torque_max=1000.0)
    result = solve_spinup(problem, Transcription(method="shooting", intervals=20, print_level=0))
    assert result.stats["success"]
    assert result.stats["substeps"] >= 1
    assert result.hub_rate[-1] == pytest.approx(4.0, abs=1e-8)
    assert result.residual_energy < 1e-3 * result.kane_residual_energy


def test_legendre_collocation_agrees_with_radau(small_model, small_result):
    legendre = Transcription(intervals=INTERVALS, scheme="legendre", print_level=0)
    result = solve_spinup(SMALL, legendre, small_model)
    assert result.stats["success"]
    assert result.hub_rate[-1] == pytest.approx(SMALL.Omega_s, abs=1e-8)
    # the objective is flat near the optimum (the residual is nearly zero, effort and
    # smoothness dominate): both schemes reach the same value, not the same torque
    assert result.stats["objective"] == pytest.approx(small_result.stats["objective"], rel=0.02)
    assert result.residual_energy < 1e-3 * result.kane_residual_energy


def test_minimum_time_meets_the_residual_bound(small_model):
    bound = 1e-3  # J
    problem = SpinupProblem(**{**SMALL.__dict__, "minimum_time": True, "residual_bound": bound})
    result = solve_spinup(problem, Transcription(intervals=INTERVALS, print_level=0), small_model)
    assert problem.least_time <= result.T < SMALL.T
    assert result.residual_energy <= bound * (1 + 1e-4)
    assert result.peak_torque <= SMALL.torque_max * (1 + 1e-6)


def test_residual_measures_about_the_spinning_equilibrium(small_model):
    """Kane's stretch at 4 rad/s is ρAΩ²L³/(3EA) at the tip for one rod mode (close to it);
    the effective stiffness adds centrifugal stiffening to the elastic one. Conventional
    above its first bending frequency (3.8 rad/s) has an indefinite effective stiffness."""
    effective = residual_measure(small_model, 4.0, "effective")
    elastic = residual_measure(small_model, 4.0, "elastic")
    stretch = 1.2 * 16 * 10.0**3 / (3 * 2.8e7)
    assert effective.q_eq[0] == pytest.approx(stretch, rel=0.05)
    assert np.allclose(effective.q_eq[1:], 0.0, atol=1e-12)
    assert effective.tip_eq == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diag(effective.stiffness)[1:] > np.diag(elastic.stiffness)[1:])
    conventional = SpinupProblem(formulation="conventional", inplane_modes=2).model()
    with pytest.raises(OptimalControlError, match="not positive definite"):
        residual_measure(conventional, 4.0, "effective")
    assert np.all(np.linalg.eigvalsh(residual_measure(conventional, 4.0, "elastic").stiffness) > 0)


def test_too_small_torque_bound_fails_before_ipopt():
    problem = SpinupProblem(T=5.0, Omega_s=4.0, torque_max=100.0)
    with pytest.raises(OptimalControlError, match=r"infeasible.*J_total·Ω_s/T"):
        solve_spinup(problem)


def test_ipopt_infeasibility_is_a_clear_error():
    # enough torque, but a rate bound of 100 N·m/s cannot deliver J_total·Ω_s = 3200 N·m·s
    # in 5 s (at most a triangle of 100 · 2.5² = 625 N·m·s)
    problem = SpinupProblem(T=5.0, Omega_s=4.0, torque_max=1000.0, torque_rate_max=100.0)
    with pytest.raises(OptimalControlError, match="infeasible: IPOPT found no torque"):
        solve_spinup(problem, Transcription(intervals=6, print_level=0))


def test_command_reports_an_infeasible_request(capsys, tmp_path):
    status = main(
        ["optimize", "kane_free_hub", "--hub-inertia", "400", "--T", "5", "--torque-max", "10",
         "-o", str(tmp_path)]
    )  # fmt: skip
    assert status == 2
    assert "infeasible" in capsys.readouterr().err


def test_command_writes_torque_and_summary(capsys, tmp_path):
    status = main(
        ["optimize", "kane_free_hub", "--hub-inertia", "400", "--T", "5", "--modes", "2",
         "--axial-modes", "1", "--intervals", "20", "--ipopt-print-level", "0", "--no-replay",
         "-o", str(tmp_path)]
    )  # fmt: skip
    assert status == 0
    table = np.genfromtxt(tmp_path / "torque.csv", delimiter=",", names=True)
    assert table.dtype.names == ("time_s", "hubtorque_Nm", "hubomega_rads", "tipv_m")  # units
    assert table["time_s"][-1] == pytest.approx(5.0)
    assert table["hubtorque_Nm"][0] == pytest.approx(0.0, abs=1e-6)
    assert (tmp_path / "summary.json").exists()
    assert "Solve_Succeeded" in capsys.readouterr().out


FREE_SCENE = """\
name = "{name}"
formulation = "kane"
[beam]
preset = "kane1987"
[hub]
kind = "free"
J = {J}
drive = "spinup"
Omega_s = 4.0
T_s = {T}
[modes]
inplane = 2
axial = 1
"""


def test_replay_check_names_what_the_unit_contradicts():
    from fmubeam.studies.optimal import ReplayCheck

    fine = ReplayCheck("kane", 1e-10, 4e-8, 1e-5, 5e-5, 1e-4, 0.3, 4.0, True)
    assert fine.ok and "confirmed" in fine.lines()[0]
    loses = ReplayCheck("kane", 1e-10, 2e-5, 1e-5, 5e-5, 1e-4, 0.3, 4.0, True)
    assert any("loses to the baseline" in p for p in loses.problems)
    assert any("differ by" in p for p in loses.problems)  # 2e-5 J off, more than 1e-6 J
    drifts = ReplayCheck("kane", 1e-10, 4e-8, 1e-5, 5e-4, 5e-3, 0.3, 4.0, True)
    assert len(drifts.problems) == 2 and "NOT CONFIRMED" in drifts.lines()[0]


@pytest.mark.slow
def test_default_design_on_a_light_hub_is_confirmed_by_the_unit(
    capsys, tmp_path, monkeypatch, fmu_cache_dir
):
    """Kane's beam on a 40 kg·m² hub: the first coupled mode is at 12.1 rad/s, and 120
    intervals of degree-3 collocation (ω₁h = 1.5) get its phase wrong enough that the
    "optimal" torque leaves 5.5e-5 J on the unit, five times Kane's profile (1.05e-5 J),
    while predicting 2e-14 J. The default, degree 5 on the same mesh, is confirmed: the
    unit leaves less than a hundredth of Kane's residual and follows the prediction."""
    monkeypatch.setenv("FMUBEAM_CACHE", str(fmu_cache_dir))
    scene = tmp_path / "light_hub.toml"
    scene.write_text(FREE_SCENE.format(name="light_hub", J=40.0, T=15.0))
    out = tmp_path / "out"
    assert main(["optimize", str(scene), "--ipopt-print-level", "0", "-o", str(out)]) == 0
    assert "confirmed" in capsys.readouterr().out
    (replay,) = json.loads((out / "summary.json").read_text())["replays"].values()
    check = replay["check"]
    assert check["problems"] == []
    assert check["replayed_residual"] < 0.01 * check["baseline_residual"]
    assert check["tip_difference"] < 1e-3 * check["peak_tip"]


def test_command_warns_and_fails_when_the_unit_does_not_confirm_the_design(
    capsys, tmp_path, monkeypatch, fmu_cache_dir
):
    """Implicit Euler on 6 intervals over 5 s (ω₁h ≈ 5): the prediction is far off, and
    the command says so loudly and exits with status 1."""
    monkeypatch.setenv("FMUBEAM_CACHE", str(fmu_cache_dir))
    scene = tmp_path / "coarse.toml"
    scene.write_text(FREE_SCENE.format(name="coarse", J=400.0, T=5.0))
    out = tmp_path / "out"
    argv = ["optimize", str(scene), "--torque-max", "1000", "--intervals", "6", "--degree", "1",
            "--ipopt-print-level", "0", "-o", str(out)]  # fmt: skip
    assert main(argv) == 1
    captured = capsys.readouterr()
    assert "NOT CONFIRMED" in captured.out
    assert "WARNING: the unit does not confirm the design" in captured.err
    (replay,) = json.loads((out / "summary.json").read_text())["replays"].values()
    assert any("differ by" in problem for problem in replay["check"]["problems"])
