"""FMI 3.0 units: validity, arrays, the same results as the FMI 2.0 unit of the same model,
state, call sequences, and the rebuild from the shipped sources and build description."""

from __future__ import annotations

import ctypes
import itertools
import re
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import replace
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.build import build_platform_binary
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import (
    FMU3Model,
    FMU3Slave,
    fmi3ClockUpdateCallback,
    fmi3LockPreemptionCallback,
    fmi3LogMessageCallback,
    fmi3UnlockPreemptionCallback,
)
from fmpy.validation import validate_fmu

from fmubeam.cli import EXIT_OK, main
from fmubeam.fmu import build_fmu, find_c_compiler, fmi_headers_dir
from fmubeam.fmu.start_values import StartValuesError, read_start_values, with_start_values
from fmubeam.fmu.toolchain import COMPILE_FLAGS, LINK_FLAGS
from fmubeam.model.assembly import unpruned_model
from fmubeam.model.modes import Modes
from fmubeam.runtime.instance import UnitInstance, UnitLoadError
from fmubeam.runtime.simulate import simulate
from fmubeam.studies.scenes import load_scene
from tests.test_fmu_build import decay_model
from tests.test_fmu_units import oscillator_model

ERROR = 3
FMI3_FUNCTIONS = 75  # the functions fmi3Functions.h declares: the unit exports them, no more
SMALL = Modes(inplane=2, axial=1)
INSTANCES = itertools.count()


def small_scene_model(name: str, key: str = "kane"):
    """The scene's model with 2 in-plane and 1 axial mode (quick to compile)."""
    scene = replace(load_scene(name), modes=SMALL)
    return scene, scene.model(key)


def both_versions(name: str, cache: Path):
    """The scene, its small kane model and that model's FMI 2.0 and 3.0 units."""
    scene, model = small_scene_model(name)
    units = {v: build_fmu(model, cache_dir=cache, solver=scene.solver, fmi_version=v)
             for v in (2, 3)}  # fmt: skip
    return scene, model, units


@pytest.fixture(scope="module")
def spinup_units(fmu_cache_dir: Path):
    return both_versions("kane_spinup", fmu_cache_dir)


@pytest.fixture(scope="module")
def free_hub_units(fmu_cache_dir: Path):
    return both_versions("kane_free_hub", fmu_cache_dir)


@pytest.fixture(scope="module")
def base_motion_3d_units(fmu_cache_dir: Path):
    """General base motion: vector inputs hub.omega, hub.alpha, hub.accel; vector outputs."""
    model = unpruned_model("vigneron", modes=Modes(inplane=2, outofplane=2))
    return model, {v: build_fmu(model, cache_dir=fmu_cache_dir, fmi_version=v) for v in (2, 3)}


@pytest.fixture(scope="module")
def oscillator3(fmu_cache_dir: Path) -> Path:
    return build_fmu(oscillator_model(), cache_dir=fmu_cache_dir, fmi_version=3)


# -- the archive and its model description --------------------------------------------


def test_units_validate_with_arrays_units_and_the_fmi2_structure(base_motion_3d_units) -> None:
    model, units = base_motion_3d_units
    assert validate_fmu(str(units[3])) == []
    three = fmpy.read_model_description(str(units[3]))
    two = fmpy.read_model_description(str(units[2]))
    assert three.fmiVersion == "3.0" and three.coSimulation and three.modelExchange
    shapes = {v.name: v.shape for v in three.modelVariables}
    assert shapes["q.v"] == (2,) and shapes["dq.w"] == (2,) and shapes["der(q.v)"] == (2,)
    assert shapes["hub.omega"] == shapes["hub.accel"] == shapes["root.force"] == (3,)
    assert shapes["tip.v"] == () and shapes["beam.EI"] == ()
    by_name = {v.name: v for v in three.modelVariables}
    assert by_name["hub.omega"].unit == "rad/s" and by_name["root.moment"].unit == "N.m"
    assert by_name["solver.method"].type == "Int32"
    assert three.numberOfContinuousStates == len(model.states)

    # the dependencies are those of the FMI 2.0 unit, element by element, per array
    def array_of(name: str) -> str:
        return re.sub(r"\[[0-9]+\]", "", name)

    for kind in ("outputs", "derivatives", "initialUnknowns"):
        expected: dict[str, set[str]] = {}
        for unknown in getattr(two, kind):
            name = array_of(unknown.variable.name)
            names = {array_of(d.name) for d in unknown.dependencies or []}
            if unknown.variable.name in model.state_names:
                names = {name}  # FMI 2.0 lists a state's output with no known, 3.0 with itself
            expected.setdefault(name, set()).update(names)
        found = {
            u.variable.name: {d.name for d in u.dependencies or []} for u in getattr(three, kind)
        }
        assert found == expected, kind


def test_build_description_lists_the_sources_and_the_math_library(oscillator3: Path) -> None:
    directory = Path(fmpy.extract(str(oscillator3)))
    root = ET.parse(directory / "sources" / "buildDescription.xml").getroot()
    assert root.get("fmiVersion") == "3.0"
    (configuration,) = root.findall("BuildConfiguration")
    assert configuration.get("modelIdentifier") == "oscillator"
    files = [f.get("name") for f in configuration.findall("SourceFileSet/SourceFile")]
    assert files == ["fmi3_unit.c", "model_equations.c"]
    assert [lib.get("name") for lib in configuration.findall("Library")] == ["m"]
    assert (
        directory / "binaries" / fmpy.platform_tuple / f"oscillator{fmpy.sharedLibraryExtension}"
    ).is_file()


def test_build_command_writes_fmi3_units_on_request(tmp_path: Path, capsys) -> None:
    """All outputs of an in-plane beam: of the root moment only its z element is kept, which
    stays the scalar ``root.moment[3]`` beside the array ``root.force`` (two elements)."""
    scene = tmp_path / "scene.toml"
    scene.write_text(
        'formulation = ["kane"]\n[beam]\npreset = "kane1987"\n[hub]\nkind = "constant"\n'
        "Omega = 2.0\n[modes]\ninplane = 2\naxial = 1\n"
    )
    units, names = {}, ["root.moment[3]", "root.force[2]", "tip.v"]
    for version, expected in ((None, "2.0"), ("3", "3.0"), ("2", "2.0")):
        out = tmp_path / f"units{version}"
        chosen = [] if version is None else ["--fmi-version", version]
        assert main(["-q", "build", str(scene), "-o", str(out), *chosen]) == EXIT_OK
        (unit,) = out.glob("*.fmu")
        assert fmpy.read_model_description(str(unit)).fmiVersion == expected
        units[expected] = unit
    assert validate_fmu(str(units["3.0"])) == []
    shapes = {
        v.name: v.shape for v in fmpy.read_model_description(str(units["3.0"])).modelVariables
    }
    assert shapes["root.moment[3]"] == () and shapes["root.force"] == (2,)
    assert "root.moment" not in shapes
    runs = {
        v: simulate(u, stop_time=1.0, output=names, start_values={"q.v[1]": 0.01})
        for v, u in units.items()
    }
    for name in names:
        assert np.ptp(runs["3.0"][name]) > 0
        np.testing.assert_array_equal(runs["3.0"][name], runs["2.0"][name])
    with pytest.raises(SystemExit) as stop:
        main(["-q", "build", str(scene), "--fmi-version", "1"])
    assert stop.value.code == 2 and "invalid choice" in capsys.readouterr().err


# -- runs: the same numbers as the FMI 2.0 unit --------------------------------------


@pytest.mark.parametrize("which", ["spinup_units", "free_hub_units"])
def test_cs_and_me_runs_equal_the_fmi2_unit(which: str, request: pytest.FixtureRequest) -> None:
    scene, model, units = request.getfixturevalue(which)
    assert validate_fmu(str(units[3])) == []
    options = {
        "start_values": scene.start_values_for(model),
        "input": scene.input_table(model),
        "output_interval": scene.output_interval,
    }
    names = ["tip.v", "tip.u", "q.v[2]", "dq.s[1]"]
    runs = {}
    for version, path in units.items():
        cs = simulate(path, stop_time=scene.stop_time, output=names, **options)
        me = simulate(path, stop_time=2.0, output=names, fmi_type="ModelExchange", **options)
        runs[version] = cs, me
    for name in names:
        for kind in (0, 1):
            two, three = runs[2][kind][name], runs[3][kind][name]
            scale = max(np.max(np.abs(two)), 1e-12)
            assert np.max(np.abs(three - two)) <= 1e-12 * scale, (which, name, kind)
    assert np.min(runs[3][0]["tip.v"]) < -0.1  # the spin-up, or the free hub, did deflect


def test_vector_inputs_and_outputs_element_by_element(base_motion_3d_units) -> None:
    _, units = base_motion_3d_units
    t = np.linspace(0.0, 1.0, 11)
    table = np.zeros(t.size, dtype=[("time", float), ("hub.omega[3]", float),
                                    ("hub.alpha[3]", float), ("hub.accel[2]", float)])  # fmt: skip
    table["time"], table["hub.omega[3]"], table["hub.alpha[3]"] = t, 2.0 * t, 2.0
    table["hub.accel[2]"] = np.sin(3 * t)
    names = ["root.force[2]", "tip.w", "q.w[1]", "root.moment[3]"]
    runs = {
        v: [simulate(p, stop_time=1.0, output_interval=0.05, input=table, output=names,
                     start_values={"q.w[2]": 1e-3}, fmi_type=kind)
            for kind in ("CoSimulation", "ModelExchange")]
        for v, p in units.items()
    }  # fmt: skip
    for kind in (0, 1):
        for name in names:
            np.testing.assert_allclose(runs[3][kind][name], runs[2][kind][name], rtol=0, atol=1e-13)
    assert np.ptp(runs[3][0]["root.force[2]"]) > 0.1 and np.ptp(runs[3][0]["q.w[1]"]) > 0


def test_unit_instance_sets_and_gets_elements(base_motion_3d_units) -> None:
    _, units = base_motion_3d_units
    with UnitInstance(units[3]) as unit:
        unit.set({"hub.omega[3]": 2.0})
        unit.set({"hub.omega[1]": 0.5})  # keeps element 3 as set before initialisation
        unit.start(start_values={"q.v[1]": 0.01})
        assert unit.get(["hub.omega[1]", "hub.omega[2]", "hub.omega[3]"]).tolist() == [0.5, 0, 2]
        selection = unit.references(["q.v[1]", "hub.omega[3]"])
        assert not selection.complete and selection.count == 5
        unit.set_from(unit.references(["hub.omega[2]"]), np.array([1.5]))  # others kept
        assert unit.get(["hub.omega[1]", "hub.omega[2]", "hub.omega[3]", "q.v[1]"]).tolist() == [
            0.5, 1.5, 2.0, 0.01]  # fmt: skip
        unit.step(0.0, 0.01)
        values = np.empty(2)
        unit.get_into(selection, values)
        assert values[1] == 2.0 and values[0] != 0.01


def test_one_instance_interface_over_a_class_per_version(spinup_units) -> None:
    """UnitInstance holds an Fmi2Unit or an Fmi3Unit and offers the same fast-loop API for
    both: reader, writer and stepper for Python loops; raw FMI 2.0 calls for the C loops
    only where the unit has them."""
    from fmubeam.runtime.versions import Fmi2Unit, Fmi3Unit

    _, _, units = spinup_units
    values = {}
    for version, kind in ((2, Fmi2Unit), (3, Fmi3Unit)):
        with UnitInstance(units[version]) as unit:
            assert type(unit.version) is kind and unit.runs_in_c == (version == 2)
            assert unit.is_fresh
            unit.start()
            assert not unit.is_fresh
            selection = unit.references(["tip.v"])
            advance, read = unit.stepper(), unit.reader(selection)
            for k in range(10):
                assert advance(0.01 * k, 0.01) == 0
            recorded = np.empty(selection.count)
            assert read(recorded.ctypes.data) == 0
            values[version] = recorded[0]
            if version == 2:
                assert all(unit.raw_calls())
            else:
                with pytest.raises(TypeError, match=r"no FMI 2\.0 calls"):
                    unit.raw_calls()
    assert values[2] == pytest.approx(values[3], rel=1e-12, abs=1e-15) and values[2] != 0


# -- start values in the resources ---------------------------------------------------


def with_resource_start_values(fmu: Path, text: str, target: Path) -> Path:
    """A copy of ``fmu`` with ``resources/start_values.txt`` holding ``text``."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(target, "w") as copy:
        for info in source.infolist():
            copy.writestr(info, source.read(info))
        copy.writestr("resources/start_values.txt", text)
    return target


@pytest.mark.parametrize("version", [2, 3])
def test_start_values_from_the_resources_at_instantiation(spinup_units, tmp_path, version):
    """The unit starts from its resources' start values with nothing set by the importer
    (an element of an FMI 3.0 array by its scalar name), also after a reset; a bad line
    makes the instantiation fail with the file and the line named."""
    _, _, units = spinup_units
    text = "# a copy that starts deflected\nq.v[2] = 0.0125\nsolver.method = 1\n"
    copy = with_resource_start_values(units[version], text, tmp_path / "copy.fmu")
    with UnitInstance(copy) as unit:
        method = [unit.variable("solver.method").valueReference]
        get_integer = unit.fmu.getInteger if version == 2 else unit.fmu.getInt32
        for _ in range(2):
            unit.start(0.0)
            assert unit.get(["q.v[1]", "q.v[2]"]).tolist() == [0.0, 0.0125]
            assert get_integer(method) == [1]
            unit.step(0.0, 0.01)
            assert unit.get(["q.v[2]"])[0] != 0.0125
            unit.reset()
    bad = "q.v[2] = 0.0125\nq.v[9] = 1\n"
    broken = with_resource_start_values(units[version], bad, tmp_path / "broken.fmu")
    with pytest.raises(UnitLoadError) as raised:
        UnitInstance(broken)
    assert "start_values.txt, line 2: q.v[9] is not a state, input, parameter" in str(raised.value)


def test_a_copy_with_start_values_starts_there_in_fmpy(spinup_units, tmp_path) -> None:
    """with_start_values on an FMI 3.0 unit: the array's start attribute and the resources
    file agree, FMPy validates the copy and runs it from there without setting anything."""
    _, _, units = spinup_units
    copy = with_start_values(units[3], {"q.v[2]": 0.0125, "solver.method": 1},
                             tmp_path / "copy.fmu")  # fmt: skip
    assert validate_fmu(str(copy)) == []
    variables = {v.name: v for v in fmpy.read_model_description(str(copy)).modelVariables}
    assert variables["q.v"].start.split()[1] == "0.0125" and variables["solver.method"].start == "1"
    assert read_start_values(copy) == {"q.v[2]": 0.0125, "solver.method": 1.0}
    plain = fmpy.simulate_fmu(str(copy), stop_time=0.01, output_interval=0.01, output=["q.v"])
    assert plain["q.v"][0][1] == 0.0125
    with pytest.raises(StartValuesError, match=r"has no variable 'q\.v\[9\]'"):
        with_start_values(units[3], {"q.v[9]": 1.0}, tmp_path / "bad.fmu")
    with pytest.raises(StartValuesError, match=r"tip\.v takes no start value"):
        with_start_values(units[3], {"tip.v": 1.0}, tmp_path / "bad.fmu")


# -- FMU state ----------------------------------------------------------------------


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_state_round_trip(spinup_units, fmi_type: str) -> None:
    _, _, units = spinup_units
    names = ["q.v[1]", "q.v[2]", "dq.s[1]", "tip.v"]
    with UnitInstance(units[3], fmi_type) as unit:
        fmu = unit.fmu
        unit.start(start_values={"q.v[1]": 0.02})
        if fmi_type == "ModelExchange":
            fmu.updateDiscreteStates()
            fmu.enterContinuousTimeMode()
        n = unit.model_description.numberOfContinuousStates
        x, dx = _double(n), _double(n)

        def euler(k: int) -> None:  # Model Exchange: the importer integrates
            fmu.getContinuousStates(x, n)
            fmu.getContinuousStateDerivatives(dx, n)
            fmu.setTime(0.01 * (k + 1))
            fmu.setContinuousStates((ctypes.c_double * n)(*(np.array(x) + 0.01 * np.array(dx))), n)

        advance = (lambda k: unit.step(0.01 * k, 0.01)) if fmi_type == "CoSimulation" else euler
        for k in range(5):
            advance(k)
        state = unit.save_state()
        serialized = fmu.serializeFMUState(state)
        first = []
        for k in range(5, 10):
            advance(k)
            first.append(unit.get(names))
        for source in (state, fmu.deserializeFMUState(serialized)):
            unit.restore_state(source)
            again = []
            for k in range(5, 10):
                advance(k)
                again.append(unit.get(names))
            assert np.array_equal(np.array(again), np.array(first))
        unit.free_state(state)


# -- call sequences -----------------------------------------------------------------


def _logged(messages: list) -> list[str]:
    return [m for s, _, m in messages if s == ERROR]


class Harness:
    """FMPy's FMI 3.0 instance of the oscillator unit in a given phase, and its log."""

    def __init__(self, path: Path) -> None:
        self.directory = fmpy.extract(str(path))
        self.description = fmpy.read_model_description(self.directory)
        self.vr = {v.name: v.valueReference for v in self.description.modelVariables}

    def instance(self, phase: str):
        kind = "ModelExchange" if phase.startswith("me") else "CoSimulation"
        unit = UnitInstance(self.directory, kind, instance_name=f"t{next(INSTANCES)}",
                            keep_log=None)  # fmt: skip
        fmu = unit.fmu
        if phase in ("instantiated", "me instantiated"):
            return unit, fmu
        fmu.enterInitializationMode(startTime=0.0)
        if phase in ("initialization", "me initialization"):
            return unit, fmu
        fmu.exitInitializationMode()
        if phase == "me continuous":
            fmu.enterContinuousTimeMode()
        if phase.endswith("terminated"):
            fmu.terminate()
        return unit, fmu


def refused(path: Path, phase: str, call):
    """An instance in ``phase`` after ``call`` on it returned fmi3Error."""
    harness = Harness(path)
    unit, fmu = harness.instance(phase)
    with pytest.raises(FMICallException) as caught:
        call(harness, fmu)
    assert caught.value.status == ERROR
    return harness, unit, fmu


def _double(n: int):
    return (ctypes.c_double * n)()


# (function, a phase that refuses it, the call): every FMI 3.0 function with such a phase
SEQUENCE_ROWS = [
    ("fmi3EnterInitializationMode", "step", lambda h, f: f.enterInitializationMode()),
    ("fmi3ExitInitializationMode", "instantiated", lambda h, f: f.exitInitializationMode()),
    ("fmi3EnterEventMode", "step", lambda h, f: f.enterEventMode()),
    ("fmi3Terminate", "instantiated", lambda h, f: f.terminate()),
    ("fmi3GetFloat64", "instantiated", lambda h, f: f.getFloat64([h.vr["mass.x"]])),
    ("fmi3GetInt32", "instantiated", lambda h, f: f.getInt32([h.vr["solver.method"]])),
    ("fmi3GetBoolean", "instantiated", lambda h, f: f.getBoolean([])),
    ("fmi3SetFloat64", "terminated", lambda h, f: f.setFloat64([h.vr["force"]], [1.0])),
    ("fmi3SetInt32", "terminated", lambda h, f: f.setInt32([h.vr["solver.method"]], [1])),
    ("fmi3SetString", "terminated", lambda h, f: f.setString([], [])),
    (
        "fmi3GetDirectionalDerivative",
        "instantiated",
        lambda h, f: f.getDirectionalDerivative([h.vr["energy"]], [h.vr["mass.x"]], [1.0]),
    ),
    ("fmi3DoStep", "terminated", lambda h, f: f.doStep(0.0, 0.1)),
    ("fmi3EnterStepMode", "step", lambda h, f: f.enterStepMode()),
    ("fmi3GetOutputDerivatives", "instantiated", lambda h, f: f.getOutputDerivatives([], [])),
    ("fmi3EnterConfigurationMode", "terminated", lambda h, f: f.enterConfigurationMode()),
    ("fmi3ExitConfigurationMode", "instantiated", lambda h, f: f.exitConfigurationMode()),
    ("fmi3UpdateDiscreteStates", "me continuous", lambda h, f: f.updateDiscreteStates()),
    ("fmi3EnterContinuousTimeMode", "me continuous", lambda h, f: f.enterContinuousTimeMode()),
    ("fmi3CompletedIntegratorStep", "me event", lambda h, f: f.completedIntegratorStep()),
    ("fmi3SetTime", "me instantiated", lambda h, f: f.setTime(0.1)),
    ("fmi3SetContinuousStates", "me event", lambda h, f: f.setContinuousStates(_double(2), 2)),
    (
        "fmi3GetContinuousStateDerivatives",
        "me instantiated",
        lambda h, f: f.getContinuousStateDerivatives(_double(2), 2),
    ),
    (
        "fmi3GetContinuousStates",
        "me instantiated",
        lambda h, f: f.getContinuousStates(_double(2), 2),
    ),
    ("fmi3GetEventIndicators", "me instantiated", lambda h, f: f.getEventIndicators(_double(1), 0)),
]


@pytest.mark.parametrize(
    ("function", "phase", "call"), SEQUENCE_ROWS, ids=[r[0] for r in SEQUENCE_ROWS]
)
def test_every_function_out_of_sequence_is_an_error(
    oscillator3: Path, function, phase, call
) -> None:
    harness, unit, fmu = refused(oscillator3, phase, call)
    assert any(f"{function}: illegal call sequence" in m for m in _logged(unit.log.records))
    # the error phase refuses everything but inquiry, state restore, reset and free
    with pytest.raises(FMICallException):
        fmu.setFloat64([harness.vr["force"]], [0.0])
    assert any("phase 'error'" in m for m in _logged(unit.log.records))
    unit.reset()
    unit.close()


NOT_PROVIDED_ROWS = [
    ("step", lambda h, f: f.getAdjointDerivative([h.vr["energy"]], [h.vr["mass.x"]], [1.0]),
     "providesAdjointDerivatives is false"),
    ("step", lambda h, f: f.fmi3GetNumberOfVariableDependencies(f.component, 1, ctypes.byref(
        ctypes.c_size_t())), "providesPerElementDependencies is false"),
    ("step", lambda h, f: f.fmi3EvaluateDiscreteStates(f.component), "no discrete states"),
    ("step", lambda h, f: f.fmi3ActivateModelPartition(f.component, 0, 0.0), "Scheduled"),
    ("instantiated", lambda h, f: f.enterConfigurationMode(), "no structural parameters"),
    ("step", lambda h, f: f.getFloat32([1]), "no Float32 variables"),
    ("step", lambda h, f: f.setUInt64([1], [1]), "no UInt64 variables"),
    ("step", lambda h, f: f.getClock([1]), "no Clock variables"),
    ("step", lambda h, f: f.getFloat64([10**6]), "unknown value reference 1000000"),
    ("step", lambda h, f: f.getFloat64([h.vr["mass.x"]], nValues=2), "nValues = 2"),
    ("initialization", lambda h, f: f.fmi3GetContinuousStates(f.component, _double(2), 2),
     "called on a Co-Simulation"),
    ("instantiated", lambda h, f: f.fmi3GetNumberOfContinuousStates(f.component, ctypes.byref(
        ctypes.c_size_t())), "called on a Co-Simulation"),
    ("me terminated", lambda h, f: f.fmi3GetOutputDerivatives(f.component, None, 0, None, None,
                                                               0), "called on a Model Exchange"),
    ("step", lambda h, f: f.setFloat64([h.vr["energy"]], [1.0]), "calculated and cannot be set"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("phase", "call", "words"), NOT_PROVIDED_ROWS, ids=[r[2] for r in NOT_PROVIDED_ROWS]
)
def test_missing_capabilities_and_bad_calls_answer_with_an_error(
    oscillator3: Path, phase, call, words
) -> None:
    _, unit, _ = refused(oscillator3, phase, call)
    assert any(words in m for m in _logged(unit.log.records)), unit.log.records
    unit.close()


def test_instantiation_refusals_and_null_instances_do_not_crash(oscillator3: Path) -> None:
    directory = fmpy.extract(str(oscillator3))
    description = fmpy.read_model_description(directory)
    library = ctypes.CDLL(str(Path(directory, "binaries", fmpy.platform_tuple,
                                   f"oscillator{fmpy.sharedLibraryExtension}")))  # fmt: skip
    for name in ("fmi3DoStep", "fmi3Reset", "fmi3Terminate", "fmi3GetFloat64"):
        getattr(library, name).restype = ctypes.c_int
    flag = ctypes.c_bool()
    assert library.fmi3Reset(None) == ERROR and library.fmi3Terminate(None) == ERROR
    assert library.fmi3DoStep(None, ctypes.c_double(0), ctypes.c_double(0.1), True,
                              ctypes.byref(flag), ctypes.byref(flag), ctypes.byref(flag),
                              ctypes.byref(ctypes.c_double())) == ERROR  # fmt: skip
    library.fmi3FreeInstance(None)
    messages: list[str] = []
    for label, extra in (("event mode", {"eventModeUsed": True}), ("token", {}), ("name", {})):
        slave = FMU3Slave(guid="{wrong}" if label == "token" else description.guid,
                          unzipDirectory=directory, modelIdentifier="oscillator",
                          instanceName="" if label == "name" else "x")  # fmt: skip
        with pytest.raises(Exception, match="Failed to instantiate"):
            slave.instantiate(logMessage=lambda e, s, c, m: messages.append(m.decode()), **extra)
    model = FMU3Model(guid=description.guid, unzipDirectory=directory,
                      modelIdentifier="oscillator", instanceName="x")  # fmt: skip
    token = description.guid.encode()
    callbacks = (fmi3LogMessageCallback(), fmi3ClockUpdateCallback(),
                 fmi3LockPreemptionCallback(), fmi3UnlockPreemptionCallback())  # fmt: skip
    arguments = (b"x", token, b"", False, False, None, *callbacks)
    assert not model.fmi3InstantiateScheduledExecution(*arguments)
    assert any("eventModeUsed must be false" in m for m in messages)
    assert any("wrong instantiationToken {wrong}" in m for m in messages)
    assert any("instanceName must be a non-empty string" in m for m in messages)


FUZZ = textwrap.dedent(
    """
    import ctypes, math, random, sys
    import fmpy
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    directory, kind, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3])
    description = fmpy.read_model_description(directory)
    vrs = [v.valueReference for v in description.modelVariables] + [0, 999, 2**32 - 1]
    nasty = [math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324, 1e308, -1.0, 0.5, 1e-9]
    n = description.numberOfContinuousStates
    cls = FMU3Slave if kind == "CoSimulation" else FMU3Model
    messages, succeeded = [], []
    log = lambda environment, status, category, message: messages.append((status, message))
    random.seed(int(sys.argv[4]))
    def x():
        return (ctypes.c_double * n)(*[random.choice(nasty) for _ in range(n)])
    calls = [
        lambda f: f.enterInitializationMode(tolerance=random.choice([None, *nasty]),
                                            startTime=random.choice(nasty)),
        lambda f: f.exitInitializationMode(),
        lambda f: f.setFloat64([random.choice(vrs)], [random.choice(nasty)]),
        lambda f: f.getFloat64([random.choice(vrs)]),
        lambda f: f.setInt32([random.choice(vrs)], [random.choice([-1, 0, 1, 2, 3, 2**31 - 1])]),
        lambda f: f.getInt32([random.choice(vrs)]),
        lambda f: f.terminate(),
        lambda f: f.reset(),
        lambda f: f.reset(),
        lambda f: f.setFMUState(f.getFMUState()),
        lambda f: f.getDirectionalDerivative([random.choice(vrs)], [random.choice(vrs)],
                                             [random.choice(nasty)]),
        lambda f: f.fmi3EnterEventMode(f.component),
        lambda f: f.updateDiscreteStates(),
        lambda f: f.fmi3EnterContinuousTimeMode(f.component),
        lambda f: f.fmi3SetTime(f.component, random.choice(nasty)),
        lambda f: f.fmi3SetContinuousStates(f.component, x(), random.choice([n, n + 1, 0])),
        lambda f: f.fmi3GetContinuousStateDerivatives(f.component, x(), n),
        lambda f: f.fmi3DoStep(f.component, random.choice([0.0, *nasty]),
                               random.choice([0.01, *nasty]), True, *[ctypes.byref(ctypes.c_bool())
                               for _ in range(3)], ctypes.byref(ctypes.c_double())),
    ]
    for _ in range(rounds):
        fmu = cls(guid=description.guid, unzipDirectory=directory,
                  modelIdentifier=description.coSimulation.modelIdentifier, instanceName="fuzz")
        fmu.instantiate(logMessage=log)
        if random.random() < 0.7:  # most rounds start legally, to reach the later phases
            fmu.enterInitializationMode(startTime=0.0)
            fmu.exitInitializationMode()
            if kind == "ModelExchange":
                fmu.updateDiscreteStates()
                fmu.fmi3EnterContinuousTimeMode(fmu.component)
        for _ in range(25):
            before = len(messages)
            try:
                result = random.choice(calls)(fmu)
            except FMICallException as failure:
                assert failure.status in (2, 3), failure.status
                assert any(s == failure.status for s, _ in messages[before:]), "silent failure"
                continue
            except Exception:  # FMPy's own checks before the call (e.g. a wrong count)
                continue
            succeeded.append(1)
            if isinstance(result, list):
                assert all(math.isfinite(v) for v in result), result
        fmu.freeInstance()
    assert len(succeeded) > rounds, "hardly a call succeeded: the sequences test little"
    print("ok")
    """
)


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_random_call_sequences_never_crash(oscillator3: Path, fmi_type: str) -> None:
    """Random legal and illegal calls with hostile values: a failure is Discard or Error with
    a message, what comes back otherwise is finite, and the process never crashes."""
    directory = fmpy.extract(str(oscillator3))
    for seed in (1, 2):
        completed = subprocess.run(
            [sys.executable, "-c", FUZZ, directory, fmi_type, "40", str(seed)],
            capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert completed.returncode == 0, (completed.returncode, completed.stderr[-3000:])
        assert completed.stdout.strip() == "ok"


# -- sources ------------------------------------------------------------------------


@pytest.mark.slow
def test_sources_rebuild_from_the_build_description(fmu_cache_dir: Path, tmp_path: Path) -> None:
    """A compile driven by buildDescription.xml alone, and FMPy's CMake build from it."""
    path = build_fmu(decay_model(name="decay3"), cache_dir=fmu_cache_dir, fmi_version=3)
    for label in ("parsed", "fmpy"):
        directory = Path(fmpy.extract(str(path), unzipdir=str(tmp_path / label)))
        binary = (
            directory / "binaries" / fmpy.platform_tuple / f"decay3{fmpy.sharedLibraryExtension}"
        )
        binary.unlink()
        if label == "fmpy":
            build_platform_binary(directory, cmake_options={"CMAKE_C_STANDARD_LIBRARIES": "-lm"})
        else:
            root = ET.parse(directory / "sources" / "buildDescription.xml").getroot()
            file_set = root.find("BuildConfiguration/SourceFileSet")
            assert file_set.get("language") == "C99"
            files = [
                str(directory / "sources" / f.get("name")) for f in file_set.findall("SourceFile")
            ]
            libraries = [
                f"-l{lib.get('name')}" for lib in root.findall("BuildConfiguration/Library")
            ]
            subprocess.run([*find_c_compiler(), *COMPILE_FLAGS, *LINK_FLAGS,
                            f"-I{fmi_headers_dir()}", f"-I{directory / 'sources'}", *files,
                            "-o", str(binary), *libraries], check=True)  # fmt: skip
        symbols = subprocess.run(["nm", "-D", "--defined-only", str(binary)],
                                 capture_output=True, text=True, check=True).stdout  # fmt: skip
        exported = [line.split()[-1] for line in symbols.splitlines() if line.strip()]
        assert len(exported) == FMI3_FUNCTIONS and all(n.startswith("fmi3") for n in exported)
        result = simulate(directory, stop_time=1.0)
        np.testing.assert_allclose(result["x"], np.exp(-0.5 * result["time"]), atol=1e-6)
