"""Start values carried inside a unit copy: the binary and its modelDescription agree, and a
malformed start-values file makes fmi2Instantiate fail with the file and line named."""

from __future__ import annotations

import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

from fmubeam.fmu import build_fmu
from fmubeam.fmu.start_values import (
    START_VALUES_RESOURCE,
    StartValuesError,
    parse_start_values,
    read_start_values,
    with_start_values,
)
from fmubeam.runtime.instance import UnitInstance, UnitLoadError
from fmubeam.runtime.simulate import simulate
from fmubeam.studies import spacecraft


@pytest.fixture(scope="module")
def bus(fmu_cache_dir) -> Path:
    """A one-axis bus: ω(t) = ω₀ + τ t / J is the closed form a start value shows up in."""
    return build_fmu(spacecraft.bus_model(400.0, appendages=1), cache_dir=fmu_cache_dir)


def starts(fmu: Path) -> dict[str, str]:
    description = fmpy.read_model_description(str(fmu))
    return {v.name: v.start for v in description.modelVariables}


def test_a_copy_starts_from_its_values_in_every_importer(bus, tmp_path):
    values = {"torque.external": 4.0, "bus.J": 200.0, "bus.omega": 0.1, "solver.method": 2}
    copy = with_start_values(bus, values, tmp_path / "bus.fmu")
    assert starts(copy)["bus.J"] == "200.0" and starts(copy)["solver.method"] == "2"
    assert starts(bus)["bus.J"] == "400.0"  # the original is untouched
    assert fmpy.validation.validate_fmu(str(copy)) == []
    assert read_start_values(copy) == {k: float(v) for k, v in values.items()}
    # FMPy sets nothing: the binary read the values at fmi2Instantiate
    plain = fmpy.simulate_fmu(str(copy), stop_time=1.0, output_interval=0.5, output=["bus.omega"])
    np.testing.assert_allclose(plain["bus.omega"], 0.1 + 4.0 / 200.0 * plain["time"], rtol=1e-12)
    # fmi2Reset goes back to the carried values, not to the built-in ones
    with UnitInstance(copy) as unit:
        unit.start(0.0)
        unit.step(0.0, 1.0)
        unit.reset()
        unit.start(0.0)
        assert list(unit.get(["bus.J", "bus.omega"])) == [200.0, 0.1]


def test_a_copy_of_a_copy_keeps_the_values_it_does_not_replace(bus, tmp_path):
    first = with_start_values(bus, {"bus.J": 200.0, "torque.external": 1.0}, tmp_path / "a.fmu")
    second = with_start_values(first, {"bus.J": 300.0}, tmp_path / "b.fmu")
    assert read_start_values(second) == {"bus.J": 300.0, "torque.external": 1.0}
    result = simulate(second, stop_time=1.0, output_interval=1.0)
    assert result["bus.omega"][-1] == pytest.approx(1.0 / 300.0, rel=1e-12)


def test_a_folder_with_spaces_and_percent_signs_is_found(bus, tmp_path):
    copy = with_start_values(bus, {"bus.omega": 0.25}, tmp_path / "c.fmu")
    folder = tmp_path / "a folder %41 ü"
    with zipfile.ZipFile(copy) as archive:
        archive.extractall(folder)
    with UnitInstance(folder) as unit:
        unit.start(0.0)
        assert list(unit.get(["bus.omega"])) == [0.25]


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"bus.nothing": 1.0}, "has no variable 'bus.nothing'"),
        ({"bus.alpha": 1.0}, "bus.alpha takes no start value"),
        ({"bus.J": float("nan")}, "is not finite"),
        ({"bus.J": -1.0}, "outside its range"),
        ({"solver.method": 1.5}, "is an Integer"),
    ],
)
def test_values_a_unit_cannot_take_are_refused_before_writing(bus, tmp_path, values, message):
    with pytest.raises(StartValuesError, match=message):
        with_start_values(bus, values, tmp_path / "x.fmu")
    assert not (tmp_path / "x.fmu").exists()


def with_file(fmu: Path, text: str, target: Path) -> Path:
    """A copy of ``fmu`` whose start-values file is ``text`` (written as is)."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(target, "w") as copy:
        for info in source.infolist():
            if info.filename != START_VALUES_RESOURCE:
                copy.writestr(info, source.read(info))
        copy.writestr(START_VALUES_RESOURCE, text)
    return target


@pytest.mark.parametrize(
    ("text", "line", "reason"),
    [
        ("# fine\nbus.J 300\n", 2, "expected 'name = value'"),
        ("bus.J = 300\nbus.X = 1\n", 2, "bus.X is not a state, input, parameter or solver"),
        ("bus.J = nan\n", 1, "the value of bus.J is not a finite number"),
        ("bus.J = 3 kg\n", 1, "unexpected text after the value of bus.J"),
        ("bus.J = -5\n", 1, "bus.J = -5 was refused"),
        ("solver.method = 7\n", 1, "solver.method = 7 was refused"),
        ("solver.method = 1.5\n", 1, "solver.method is an Integer"),
        ("bus.J = " + "1" * 2000 + "\n", 1, "longer than 1022 characters"),
    ],
    ids=["no =", "unknown", "nan", "trailing", "range", "method", "integer", "long"],
)
def test_a_malformed_file_fails_instantiation_naming_file_and_line(
    bus, tmp_path, text, line, reason
):
    broken = with_file(with_start_values(bus, {}, tmp_path / "ok.fmu"), text, tmp_path / "b.fmu")
    with pytest.raises(UnitLoadError) as raised:
        UnitInstance(broken)
    assert f"start_values.txt, line {line}: {reason}" in str(raised.value)


def test_the_python_reader_reads_the_grammar_the_wrapper_reads():
    text = "# comment\n\n  a.b[1] = 2.5\nsolver.method=2\n"
    assert parse_start_values(text, "f") == {"a.b[1]": 2.5, "solver.method": 2.0}
    with pytest.raises(StartValuesError, match="f, line 1: expected 'name = value'"):
        parse_start_values("a b = 1\n", "f")


def test_a_unit_without_the_file_starts_from_its_built_in_values(bus):
    with UnitInstance(bus) as unit:
        unit.start(0.0)
        assert list(unit.get(["bus.J"])) == [400.0]
    assert read_start_values(bus) == {}


@pytest.mark.parametrize("fmi_version", [2, pytest.param(3, marks=pytest.mark.slow)])
def test_a_value_the_importer_sets_wins_over_the_carried_one(fmu_cache_dir, tmp_path, fmi_version):
    """Carried: J = 200, τ = 4, ω₀ = 0.1. The importer sets J = 250 and ω₀ = 0 before
    initialisation, and the input τ = 10 after it: the run follows ω = ω₀ + τ t / J with
    the importer's numbers, for FMI 2.0 and 3.0, also after a reset (which goes back to
    the carried values, which a new start then overrides again)."""
    unit = build_fmu(spacecraft.bus_model(400.0, appendages=1), cache_dir=fmu_cache_dir,
                     fmi_version=fmi_version)  # fmt: skip
    values = {"torque.external": 4.0, "bus.J": 200.0, "bus.omega": 0.1}
    copy = with_start_values(unit, values, tmp_path / "bus.fmu")
    with UnitInstance(copy) as instance:
        for _ in range(2):  # the second time after fmi2Reset / fmi3Reset
            instance.start(0.0, {"bus.J": 250.0, "bus.omega": 0.0})
            assert list(instance.get(["bus.J", "bus.omega"])) == [250.0, 0.0]
            instance.step(0.0, 1.0)  # τ = 4 carried
            assert instance.get(["bus.omega"])[0] == pytest.approx(4.0 / 250.0, rel=1e-12)
            instance.set({"torque.external": 10.0})  # an input after initialisation
            instance.step(1.0, 1.0)
            omega = instance.get(["bus.omega"])[0]
            assert omega == pytest.approx((4.0 + 10.0) / 250.0, rel=1e-12)
            instance.reset()
            instance.start(0.0)
            assert list(instance.get(["bus.J", "bus.omega"])) == [200.0, 0.1]
            instance.reset()
