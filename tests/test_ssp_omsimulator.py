"""The optional OMSimulator annotation of ``write_ssp``, checked against what OMSimulator's
SSP import reads (it cannot be installed here).

OMSimulator parses with pugixml, without namespace processing: it looks elements up by
their prefixed names. The lookups below follow its source (OpenModelica/OMSimulator,
src/OMSimulatorLib): ``ssd/Tags.cpp`` (the names), ``Model.cpp`` ``getSystemType`` (a
System's first ``ssc:Annotation`` under ``ssd:Annotations``, of type ``org.openmodelica``,
holding ``oms:Annotations/oms:SimulationInformation``; without it the system has no type
and the import fails), ``SystemWC.cpp`` ``importFromSSD_SimulationInformation``
(``oms:FixedStepMaster`` with ``description`` a master of ``setSolverMethod``,
``stepSize``, ``relativeTolerance``) and ``ComponentFMUCS.cpp`` (``getValidCref``: a
component-level binding's name loses a leading ``<component>.``; system-level names
``<component>.<variable>`` are set as ``<variable>`` on that component, after and over
the component-level ones).
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from xml.dom import minidom

import fmpy
import pytest

from fmubeam.studies import spacecraft
from fmubeam.studies.cosim import read_ssp, write_ssp
from fmubeam.studies.cosim.editing import binding_mismatches, set_start_values

OMS_MASTERS = ("oms-ma", "oms-mav", "oms-mav2")  # SystemWC::setSolverMethod
SYSTEM_CHILDREN = {  # System::importFromSnapshot; anything else is "wrong xml schema"
    "ssd:ParameterBindings",
    "ssd:Elements",
    "ssd:Connections",
    "ssd:Connectors",
    "ssd:ElementGeometry",
    "ssd:Annotations",
}


@pytest.fixture(scope="module")
def spinup(fmu_cache_dir, tmp_path_factory) -> tuple[Path, Path]:
    units = spacecraft.build_units(appendages=1, cache_dir=fmu_cache_dir)
    system = spacecraft.spinup_system(units, 1.0, 0.1, 0.01)
    folder = tmp_path_factory.mktemp("oms")
    plain = write_ssp(system, folder / "plain.ssp")
    return plain, write_ssp(system, folder / "oms.ssp", annotations=("omsimulator",))


def child(node: minidom.Element, name: str) -> minidom.Element | None:
    """pugixml's ``child(name)``: the first child element of that (prefixed) name."""
    return next((c for c in node.childNodes if getattr(c, "tagName", None) == name), None)


def elements(node: minidom.Element) -> list[minidom.Element]:
    return [c for c in node.childNodes if c.nodeType == c.ELEMENT_NODE]


def xml(archive: zipfile.ZipFile, member: str) -> minidom.Element:
    return minidom.parseString(archive.read(member)).documentElement  # well-formed, or raises


def real_values(parameter_set: minidom.Element) -> dict[str, float]:
    parameters = child(parameter_set, "ssv:Parameters")
    return {
        p.getAttribute("name"): float(child(p, "ssv:Real").getAttribute("value"))
        for p in elements(parameters)
    }


def omsimulator_system_type(system: minidom.Element) -> minidom.Element | None:
    """The FixedStepMaster OMSimulator's import finds for a System, as its source does."""
    annotation = child(child(system, "ssd:Annotations") or system, "ssc:Annotation")
    if annotation is None or annotation.getAttribute("type") != "org.openmodelica":
        return None
    information = child(child(annotation, "oms:Annotations"), "oms:SimulationInformation")
    return child(information, "oms:FixedStepMaster")


def test_the_omsimulator_annotation_is_what_its_import_reads(spinup):
    plain, oms = spinup
    with zipfile.ZipFile(plain) as archive:
        assert (
            omsimulator_system_type(child(xml(archive, "SystemStructure.ssd"), "ssd:System"))
            is None
        )
    with zipfile.ZipFile(oms) as archive:
        root = xml(archive, "SystemStructure.ssd")
        assert root.getAttribute("version") == "1.0"  # its import reads 1.0 and 2.0
        assert root.getAttribute("xmlns:oms")  # the prefix is declared: namespace-valid XML
        system = child(root, "ssd:System")
        assert {e.tagName for e in elements(system)} <= SYSTEM_CHILDREN
        master = omsimulator_system_type(system)
        assert master is not None
        assert master.getAttribute("description") in OMS_MASTERS
        loaded = read_ssp(oms)
        assert float(master.getAttribute("stepSize")) == loaded.explicit_step_size
        tolerances = [
            float(fmpy.read_model_description(str(u)).defaultExperiment.tolerance)
            for u in loaded.units.values()
        ]
        assert float(master.getAttribute("relativeTolerance")) == min(tolerances)


def omsimulator_applies(path: Path) -> dict[str, dict[str, float]]:
    """Per component, what OMSimulator sets on its unit: the component-level bindings'
    names through ``getValidCref`` (a leading ``<component>.`` dropped), stopping at the
    first that names no variable (``setResourcesHelper1``), then the system-level ones
    whose head is the component, by their tail (``setResourcesHelper2``)."""
    system = read_ssp(path)
    variables = {
        unit: {v.name for v in fmpy.read_model_description(str(fmu)).modelVariables}
        for unit, fmu in system.units.items()
    }
    applied: dict[str, dict[str, float]] = {unit: {} for unit in system.units}
    with zipfile.ZipFile(path) as archive:
        ssd_system = child(xml(archive, "SystemStructure.ssd"), "ssd:System")
        for component in elements(child(ssd_system, "ssd:Elements")):
            unit, holder = component.getAttribute("name"), child(component, "ssd:ParameterBindings")
            member = holder and child(holder, "ssd:ParameterBinding").getAttribute("source")
            for name, value in sorted(real_values(xml(archive, member)).items()) if member else []:
                head, _, tail = name.partition(".")
                cref = tail if tail and head == unit else name
                if cref not in variables[unit]:
                    break
                applied[unit][cref] = value
        holder = child(ssd_system, "ssd:ParameterBindings")
        member = holder and child(holder, "ssd:ParameterBinding").getAttribute("source")
        for name, value in real_values(xml(archive, member)).items() if member else []:
            head, _, tail = name.partition(".")
            assert tail in variables[head], name
            applied[head][tail] = value
    return applied


def test_ssp_set_and_validate_keep_the_system_level_binding_in_step(spinup, tmp_path):
    plain, oms = spinup
    path = tmp_path / "edited.ssp"
    path.write_bytes(oms.read_bytes())
    bound = {"bus": {"torque.external": 1.0}}  # spinup_system(units, 1.0, ...)'s torque
    assert omsimulator_applies(path) == {"bus": bound["bus"], "appendage_a": {}}
    assert binding_mismatches(path) == []
    set_start_values(path, {"bus.bus.J": 500.0, "bus.torque.external": 25.0})
    assert binding_mismatches(path) == []
    assert omsimulator_applies(path)["bus"] == {"bus.J": 500.0, "torque.external": 25.0}
    # without the system-level binding the bus's ``bus.J`` (component-level, losing its
    # head ``bus``) names no variable there, and OMSimulator sets nothing after it
    plain_copy = tmp_path / "plain.ssp"
    plain_copy.write_bytes(plain.read_bytes())
    set_start_values(plain_copy, {"bus.bus.J": 500.0})
    assert omsimulator_applies(plain_copy)["bus"] == {}
    with zipfile.ZipFile(path) as archive:
        ssd_system = child(xml(archive, "SystemStructure.ssd"), "ssd:System")
        binding = child(child(ssd_system, "ssd:ParameterBindings"), "ssd:ParameterBinding")
        member = binding.getAttribute("source")
        members = {i.filename: archive.read(i) for i in archive.infolist()}
    members[member] = members[member].replace(b'value="25.0"', b'value="30.0"')
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    (message,) = binding_mismatches(path)
    assert message.startswith(f"bus.torque.external: bound to 30.0 in {member}")


def test_an_unknown_annotation_is_refused_naming_the_allowed_ones(spinup, tmp_path):
    plain, _ = spinup
    system = read_ssp(plain)
    with pytest.raises(ValueError, match="unknown SSP annotation 'fmi-x'; allowed: omsimulator"):
        write_ssp(system, tmp_path / "x.ssp", annotations=("fmi-x",))


@pytest.mark.slow  # builds the spin-up's units in the command's own cache
def test_cosim_writes_the_annotation_when_asked(tmp_path):
    from fmubeam.cli import EXIT_OK, main

    assert main(["cosim", "spinup", "--stop-time", "0.02", "--annotations", "omsimulator",
                 "-o", str(tmp_path)]) == EXIT_OK  # fmt: skip
    with zipfile.ZipFile(tmp_path / "spinup.ssp") as archive:
        system = child(xml(archive, "SystemStructure.ssd"), "ssd:System")
    assert omsimulator_system_type(system) is not None
