"""Linear models at an operating point: published rotating-beam frequencies, the divergence
of ``conventional``, a finite-difference linearisation of the unit, conservation laws, files
and the command."""

from __future__ import annotations

import ctypes
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from scipy.optimize import linear_sum_assignment

import fmubeam
from fmubeam.cli import EXIT_OK, EXIT_RUNS_FAILED, EXIT_USAGE, main
from fmubeam.fmu import build_fmu
from fmubeam.model.assembly import build_model
from fmubeam.model.beam import preset
from fmubeam.model.hub import HubMotion
from fmubeam.model.linear import Linearization, linearize, operating_point, steady_spin
from fmubeam.model.modes import Modes
from fmubeam.runtime.instance import UnitInstance
from fmubeam.studies.linear import campbell, linearize_scene
from fmubeam.studies.published import ROTATING_FLAPWISE_FIRST
from fmubeam.studies.scenes import load_scene

KANE = preset("kane1987")
SPIN_SCALE = math.sqrt(KANE.rhoA * KANE.L**4 / KANE.EI)  # λ = Ω · SPIN_SCALE
OMEGA_1 = KANE.first_bending_frequency()


def lowest(modes, field: str):
    return next(m for m in modes if m.field == field)


@pytest.mark.parametrize("key", ["vigneron", "kane"])
def test_first_flapwise_frequency_matches_the_published_table_to_its_digits(key: str) -> None:
    """Wright et al.'s table has four decimals; 16 bending modes converge to within one unit
    of the last one (measured: within 6e-5) over the whole table, λ = 0 … 12."""
    model = build_model(
        key, hub=HubMotion(kind="constant"), modes=Modes(inplane=0, outofplane=16, axial=2)
    )
    linearization = Linearization(model)
    for spin_rate, published in ROTATING_FLAPWISE_FIRST.items():
        point = linearization.steady_spin(spin_rate / SPIN_SCALE)
        flap = lowest(linearization.at(point).modes(), "out-of-plane")
        assert flap.kind == "oscillatory"
        assert abs(flap.frequency * SPIN_SCALE - published) <= 1e-4, spin_rate


def test_in_plane_frequency_of_conventional_vanishes_at_the_first_bending_frequency() -> None:
    """Without geometric stiffening the in-plane stiffness is K − Ω²M: the frequency is
    ω₁√(1 − (Ω/ω₁)²), zero at Ω = ω₁, and the beam diverges above it; a stiffening
    formulation keeps vibrating."""
    modes = Modes(inplane=4, axial=2)
    conventional = Linearization(build_model("conventional", hub=HubMotion(kind="constant"),
                                             modes=modes))  # fmt: skip
    kane = Linearization(build_model("kane", hub=HubMotion(kind="constant"), modes=modes))
    for ratio in (0.5, 0.9, 0.99, 0.999):
        mode = lowest(
            conventional.at(conventional.steady_spin(ratio * OMEGA_1)).modes(), "in-plane"
        )
        assert mode.frequency == pytest.approx(OMEGA_1 * math.sqrt(1 - ratio**2), rel=1e-3)
    at = lowest(conventional.at(conventional.steady_spin(OMEGA_1)).modes(), "in-plane")
    assert at.frequency == 0.0 and abs(at.eigenvalue) < 1e-6 * OMEGA_1
    above = lowest(conventional.at(conventional.steady_spin(1.05 * OMEGA_1)).modes(), "in-plane")
    assert above.kind == "divergent" and above.eigenvalue.real > 0
    for ratio in (1.0, 2.0):
        stiffened = lowest(kane.at(kane.steady_spin(ratio * OMEGA_1)).modes(), "in-plane")
        assert stiffened.kind == "oscillatory" and stiffened.frequency > 0.9 * OMEGA_1


@pytest.fixture(scope="module")
def spinup_unit(fmu_cache_dir: Path):
    """Kane's spin-up scene with 2 in-plane and 1 axial mode, as an FMI 3.0 unit with
    derivative code (its directional derivatives are tested)."""
    scene = replace(load_scene("kane_spinup"), modes=Modes(inplane=2, axial=1))
    model = scene.model("kane")
    path = build_fmu(
        model, cache_dir=fmu_cache_dir, solver=scene.solver, fmi_version=3, derivatives=True
    )
    return model, path


def continuous_time_at(unit: UnitInstance, point) -> None:
    """Model Exchange: ``unit`` initialised with the point's parameters, in continuous time."""
    fmu = unit.fmu
    unit.set(point.parameters)
    fmu.enterInitializationMode(startTime=point.time)
    fmu.exitInitializationMode()
    fmu.updateDiscreteStates()
    fmu.enterContinuousTimeMode()
    fmu.setTime(point.time)


def test_eigenvalues_equal_those_of_a_finite_difference_linearisation_of_the_unit(
    spinup_unit,
) -> None:
    """Central differences of the unit's derivatives through Model Exchange, at the steady
    spin the model layer solved for, give the same eigenvalues as the exact Jacobian."""
    model, path = spinup_unit
    point = steady_spin(model, 6.0)
    exact = linearize(model, point)
    n = len(model.states)
    x0 = exact.x0
    with UnitInstance(path, "ModelExchange") as unit:
        fmu = unit.fmu
        continuous_time_at(unit, point)

        def derivatives(x: np.ndarray) -> np.ndarray:
            fmu.setContinuousStates((ctypes.c_double * n)(*x), n)
            values = (ctypes.c_double * n)()
            fmu.getContinuousStateDerivatives(values, n)
            return np.array(values)

        assert np.max(np.abs(derivatives(x0))) < 1e-9  # the steady spin is an equilibrium
        differences = np.empty((n, n))
        for j, state in enumerate(model.states):
            h = 1e-6 * state.nominal
            step = np.zeros(n)
            step[j] = h
            differences[:, j] = (derivatives(x0 + step) - derivatives(x0 - step)) / (2 * h)
    finite = np.linalg.eigvals(differences)
    analytic = np.linalg.eigvals(exact.A)
    # Each eigenvalue of the differences is matched to one of the exact Jacobian by the
    # assignment of least total distance: sorting flips pairs whose real parts, zero in
    # exact arithmetic, differ in round-off. Central differences with h = 1e-6 nominal are
    # good to ~eps/1e-6 = 2e-10 of each entry; times the eigenvalues' condition numbers
    # (up to ~400) that is ~1e-7 of |eigenvalue|, ten times below the tolerance.
    rows, columns = linear_sum_assignment(np.abs(finite[:, None] - analytic[None, :]))
    np.testing.assert_allclose(finite[rows].imag, analytic[columns].imag, rtol=1e-6, atol=1e-6)
    assert np.max(np.abs(finite.real)) < 1e-4 * np.max(np.abs(analytic))
    np.testing.assert_allclose(differences, exact.A, rtol=1e-5, atol=1e-6 * np.abs(exact.A).max())


def test_directional_derivatives_of_the_unit_are_the_exact_jacobians(spinup_unit) -> None:
    """fmi3GetDirectionalDerivative of the FMI 3.0 unit (its arrays: der(q.v) by q.v, ...)
    gives A and C of the symbolic linearisation, column by column, to round-off."""
    model, path = spinup_unit
    point = steady_spin(model, 6.0)
    exact = linearize(model, point)
    n = len(model.states)
    with UnitInstance(path, "ModelExchange") as unit:
        fmu, description = unit.fmu, unit.model_description
        derivatives = [u.variable for u in description.derivatives]
        states = [v.derivative.valueReference for v in derivatives]
        by_name = {v.name: v.valueReference for v in description.modelVariables}
        outputs = [by_name[name] for name in exact.outputs]  # scalars in this unit
        continuous_time_at(unit, point)
        fmu.setContinuousStates((ctypes.c_double * n)(*exact.x0), n)
        for j in range(n):
            seed = np.eye(n)[j]
            column = fmu.getDirectionalDerivative([v.valueReference for v in derivatives],
                                                  states, seed, n)  # fmt: skip
            np.testing.assert_allclose(column, exact.A[:, j], rtol=1e-12,
                                       atol=1e-12 * np.abs(exact.A).max())  # fmt: skip
            column = fmu.getDirectionalDerivative(outputs, states, seed, len(outputs))
            np.testing.assert_allclose(column, exact.C[:, j], rtol=1e-12,
                                       atol=1e-12 * np.abs(exact.C).max())  # fmt: skip


def test_free_hub_linear_model_conserves_angular_momentum() -> None:
    """δH is constant when no torque acts (C_H A = 0) and grows at the torque's rate
    (C_H B = 1: dH/dt = τ); the spin angle is a rigid-body mode."""
    scene = replace(load_scene("kane_free_hub").only(["kane", "vigneron"]),
                    modes=Modes(inplane=3, axial=2))  # fmt: skip
    models = linearize_scene(scene, spin=4.0)
    for linear in models.values():
        row = linear.C[linear.outputs.index("H")]
        scale = np.abs(row).max() * np.abs(linear.A).max()
        assert np.max(np.abs(row @ linear.A)) < 1e-10 * scale
        assert row @ linear.B[:, linear.inputs.index("hub.torque")] == pytest.approx(1.0, 1e-10)
        kinds = [m.kind for m in linear.modes()]
        assert kinds.count("rigid") == 1 and kinds.count("divergent") == 0
        assert linear.x0[linear.states.index("hub.omega")] == 4.0


def test_given_operating_point_and_the_files(tmp_path: Path) -> None:
    scene = load_scene("kane_free_hub").only(["vigneron"])
    scene = replace(scene, modes=Modes(inplane=2))
    (linear,) = linearize_scene(scene, states={"hub.omega": 2.0, "q.v[1]": 0.01},
                                inputs={"hub.torque": 3.0}).values()  # fmt: skip
    assert linear.point.spin is None and linear.x0[linear.states.index("q.v[1]")] == 0.01
    assert linear.u0.tolist() == [3.0]
    for suffix in (".npz", ".mat"):
        path = linear.save(tmp_path / f"model{suffix}")
        data = np.load(path) if suffix == ".npz" else scipy.io.loadmat(path)
        np.testing.assert_array_equal(data["A"], linear.A)
        np.testing.assert_array_equal(np.reshape(data["B"], linear.B.shape), linear.B)
        states = [
            str(np.ravel(s)[0]) if suffix == ".mat" else str(s) for s in np.ravel(data["states"])
        ]
        assert states == list(linear.states)
    with pytest.raises(ValueError, match=r"\.npz or \.mat"):
        linear.save(tmp_path / "model.txt")
    with pytest.raises(KeyError, match=r"hub\.omega"):
        linearize_scene(scene, states={"hub.omegaa": 1.0})
    with pytest.raises(KeyError, match="no state"):
        operating_point(scene.model("vigneron"), states={"q.v[9]": 1.0})


def test_campbell_points_and_the_front_door() -> None:
    scene = replace(load_scene("kane_spinup").only(["conventional", "vigneron"]),
                    modes=Modes(inplane=3, axial=1))  # fmt: skip
    diagram = campbell(scene, np.arange(0.0, 8.0, 1.0))
    assert set(diagram.frequencies) == {"conventional", "vigneron"}
    conventional = diagram.frequencies["conventional"]["in-plane"][:, 0]
    assert conventional[0] == pytest.approx(OMEGA_1, rel=1e-3) and np.all(conventional[4:] == 0)
    rates, points = diagram.published["in-plane"]
    np.testing.assert_allclose(rates * SPIN_SCALE, range(7))  # λ = 0 … 6 within Ω ≤ 7
    stiffened = np.interp(rates, diagram.spins, diagram.frequencies["vigneron"]["in-plane"][:, 0])
    np.testing.assert_allclose(stiffened, points, rtol=2e-3)
    assert fmubeam.linear.steady_spin is steady_spin


def test_campbell_spin_without_steady_spin_exits_3_and_names_it(tmp_path: Path, capsys) -> None:
    """Laskin's model has no equilibrium Newton's method finds at 3000 rad/s (about 800
    times Kane's beam's first bending frequency); at rest it has one. The diagram is
    written all the same, the failed point named on stderr and marked in the CSV."""
    out = tmp_path / "out"
    argv = ["-q", "linearize", "kane_spinup", "--formulations", "laskin", "-o", str(out),
            "--campbell", "0:3000:3000"]  # fmt: skip
    assert main(argv) == EXIT_RUNS_FAILED
    err = capsys.readouterr().err
    assert "no steady spin at 1 of 2 points" in err and "laskin at 3000 rad/s" in err
    rows = (out / "campbell.csv").read_text().splitlines()
    assert rows[0].split(",")[-2:] == ["frequency [rad/s]", "status"]
    status = {row.split(",")[3]: row.split(",")[-1] for row in rows[1:]}
    assert status == {"0": "ok", "3000": "failed"}


def test_linearize_command(tmp_path: Path, capsys) -> None:
    scene = tmp_path / "scene.toml"
    scene.write_text(
        'formulation = ["conventional", "kane"]\n[beam]\npreset = "kane1987"\n'
        '[hub]\nkind = "constant"\nOmega = 3.0\n[modes]\ninplane = 2\naxial = 1\n'
    )
    out = tmp_path / "out"
    assert main(["-q", "linearize", str(scene), "-o", str(out)]) == EXIT_OK
    printed = capsys.readouterr().out
    assert "steady spin at 3 rad/s" in printed and "in-plane 1" in printed
    names = {
        f"scene_{key}{suffix}" for key in ("conventional", "kane") for suffix in (".npz", ".mat")
    }
    assert {p.name for p in out.iterdir()} == names
    assert main(["-q", "linearize", str(scene), "-o", str(out), "--campbell", "0:4:1"]) == EXIT_OK
    assert (out / "campbell.png").stat().st_size > 10_000 and (out / "campbell.csv").is_file()
    bad_arguments = (
        ["--campbell", "4:0:1"],
        ["--campbell", "0:1:0"],
        ["--state", "q.v[7]=1"],
        ["--spin", "2", "--state", "q.v[1]=0"],
        ["--state", "q.v[1]"],
        ["--modes", "0"],
        ["--branches", "-1"],
        ["--time", "nan"],
        ["--spin", "inf"],
    )
    for bad in bad_arguments:
        assert exit_code(["-q", "linearize", str(scene), "-o", str(out), *bad]) == EXIT_USAGE, bad
    capsys.readouterr()


def exit_code(argv: list[str]) -> int:
    """The exit code of the command, whether argparse or the command itself refuses."""
    try:
        return main(argv)
    except SystemExit as stop:
        return int(stop.code)


def test_identifiers_are_valid_in_control_tools_and_unique():
    from fmubeam.model.linear import identifiers

    names = ("hub.theta", "q.v[2]", "root.moment[3]", "q_v_2", "2x", "a..b")
    ids = identifiers(names)
    assert ids == ("hub_theta", "q_v_2", "root_moment_3", "q_v_2_2", "s_2x", "a_b")
    assert all(re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", i) for i in ids)


def test_a_prescribed_hub_is_linearised_with_its_drive_as_inputs():
    """kane_spinup prescribes the hub's motion: its linear model takes the rate and the
    acceleration as inputs (B has two columns), python-control accepts its names, and the
    beam's lowest frequency at 4 rad/s is the prescribed-hub model's."""
    control = pytest.importorskip("control")
    scene = load_scene("kane_spinup").only(["kane"])
    driven = linearize_scene(scene)["kane"]
    assert driven.inputs == ("hub.omega", "hub.alpha") and driven.B.shape[1] == 2
    assert np.abs(driven.B).max() > 0
    names = driven.arrays()
    system = control.ss(driven.A, driven.B, driven.C, driven.D,
                        states=list(names["state_ids"]), inputs=list(names["input_ids"]),
                        outputs=list(names["output_ids"]))  # fmt: skip
    assert system.input_labels == ["hub_omega", "hub_alpha"]
    model = scene.model("kane")
    prescribed = linearize(model, steady_spin(model, 4.0))
    assert prescribed.B.shape[1] == 0
    frequencies = sorted(m.frequency for m in driven.modes() if m.kind == "oscillatory")
    expected = sorted(m.frequency for m in prescribed.modes() if m.kind == "oscillatory")
    np.testing.assert_allclose(frequencies[:3], expected[:3], rtol=1e-9)
