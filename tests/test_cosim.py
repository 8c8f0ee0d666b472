"""Co-simulation master: a bus and flexible appendages against the monolithic free-hub unit.

The reference is the beam on a free hub of the bus's inertia, one unit integrated with
tight tolerances; the co-simulated system is the bus unit and the same beam with the hub
motion as input. Both see the same constant external torque, so the difference is the
coupling error alone.
"""

from __future__ import annotations

import os
import zipfile

import fmpy.ssp.simulation
import fmpy.ssp.ssd
import numpy as np
import pytest

from fmubeam.cli import main
from fmubeam.runtime.simulate import simulate
from fmubeam.studies import spacecraft
from fmubeam.studies.cosim import (
    Connection,
    CoSimulation,
    System,
    cosimulate,
    parameter_file,
    read_csv,
    read_ssp,
    result_units,
    write_csv,
    write_ssp,
)

TORQUE = 50.0
STOP_TIME = 2.0
REFERENCE_INTERVAL = 0.0005
COMPARE_EVERY = 0.04  # compare on the points every macro step of the study visits


@pytest.fixture(scope="module")
def units(fmu_cache_dir) -> dict:
    cache = os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir
    return spacecraft.build_units(appendages=1, cache_dir=cache)


@pytest.fixture(scope="module")
def monolithic(units) -> np.ndarray:
    return simulate(
        units["monolithic"],
        start_values={"hub.torque": TORQUE},
        stop_time=STOP_TIME,
        output_interval=REFERENCE_INTERVAL,
    )


def coupling_error(result: np.ndarray, reference: np.ndarray, step: float) -> float:
    """Largest bus-rate difference on the common comparison points."""
    times = np.arange(0.0, STOP_TIME + 1e-9, COMPARE_EVERY)
    ours = result["bus.bus.omega"][np.round(times / step).astype(int)]
    theirs = reference["hub.omega"][np.round(times / REFERENCE_INTERVAL).astype(int)]
    return float(np.max(np.abs(ours - theirs)))


def spinup(units, step: float, **options) -> np.ndarray:
    system = spacecraft.spinup_system(units, TORQUE, STOP_TIME, step)
    record = {"bus": ["bus.omega", "bus.H"], "appendage_a": ["tip.v", "H"]}
    return cosimulate(system, step_size=step, record=record, **options)


@pytest.mark.parametrize(
    ("method", "extrapolation", "expected_order"),
    [
        ("jacobi", "constant", 1),
        ("gauss-seidel", "constant", 1),
        ("jacobi", "linear", 2),
        ("gauss-seidel", "linear", 2),
        ("iterative", "constant", 2),
    ],
)
def test_error_falls_at_the_order_of_the_method(
    units, monolithic, method, extrapolation, expected_order
):
    steps = (0.02, 0.01, 0.005)
    errors = [
        coupling_error(spinup(units, h, method=method, extrapolation=extrapolation), monolithic, h)
        for h in steps
    ]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - expected_order) < 0.2), (errors, orders)


def test_jacobi_steps_every_unit_from_the_start_values_whatever_the_order(units):
    """Jacobi does not depend on the stepping order; Gauss-Seidel does (it takes the new
    outputs of the units stepped before): a Jacobi that took them would differ by order."""
    step = 0.01
    system = spacecraft.spinup_system(units, TORQUE, STOP_TIME, step)
    reverse = list(reversed(list(system.units)))
    runs = {
        (method, tuple(order or ())): spinup(units, step, method=method, order=order)
        for method in ("jacobi", "gauss-seidel")
        for order in (None, reverse)
    }
    jacobi = [r["bus.bus.omega"] for (m, _), r in runs.items() if m == "jacobi"]
    seidel = [r["bus.bus.omega"] for (m, _), r in runs.items() if m == "gauss-seidel"]
    assert np.max(np.abs(jacobi[0] - jacobi[1])) < 1e-12 * np.max(np.abs(jacobi[0]))
    assert np.max(np.abs(seidel[0] - seidel[1])) > 1e-6 * np.max(np.abs(seidel[0]))


def test_iterative_coupling_reaches_the_monolithic_answer(units, monolithic):
    step = 0.0025
    iterative = spinup(units, step, method="iterative")
    jacobi = spinup(units, step, method="jacobi", extrapolation="constant")
    assert coupling_error(iterative, monolithic, step) < 1e-6
    assert coupling_error(jacobi, monolithic, step) > 1e-4
    assert iterative["iterations"][1:].max() < 10


def test_angular_momentum_is_conserved_within_the_coupling_error(units):
    """No external torque, a bent appendage released on a spinning bus."""
    system = spacecraft.spinup_system(units, torque=0.0, stop_time=STOP_TIME)
    start = {"bus": {"bus.omega": 1.0}, "appendage_a": {"q.v[1]": 0.1}}
    drifts = {}
    for method, step in (("jacobi", 0.01), ("jacobi", 0.005), ("iterative", 0.01)):
        result = cosimulate(
            system,
            step_size=step,
            method=method,
            extrapolation="constant",
            start_values=start,
            record={"bus": ["bus.H"], "appendage_a": ["H"]},
        )
        total = result["bus.bus.H"] + result["appendage_a.H"]
        drifts[(method, step)] = float(np.max(np.abs(total - total[0])) / abs(total[0]))
    # Jacobi: first-order drift; the converged trapezoidal exchange: far smaller.
    assert drifts[("jacobi", 0.01)] < 1e-2
    assert 1.6 < drifts[("jacobi", 0.01)] / drifts[("jacobi", 0.005)] < 2.4
    assert drifts[("iterative", 0.01)] < 1e-5
    assert drifts[("iterative", 0.01)] < 0.01 * drifts[("jacobi", 0.01)]


def test_ssp_round_trip_and_fmpy_reads_and_simulates_it(units, tmp_path, monolithic):
    system = spacecraft.spinup_system(units, TORQUE, STOP_TIME, 0.01)
    path = write_ssp(system, tmp_path / "spinup.ssp")
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
    assert {"SystemStructure.ssd", parameter_file("bus"), "resources/bus.fmu"} <= names

    loaded = read_ssp(path, tmp_path / "unpacked")
    assert loaded.connections == system.connections
    assert loaded.start_values == system.start_values
    assert (loaded.step_size, loaded.method, loaded.extrapolation) == (0.01, "iterative", "linear")

    ssd = fmpy.ssp.ssd.read_ssd(str(path))  # validates against the SSP schema
    assert sorted(c.name for c in ssd.system.elements) == ["appendage_a", "bus"]
    assert len(ssd.system.connections) == 3
    # no parameter_set: the bus unit in the file carries its start values
    result = fmpy.ssp.simulation.simulate_ssp(str(path), stop_time=STOP_TIME, step_size=0.005)
    # fmpy's master is a Jacobi one labelling each row with the start of its step.
    row = int(np.argmin(np.abs(result["time"] - 1.5)))
    expected = np.interp(result["time"][row] + 0.005, monolithic["time"], monolithic["hub.omega"])
    assert result["bus.bus.omega"][row] == pytest.approx(expected, abs=2e-3)
    assert result["bus.bus.omega"][row] > 0.09


def test_system_checks_names_and_connections(units):
    with pytest.raises(ValueError, match="prefix"):
        System("s", {"beam": units["bus"], "beam2": units["bus"]}, [])
    with pytest.raises(ValueError, match="unknown unit"):
        System("s", {"bus": units["bus"]}, [Connection("bus", "bus.omega", "beam", "hub.omega")])
    with pytest.raises(ValueError, match="connected twice"):
        System(
            "s",
            {"a": units["bus"], "b": units["appendage"]},
            [
                Connection("a", "bus.omega", "b", "hub.omega"),
                Connection("a", "bus.alpha", "b", "hub.omega"),
            ],
        )
    with pytest.raises(ValueError, match="unknown method"):
        System("s", {"bus": units["bus"]}, [], method="newton")


def test_statistics_count_repeated_steps(units):
    system = spacecraft.spinup_system(units, TORQUE, 0.1, 0.01)
    with CoSimulation(system) as master:
        result = master.run(method="iterative")
        statistics = master.statistics
    assert statistics.macro_steps == 10
    assert statistics.iterations == int(result["iterations"][1:].sum())
    assert statistics.unit_steps == 2 * statistics.iterations
    assert statistics.unconverged_steps == 0


@pytest.fixture(scope="module")
def craft_units(fmu_cache_dir) -> dict:
    cache = os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir
    return spacecraft.build_units(appendages=2, cache_dir=cache)


def test_slew_with_two_appendages_matches_the_monolithic_unit(craft_units):
    """Two symmetric beams co-simulated = one beam with doubled ρA and EI on a free hub."""
    options = dict(stop_time=20.0, step_size=0.05, method="iterative")
    split = cosimulate(spacecraft.slew_system(craft_units, **options_without(options)), **options)
    whole = cosimulate(
        spacecraft.monolithic_slew_system(craft_units, **options_without(options)), **options
    )
    np.testing.assert_array_equal(split["appendage_a.tip.v"], split["appendage_b.tip.v"])
    assert np.abs(split["bus.bus.theta"] - whole["craft.hub.theta"]).max() < 1e-4
    tip_range = np.ptp(whole["craft.tip.v"])
    # Both runs carry the coupling error of a 0.05 s step on a 0.5 s vibration.
    assert np.abs(split["appendage_a.tip.v"] - whole["craft.tip.v"]).max() < 0.1 * tip_range
    assert np.abs(split["wheel.wheel.speed"] - whole["wheel.wheel.speed"]).max() < 0.1
    assert split["bus.bus.omega"].max() < 0.05  # the controller's rate limit
    assert split["bus.bus.theta"][-1] == pytest.approx(0.5, abs=0.02)


def options_without(options: dict) -> dict:
    return {"stop_time": options["stop_time"], "step_size": options["step_size"]}


def test_result_csv_names_units_and_reads_back(units, monolithic, tmp_path):
    """A unit run alone (the monolithic spin-up) keeps its variables' bare names: its CSV
    names the units its description declares and reads back to the same numbers."""
    known = result_units({"monolithic": units["monolithic"]}, prefixed=False)
    assert known["hub.omega"] == "rad/s" and known["tip.v"] == "m" and known["time"] == "s"
    path = write_csv(monolithic, tmp_path / "monolithic.csv", known)
    header = path.read_text().splitlines()[0].split(",")
    assert header[0] == "time [s]" and "hub.omega [rad/s]" in header
    back = read_csv(path)
    assert back.dtype.names == monolithic.dtype.names
    for name in monolithic.dtype.names:  # written with 12 significant digits
        np.testing.assert_allclose(back[name], monolithic[name], rtol=1e-11, atol=1e-300)


def test_cosim_command_writes_csv_and_figure(units, monolithic, tmp_path, capsys):
    ssp = write_ssp(spacecraft.spinup_system(units, TORQUE, 0.5, 0.01), tmp_path / "spin.ssp")
    output = tmp_path / "out"
    command = ["cosim", str(ssp), "--method", "gauss-seidel", "-o", str(output), "--format", "svg"]
    assert main(command) == 0
    header = (output / "result.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time [s]" and "bus.bus.omega [rad/s]" in header
    assert "appendage_a.tip.v [m]" in header
    table = read_csv(output / "result.csv")
    assert len(table) == 51
    expected = monolithic["hub.omega"][round(0.5 / REFERENCE_INTERVAL)]
    assert table["bus.bus.omega"][-1] == pytest.approx(expected, rel=0.02)
    assert (output / "cosim.svg").read_text().lstrip().startswith("<?xml")
    # not a terminal: plain progress lines
    assert "cosim spinup: [100/100 percents" in capsys.readouterr().err
    capsys.readouterr()
    assert main(["cosim", str(tmp_path / "none.ssp"), "-o", str(output)]) == 2
    assert "no such file or built-in system" in capsys.readouterr().err


def test_cosim_command_keeps_the_partial_result_and_the_reason_when_a_unit_fails(
    units, tmp_path, capsys
):
    """A bus 40 times lighter than its appendage, coupled by Jacobi with inputs held over
    0.05 s: the coupling is unstable and the appendage unit gives up within a second."""
    system = spacecraft.spinup_system(units, TORQUE, 20.0, 0.05)
    system.start_values["bus"]["bus.J"] = 10.0
    system.method, system.extrapolation = "jacobi", "constant"
    ssp = write_ssp(system, tmp_path / "unstable.ssp")
    output = tmp_path / "out"
    capsys.readouterr()
    assert main(["cosim", str(ssp), "-o", str(output)]) == 1
    streams = capsys.readouterr()
    reason = (output / "failure.txt").read_text()
    assert "unit 'appendage_a' failed to step" in reason
    assert reason.strip() in streams.err and "kept the result up to" in streams.err
    assert "failed" not in streams.out
    table = read_csv(output / "result.csv")
    assert 0.0 < table["time"][-1] < 20.0 and np.all(np.isfinite(table["bus.bus.omega"]))


@pytest.mark.slow
def test_gyro_bias_offsets_the_final_attitude_by_kd_bias_over_kp(craft_units):
    """At rest the PD law balances kp·e against kd·bias: e = kd·b/kp = (2ζ/ωn)·b."""
    bias = 1e-4
    system = spacecraft.slew_system(
        craft_units,
        stop_time=60.0,
        step_size=0.05,
        sensor={"sensor.bias": bias, "sensor.noise": 0.0},
    )
    assert "gyro" in system.units
    result = cosimulate(system, method="iterative", record={"bus": ["bus.theta", "bus.omega"]})
    gains = system.start_values["controller"]
    expected = 0.5 - gains["control.kd"] * bias / gains["control.kp"]
    assert result["bus.bus.theta"][-1] == pytest.approx(expected, abs=2e-5)
    assert abs(result["bus.bus.omega"][-1]) < 1e-4  # at rest, up to the last settling


def test_consistent_outputs_solve_the_feedthrough_loop_at_each_point(units, monolithic):
    """Solving the α ↔ root-moment loop at each point keeps Jacobi-linear second order."""
    errors = []
    for step in (0.02, 0.01):
        result = spinup(
            units, step, method="jacobi", extrapolation="linear", consistent_outputs=True
        )
        errors.append(coupling_error(result, monolithic, step))
    assert np.log2(errors[0] / errors[1]) == pytest.approx(2.0, abs=0.2)


@pytest.fixture(scope="module")
def three_axis_units(fmu_cache_dir) -> dict:
    cache = os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir
    return spacecraft.build_three_axis_units(cache_dir=cache)


def test_three_axis_bus_spinning_about_one_axis_reproduces_the_planar_system(
    three_axis_units, units
):
    three = cosimulate(spacecraft.three_axis_system(three_axis_units), method="iterative")
    planar = cosimulate(spacecraft.spinup_system(units, TORQUE, STOP_TIME), method="iterative")
    np.testing.assert_allclose(three["bus.bus.omega[3]"], planar["bus.bus.omega"], atol=1e-10)
    np.testing.assert_allclose(three["appendage_a.tip.v"], planar["appendage_a.tip.v"], atol=1e-10)
    assert np.abs(three["appendage_a.tip.w"]).max() == 0.0


def test_three_axis_craft_precesses_like_its_rigid_equivalent(three_axis_units):
    """Bus (400, 400, 400) + beam along x (0, 400, 400 rigid): axisymmetric about x.

    Rigid, ω = (0.05, 0, 1) gives ω₁ constant and (ω₂, ω₃) = (sin λt, cos λt) with
    λ = (J₂ − J₁)/J₂·ω₁ = 0.025 rad/s; the flexible appendage lags a little and bends out
    of plane.
    """
    system = spacecraft.three_axis_system(three_axis_units, (0, 0, 0), stop_time=10.0)
    system.start_values["bus"].update({"bus.omega[1]": 0.05, "bus.omega[3]": 1.0})
    result = cosimulate(system, method="iterative")
    t = result["time"]
    np.testing.assert_allclose(result["bus.bus.omega[1]"], 0.05, atol=1e-9)
    assert np.abs(result["bus.bus.omega[2]"] - np.sin(0.025 * t)).max() < 0.02
    assert np.abs(result["bus.bus.omega[3]"] - np.cos(0.025 * t)).max() < 0.005
    assert np.abs(result["appendage_a.tip.w"]).max() > 0.01


@pytest.mark.parametrize(
    ("method", "extrapolation"), [("gauss-seidel", "constant"), ("jacobi", "linear")]
)
def test_c_and_python_loops_make_the_same_run(units, monkeypatch, method, extrapolation):
    """The C loop of the explicit methods (fmubeam.runtime.stepper) makes the calls of the
    Python loop: the same result bit for bit, the same statistics."""
    from fmubeam.studies.cosim import master as master_module

    system = spacecraft.spinup_system(units, TORQUE, 0.5, 0.01)

    def run() -> tuple[np.ndarray, tuple[int, int]]:
        with CoSimulation(system) as master:
            result = master.run(method=method, extrapolation=extrapolation)
            return result, (master.statistics.macro_steps, master.statistics.unit_steps)

    assert master_module.stepper() is not None  # a compiler is there: the C loop runs
    in_c = run()
    monkeypatch.setattr(master_module, "stepper", lambda: None)
    in_python = run()
    assert in_c[1] == in_python[1] == (50, 100)
    for name in in_c[0].dtype.names:
        np.testing.assert_array_equal(in_c[0][name], in_python[0][name], err_msg=name)
