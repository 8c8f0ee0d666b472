"""Scenes: the shipped files build, validate and simulate; bad files fail clearly; pruning
keeps the physics."""

from __future__ import annotations

import ctypes
import os
import shutil
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Model
from fmpy.validation import validate_fmu

from fmubeam.fmu import SolverMethod, SolverSettings, build_fmu
from fmubeam.model import formulations
from fmubeam.model.assembly import build_model
from fmubeam.model.hub import HubMotion, kane_spinup
from fmubeam.model.modes import Modes
from fmubeam.runtime.oracle import simulate_model
from fmubeam.studies.scenes import (
    SceneError,
    build_scene_units,
    load_scene,
    shipped_scenes,
    simulate_scene,
)

SCENES = shipped_scenes()  # the names of the shipped scenes

GOOD_SCENE = """\
formulation = "kane"
outputs = ["tip.v", "hub.torque"]
fixed = ["hub.R", "hub.J"]

[beam]
preset = "kane1987"

[hub]
kind = "spinup"
Omega_s = 4.0
T_s = 15.0

[modes]
inplane = 2

[solver]
method = "radau"

[simulation]
stop_time = 2.0
output_interval = 0.1
"""


@pytest.fixture(scope="session")
def unit_cache(fmu_cache_dir) -> str:
    """The unit cache shared by the tests ($FMUBEAM_CACHE when set, as CI does)."""
    return os.environ.get("FMUBEAM_CACHE") or str(fmu_cache_dir)


def _unit_cases():
    """Every formulation of the main scene; the first and nonlinear of the others (nonlinear,
    the largest unit, in the slow tier)."""
    for name in SCENES:
        scene = load_scene(name)
        keys = list(scene.formulations)
        if name != "kane_spinup":
            keys = [k for k in keys if k in (keys[0], "nonlinear")]
        for key in keys:
            slow = name != "kane_spinup" and key != keys[0]
            yield pytest.param(name, key, id=f"{name}-{key}",
                               marks=pytest.mark.slow if slow else ())  # fmt: skip


def test_the_benchmark_cases_are_shipped() -> None:
    expected = {
        "kane_spinup": 4.0,
        "kane_spinup_omega1": 1.0,
        "kane_spinup_omega6": 6.0,
        "kane_spinup_omega10": 10.0,
    }
    for name, rate in expected.items():
        scene = load_scene(name)
        assert scene.hub.kind == "spinup" and scene.hub.Omega_s == rate
        assert scene.beam.name == "kane1987"
    assert load_scene("kane_spinup").formulations == formulations.KEYS
    assert load_scene("wu_haug_spinup").beam.name == "wu_haug1988"
    free = load_scene("kane_free_hub")
    assert free.hub.kind == "free" and free.hub.J == 40.0 and free.hub.drive == "spinup"
    assert load_scene("kane_steady_spin").hub.kind == "constant"
    assert load_scene("kane_base_motion_3d").hub.kind == "input3d"


@pytest.mark.parametrize("name", SCENES)
def test_every_model_of_every_shipped_scene_assembles(name: str) -> None:
    scene = load_scene(name)
    models = scene.models()  # also checks every name the scene uses
    assert set(models) == set(scene.formulations)
    for model in models.values():
        if scene.modes.outofplane == 0 and scene.hub.planar:
            assert not any(".w" in n for n in model.state_names + model.output_names)


@pytest.mark.parametrize(("name", "key"), list(_unit_cases()))
def test_shipped_scene_unit_builds_validates_and_simulates(
    name: str, key: str, unit_cache: str
) -> None:
    scene = load_scene(name).only([key])
    units = build_scene_units(scene, cache_dir=unit_cache)
    assert validate_fmu(str(units[key].path)) == []
    simulate_scene(scene, units, stop_time=1.0)
    result = units[key].result
    assert result["time"][-1] == pytest.approx(1.0)
    for output in units[key].model.output_names:
        assert np.all(np.isfinite(result[output])), output
    if name == "kane_free_hub":  # the spin-up torque turns the hub
        assert result["hub.omega"][-1] > 0.0


def _run_model_exchange(path: Path, inputs, stop_time: float, steps: int, outputs: list[str]):
    """Classic RK4 over the unit's Model Exchange interface, inputs given at every stage."""
    description = fmpy.read_model_description(str(path))
    directory = fmpy.extract(str(path))
    try:
        unit = FMU2Model(
            guid=description.guid,
            unzipDirectory=directory,
            modelIdentifier=description.modelExchange.modelIdentifier,
            instanceName="rk4",
        )
        references = {v.name: v.valueReference for v in description.modelVariables}
        input_refs = [references[name] for name in inputs]
        output_refs = [references[name] for name in outputs]
        unit.instantiate()
        unit.setupExperiment(startTime=0.0)
        unit.enterInitializationMode()
        unit.exitInitializationMode()
        unit.newDiscreteStates()
        unit.enterContinuousTimeMode()
        n = description.numberOfContinuousStates
        x = np.zeros(n)
        dx = np.zeros(n)
        pointer = ctypes.POINTER(ctypes.c_double)
        unit.getContinuousStates(x.ctypes.data_as(pointer), n)

        def derivative(t: float, state: np.ndarray) -> np.ndarray:
            unit.setTime(t)
            if input_refs:
                unit.setReal(input_refs, [float(f(t)) for f in inputs.values()])
            state = np.ascontiguousarray(state)
            unit.setContinuousStates(state.ctypes.data_as(pointer), n)
            unit.getDerivatives(dx.ctypes.data_as(pointer), n)
            return dx.copy()

        h = stop_time / steps
        t = 0.0
        for _ in range(steps):
            k1 = derivative(t, x)
            k2 = derivative(t + h / 2, x + h / 2 * k1)
            k3 = derivative(t + h / 2, x + h / 2 * k2)
            k4 = derivative(t + h, x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t += h
        derivative(t, x)
        values = dict(zip(outputs, unit.getReal(output_refs), strict=True))
        unit.terminate()
        unit.freeInstance()
        return values
    finally:
        shutil.rmtree(directory, ignore_errors=True)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("key", "stop_time", "steps"),
    [("vigneron", 8.0, 1600), ("kane", 2.0, 10000)],  # RK4 steps below the axial period
)
def test_pruned_unit_matches_the_unpruned_unit(
    key: str, stop_time: float, steps: int, unit_cache: str
) -> None:
    scene = load_scene("kane_spinup")
    pruned = scene.model(key)
    general = scene.unpruned_model(key)
    assert not [n for n in pruned.state_names if ".w[" in n]
    assert [n for n in general.state_names if ".w[" in n]
    assert pruned.inputs == () and len(general.inputs) == 9
    assert "hub.R" not in pruned.parameter_names and "hub.J" not in pruned.parameter_names
    assert model_size(pruned) < model_size(general)

    omega_s, t_s = scene.hub.Omega_s, scene.hub.T_s
    rates = {
        "hub.omega[3]": lambda t: kane_spinup(t, omega_s, t_s)[1],
        "hub.alpha[3]": lambda t: kane_spinup(t, omega_s, t_s)[2],
    }
    compared = ["tip.v", "hub.torque"] + (["tip.u"] if "tip.u" in pruned.output_names else [])
    small = _run_model_exchange(
        build_fmu(pruned, cache_dir=unit_cache), {}, stop_time, steps, compared
    )
    large = _run_model_exchange(
        build_fmu(general, cache_dir=unit_cache), rates, stop_time, steps, compared
    )
    assert abs(small["tip.v"]) > 0.005  # into the spin-up
    for name in compared:
        assert small[name] == pytest.approx(large[name], abs=1e-10), name


def model_size(model) -> int:
    return model.mechanics.instructions + model.mechanics.outputs.n_instructions()


def test_fixed_parameters_are_folded_and_change_nothing() -> None:
    hub = HubMotion(Omega_s=4.0)
    modes = Modes(inplane=2, axial=2)
    free = build_model("nonlinear", hub=hub, modes=modes, outputs=["tip.v", "hub.torque"])
    folded = build_model(
        "nonlinear",
        hub=hub,
        modes=modes,
        outputs=["tip.v", "hub.torque"],
        fixed={"hub.R": 0.0, "hub.J": 0.0, "spinup.T_s": 15.0},
    )
    assert {"hub.R", "hub.J", "spinup.T_s"}.isdisjoint(folded.parameter_names)
    assert {"hub.R", "hub.J", "spinup.T_s"} <= set(free.parameter_names)
    assert model_size(folded) < model_size(free)
    a = simulate_model(free, stop_time=5.0, output_interval=0.5)
    b = simulate_model(folded, stop_time=5.0, output_interval=0.5)
    np.testing.assert_allclose(a["tip.v"], b["tip.v"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["hub.torque"], b["hub.torque"], rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match=r"cannot fix 'hub\.X'"):
        build_model("kane", fixed={"hub.X": 1.0})


def test_a_good_scene_reads_every_section(tmp_path: Path) -> None:
    path = tmp_path / "good.toml"
    path.write_text(GOOD_SCENE)
    scene = load_scene(path)
    assert scene.name == "good"
    assert scene.solver == SolverSettings(method=SolverMethod.RADAU5)
    assert scene.fixed_values() == {"hub.R": 0.0, "hub.J": 0.0}
    assert scene.formulations == ("kane",)
    model = scene.model("kane")
    assert model.output_names == ["tip.v", "hub.torque"]


FREE_HUB = """\
formulation = "kane"
outputs = ["tip.v", "H"]
fixed = ["hub.R"]
[beam]
preset = "kane1987"
[hub]
kind = "free"
J = 40.0
Omega_s = 4.0
T_s = 15.0
[modes]
inplane = 2
axial = 1
[solver]
method = "radau"
rtol = 1e-9
atol = 1e-9
[simulation]
stop_time = 20.0
output_interval = 0.05
"""
TORQUE_TABLE = """
[simulation.inputs."hub.torque"]
kind = "spinup"
Omega_s = 4.0
T_s = 15.0
derivative = 1
scale = 440.0
"""


def _free_hub_run(tmp_path: Path, text: str, unit_cache: str, held: bool = True):
    path = tmp_path / "free.toml"
    path.write_text(text)
    scene = load_scene(path)
    model = scene.model("kane")
    unit = build_fmu(model, cache_dir=unit_cache, solver=scene.solver)
    from fmubeam.runtime.simulate import simulate

    return simulate(unit, scene.start_values_for(model), scene.stop_time, scene.output_interval,
                    input=scene.input_table(model, held=held),
                    output=["hub.theta", "hub.omega", "H"])  # fmt: skip


def test_free_hub_drive_spins_any_hub_inertia_to_its_rate(tmp_path: Path, unit_cache) -> None:
    """With ``drive = "spinup"`` the unit computes the rigid spin-up torque from its own
    parameters: its impulse is (J + ρAL³/3)·Ω_s = (J + 400 kg·m²)·4 rad/s whatever hub.J
    is set to at run time, and the angular momentum stays there once the torque is zero.
    (A torque table scaled for J = 40 spins a 400 kg·m² hub to 440·4/800 = 2.2 rad/s.)"""
    driven = FREE_HUB.replace("T_s = 15.0", 'T_s = 15.0\ndrive = "spinup"')
    for J in (40.0, 400.0):
        text = driven + f'[simulation.parameters]\n"hub.J" = {J}\n'
        result = _free_hub_run(tmp_path, text, unit_cache)
        after = result["time"] >= 15.0
        assert result["H"][after] == pytest.approx((J + 400.0) * 4.0, rel=1e-7)
        assert np.mean(result["hub.omega"][after]) == pytest.approx(4.0, rel=2e-3)


def test_held_inputs_get_step_averages_without_the_half_step_lag(
    tmp_path: Path, unit_cache
) -> None:
    """A unit holds each input over a communication step. Fed the torque's value at the
    start of each step it receives the torque h/2 late, and a torque delayed by h/2 leaves
    the rigid spin-up Ω_s·h/2 = 0.1 rad behind at the end (h = 0.05 s). Fed the mean over
    each step (the scene's table for a held input) it keeps up to second order in h. Both
    are measured against the same unit driving itself with the continuous torque."""
    own = _free_hub_run(tmp_path, FREE_HUB.replace("T_s = 15.0", 'T_s = 15.0\ndrive = "spinup"'),
                        unit_cache)  # fmt: skip
    late = _free_hub_run(tmp_path, FREE_HUB + TORQUE_TABLE, unit_cache, held=False)
    averaged = _free_hub_run(tmp_path, FREE_HUB + TORQUE_TABLE, unit_cache)
    lag = 4.0 * 0.05 / 2
    assert own["hub.theta"][-1] - late["hub.theta"][-1] == pytest.approx(lag, rel=0.05)
    assert abs(own["hub.theta"][-1] - averaged["hub.theta"][-1]) < 0.01 * lag
    assert np.max(np.abs(own["hub.omega"] - averaged["hub.omega"])) < 0.1 * np.max(
        np.abs(own["hub.omega"] - late["hub.omega"])
    )


SINE = (("amplitude", 2.0), ("frequency", 3.0), ("phase", 0.4), ("offset", 0.5))


def test_step_averages_are_the_exact_means_of_every_signal_kind() -> None:
    from scipy.integrate import quad

    from fmubeam.studies.scenes import Signal

    signals = [
        Signal("table", (("time", (0.0, 1.0, 1.0, 3.0)), ("value", (0.0, 2.0, -1.0, 5.0)))),
        Signal("table", (("time", (0.5, 2.0)), ("value", (1.0, 3.0)))),
        Signal("sine", (*SINE, ("derivative", 0))),
        Signal("sine", (*SINE, ("derivative", 1))),
        Signal("spinup", (("Omega_s", 4.0), ("T_s", 15.0), ("derivative", 1), ("scale", 2.0))),
        Signal("spinup", (("Omega_s", 4.0), ("T_s", 15.0), ("derivative", 0), ("scale", 1.0))),
    ]
    times = np.array([0.0, 0.3, 1.0, 1.7, 2.5, 4.0, 14.9, 15.3, 20.0])
    for signal in signals:
        means = signal.step_averages(times)

        def value(x: float, signal=signal) -> float:
            return float(signal(np.array(x)))

        for k in range(times.size - 1):
            a, b = times[k], times[k + 1]
            exact = quad(value, a, b, points=[0.5, 1.0, 2.0])[0]
            assert means[k] == pytest.approx(exact / (b - a), abs=1e-9), (signal.kind, a, b)
        assert means[-1] == pytest.approx(float(signal(times[-1:])[0]))


def test_input_signals_give_consistent_rates_and_accelerations(tmp_path: Path) -> None:
    scene = load_scene("kane_base_motion_3d")
    t = np.linspace(0.0, 12.0, 24001)
    for rate, acceleration in (("hub.omega[3]", "hub.alpha[3]"), ("hub.omega[1]", "hub.alpha[1]")):
        numeric = np.gradient(scene.inputs[rate](t), t)
        np.testing.assert_allclose(numeric, scene.inputs[acceleration](t), atol=2e-4)


BAD_SCENES = [
    # (what is wrong, text edit, words the message must contain)
    ("missing table", lambda s: s.replace('[beam]\npreset = "kane1987"\n', ""), ["beam"]),
    ("missing key", lambda s: s.replace('formulation = "kane"\n', ""), ["formulation"]),
    (
        "wrong type",
        lambda s: s.replace("inplane = 2", 'inplane = "two"'),
        ["modes.inplane", "'two'", "integer"],
    ),
    (
        "unknown formulation",
        lambda s: s.replace('formulation = "kane"', 'formulation = "kain"'),
        ["formulation", "'kain'", "nonlinear"],
    ),
    (
        "negative value",
        lambda s: s.replace("Omega_s = 4.0", "Omega_s = -4.0"),
        ["hub.Omega_s", "-4.0", ">= 0"],
    ),
    (
        "negative length",
        lambda s: s.replace('preset = "kane1987"', "L = -10.0\nrhoA = 1.2\nEI = 1.4e4\nEA = 2.8e7"),
        ["beam.L", "-10.0", "> 0"],
    ),
    (
        "unknown output",
        lambda s: s.replace('"tip.v", "hub.torque"', '"tip.v", "tip.x"'),
        ["outputs", "'tip.x'", "tip.u"],
    ),
    (
        "unknown key",
        lambda s: s.replace("T_s = 15.0", "T_s = 15.0\nomega_s = 4.0"),
        ["hub.omega_s"],
    ),
    ("unknown top key", lambda s: "formulations = 'all'\n" + s, ["formulations", "unknown key"]),
    (
        "key of another hub kind",
        lambda s: s.replace("T_s = 15.0", "T_s = 15.0\nOmega = 4.0"),
        ["hub.Omega", "spinup"],
    ),
    (
        "unknown solver",
        lambda s: s.replace('method = "radau"', 'method = "euler"'),
        ["solver.method", "'euler'", "radau"],
    ),
    (
        "fixed parameter set at run time",
        lambda s: s + '\n[simulation.parameters]\n"hub.R" = 0.5\n',
        ["simulation.parameters.hub.R", "fixed"],
    ),
    (
        "interval longer than the run",
        lambda s: s.replace("output_interval = 0.1", "output_interval = 5.0"),
        ["simulation.output_interval", "stop_time"],
    ),
    (
        "fixed parameter no unit has",
        lambda s: s.replace('fixed = ["hub.R", "hub.J"]', 'fixed = ["hub.R", "hub.Omega"]'),
        ["fixed", "'hub.Omega'", "spinup.Omega_s"],
    ),
    ("not TOML", lambda s: s + "\n[hub\n", ["not valid TOML"]),
    (
        "drive of a prescribed hub",
        lambda s: s.replace("T_s = 15.0", 'T_s = 15.0\ndrive = "spinup"'),
        ["hub.drive", "spinup"],
    ),
]


@pytest.mark.parametrize(("case", "edit", "words"), BAD_SCENES, ids=[c[0] for c in BAD_SCENES])
def test_bad_scenes_name_the_file_and_the_key(tmp_path: Path, case, edit, words) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(edit(GOOD_SCENE))
    with pytest.raises(SceneError) as error:
        load_scene(path).models()
    message = str(error.value)
    assert str(path) in message
    for word in words:
        assert word in message, (case, message)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_names_unknown_to_every_unit_are_rejected_before_building(tmp_path: Path) -> None:
    path = tmp_path / "names.toml"
    path.write_text(GOOD_SCENE + '\n[simulation.start_values]\n"q.w[1]" = 0.1\n')
    with pytest.raises(SceneError, match=r"simulation.start_values: 'q.w\[1\]'"):
        build_scene_units(load_scene(path), tmp_path / "units")
    assert not (tmp_path / "units").exists()


def test_missing_scene_file_is_a_scene_error(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene(tmp_path / "absent.toml")


def test_misspelt_shipped_scene_names_the_shipped_ones() -> None:
    with pytest.raises(SceneError, match="did you mean kane_spinup") as caught:
        load_scene("kane_spinupp")
    assert "shipped: " in str(caught.value) and "kane_free_hub" in str(caught.value)
