"""SSP files: a :class:`~fmubeam.studies.cosim.system.System` written and read as SSP 1.0.

``SystemStructure.ssd`` holds the units (in ``resources/``) and connections, and the
DefaultExperiment two annotations: fmubeam's master settings and the fixed-step algorithm
of the Open Simulation Platform (libcosim). A system's start values reach the units three
ways, all carrying the same numbers, so that the file runs as written in any importer:

- baked into each unit copy (``resources/<unit>.fmu``): its modelDescription start
  attributes and ``resources/start_values.txt``, which the unit reads at instantiation
  (:mod:`fmubeam.fmu.start_values`); importers that apply no parameter bindings
  (``fmpy.ssp.simulate_ssp``) get them there;
- the parameters and inputs among them in a component-level ParameterBinding
  (``resources/<unit>.ssv``, names as the unit's variables): libcosim applies those, and
  only those (it ignores system-level bindings and variables of other causalities);
- :func:`read_ssp` reports the baked values with the bindings on top.

A file from someone else is read without writing anything outside its unpack folder, with
every member size-limited and every malformed entry a named :class:`SSPError`. An SSP
carries native code (the units' shared libraries): read one only from a source you trust.
"""

from __future__ import annotations

import math
import os
import shutil
import stat
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy

from fmubeam.fmu.files import atomic_file
from fmubeam.fmu.start_values import (
    StartValuesError,
    carries_start_values,
    read_start_values,
    with_start_values,
)
from fmubeam.studies.cosim.system import Connection, System

SSD_NAMESPACES = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}


MASTER_ANNOTATION = "org.fmubeam.cosim"
OSP_ANNOTATION = "com.opensimulationplatform"
OSP_NAMESPACE = "http://opensimulationplatform.com/SSP/OSPAnnotations"
BINDABLE = ("parameter", "input")  # the causalities libcosim applies a binding to
# OMSimulator's vendor annotation; its importer matches prefixed names (pugixml, no
# namespace processing), so the prefix must be ``oms`` and the SSP ones ssd, ssc, ssv.
OMSIMULATOR_ANNOTATION = "org.openmodelica"
OMS_NAMESPACE = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
SYSTEM_PARAMETER_FILE = "resources/system-bindings.ssv"  # system-level, for OMSimulator
ANNOTATIONS = ("omsimulator",)  # the optional tool-specific annotations write_ssp writes


def qualified(prefix: str, tag: str) -> str:
    """``tag`` in the SSP namespace ``prefix`` (ssd, ssc, ssv), as ElementTree spells it."""
    return f"{{{SSD_NAMESPACES[prefix]}}}{tag}"


def _connectors(system: System) -> dict[str, list[tuple[str, str]]]:
    """Per unit, the (variable, kind) of every connected variable, in a stable order."""
    found: dict[str, dict[str, str]] = {name: {} for name in system.units}
    for c in system.connections:
        found[c.source][c.source_variable] = "output"
        found[c.target][c.target_variable] = "input"
    return {unit: sorted(variables.items()) for unit, variables in found.items()}


def parameter_file(unit: str) -> str:
    """The archive member of a unit's component-level parameter set."""
    return f"resources/{unit}.ssv"


def parameter_set_element(name: str, values: dict[str, float]) -> ET.Element:
    """An SSV ParameterSet named ``name`` giving each variable its Real value."""
    parameter_set = ET.Element(qualified("ssv", "ParameterSet"), version="1.0", name=name)
    parameters = ET.SubElement(parameter_set, qualified("ssv", "Parameters"))
    for variable, value in values.items():
        parameter = ET.SubElement(parameters, qualified("ssv", "Parameter"), name=variable)
        ET.SubElement(parameter, qualified("ssv", "Real"), value=repr(float(value)))
    return parameter_set


def _bindable(fmu: Path, values: dict[str, float]) -> dict[str, float]:
    """The start values of parameters and inputs (what a parameter binding may set)."""
    causality = {v.name: v.causality for v in fmpy.read_model_description(str(fmu)).modelVariables}
    return {name: value for name, value in values.items() if causality.get(name) in BINDABLE}


def _check_bindable(unit: str, fmu: Path, values: dict[str, float]) -> None:
    """A unit that does not read carried start values takes only bindings: refuse the rest."""
    other = sorted(set(values) - set(_bindable(fmu, values)))
    if other:
        raise ValueError(
            f"unit {unit!r} ({fmu.name}) is not an fmubeam unit, so its start values go in "
            f"as parameter bindings, which apply to parameters and inputs only; "
            f"{', '.join(other)} are neither (or not variables of it)"
        )


def _omsimulator_annotation(system: System, tolerance: float) -> ET.Element:
    """OMSimulator's system annotation: a weakly coupled system (its fixed-step master
    ``oms-ma``) at the Jacobi step, with the units' tolerance (it hands its own, 1e-4, to
    every unit's setup otherwise). Its importer refuses a system without one."""
    annotations = ET.Element(qualified("ssd", "Annotations"))
    annotation = ET.SubElement(
        annotations, qualified("ssc", "Annotation"), type=OMSIMULATOR_ANNOTATION
    )
    oms = ET.SubElement(annotation, f"{{{OMS_NAMESPACE}}}Annotations")
    information = ET.SubElement(oms, f"{{{OMS_NAMESPACE}}}SimulationInformation")
    ET.SubElement(
        information,
        f"{{{OMS_NAMESPACE}}}FixedStepMaster",
        description="oms-ma",
        stepSize=repr(system.explicit_step_size or system.step_size),
        relativeTolerance=repr(tolerance),
    )
    return annotations


def _tolerance(units: list[Path]) -> float:
    """The smallest tolerance the units' DefaultExperiments state (1e-4 if none does)."""
    stated = []
    for unit in units:
        experiment = fmpy.read_model_description(str(unit)).defaultExperiment
        if experiment is not None and experiment.tolerance is not None:
            stated.append(float(experiment.tolerance))
    return min(stated, default=1e-4)


def write_ssp(system: System, path: str | os.PathLike, annotations: tuple[str, ...] = ()) -> Path:
    """Write ``system`` as an SSP 1.0 file that other tools run as written.

    Each fmubeam unit with start values goes in as a copy that carries them (start
    attributes and a file its binary reads); their parameters and inputs are also bound to
    the component in ``resources/<unit>.ssv``. A unit of another tool goes in as it is,
    its parameters' and inputs' start values as bindings only (from its
    modelDescription; other start values are refused). Only connected variables appear
    as connectors (fmpy.ssp sets every listed input from a connection). The
    DefaultExperiment carries fmubeam's master settings and libcosim's fixed-step
    algorithm with ``system.explicit_step_size``
    (the step an explicit, Jacobi master needs; ``step_size`` if not given).

    ``annotations`` adds tool-specific parts, off by default: ``"omsimulator"`` writes
    OMSimulator's system annotation (its importer refuses a file without one) and a
    system-level binding of the same values named ``<component>.<variable>``, the only
    names OMSimulator applies to a variable that starts with its component's name.
    """
    unknown = sorted(set(annotations) - set(ANNOTATIONS))
    if unknown:
        raise ValueError(
            f"unknown SSP annotation {', '.join(map(repr, unknown))}; "
            f"allowed: {', '.join(ANNOTATIONS)}"
        )
    for prefix, uri in SSD_NAMESPACES.items():
        ET.register_namespace(prefix, uri)
    ET.register_namespace("fmubeam", "urn:fmubeam:cosim")
    ET.register_namespace("osp", OSP_NAMESPACE)
    ET.register_namespace("oms", OMS_NAMESPACE)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".ssp-units-", dir=path.parent))
    try:
        resources: dict[str, Path | bytes] = {}
        root = ET.Element(
            qualified("ssd", "SystemStructureDescription"), version="1.0", name=system.name
        )
        if system.description:
            root.set("description", system.description)
        ssd_system = ET.SubElement(root, qualified("ssd", "System"), name=system.name)
        elements = ET.SubElement(ssd_system, qualified("ssd", "Elements"))
        connectors_of = _connectors(system)
        system_bound: dict[str, float] = {}  # <component>.<variable>, for OMSimulator
        units: list[Path] = []
        for unit, fmu_path in system.units.items():
            resource = f"resources/{unit}.fmu"
            values = dict(system.start_values.get(unit, {}))
            if values and carries_start_values(fmu_path):
                fmu_path = with_start_values(fmu_path, values, staging / f"{unit}.fmu")
            elif values:  # another tool's unit: its parameters and inputs as bindings only
                _check_bindable(unit, fmu_path, values)
            resources[resource] = fmu_path
            units.append(fmu_path)
            component = ET.SubElement(
                elements,
                qualified("ssd", "Component"),
                name=unit,
                type="application/x-fmu-sharedlibrary",
                source=resource,
            )
            if connectors_of[unit]:
                holder = ET.SubElement(component, qualified("ssd", "Connectors"))
                for variable, kind in connectors_of[unit]:
                    connector = ET.SubElement(
                        holder, qualified("ssd", "Connector"), name=variable, kind=kind
                    )
                    ET.SubElement(connector, qualified("ssc", "Real"))
            bound = _bindable(fmu_path, values)
            system_bound.update({f"{unit}.{name}": value for name, value in bound.items()})
            if bound:
                bindings = ET.SubElement(component, qualified("ssd", "ParameterBindings"))
                ET.SubElement(
                    bindings, qualified("ssd", "ParameterBinding"), source=parameter_file(unit)
                )
                resources[parameter_file(unit)] = ET.tostring(
                    parameter_set_element(f"{unit} start values", bound),
                    encoding="UTF-8",
                    xml_declaration=True,
                )
        if system.connections:
            holder = ET.SubElement(ssd_system, qualified("ssd", "Connections"))
            for c in system.connections:
                ET.SubElement(
                    holder,
                    qualified("ssd", "Connection"),
                    startElement=c.source,
                    startConnector=c.source_variable,
                    endElement=c.target,
                    endConnector=c.target_variable,
                )
        if "omsimulator" in annotations:
            if system_bound:  # before Elements, as SSP 1.0 orders a System's children
                holder = ET.Element(qualified("ssd", "ParameterBindings"))
                ET.SubElement(
                    holder, qualified("ssd", "ParameterBinding"), source=SYSTEM_PARAMETER_FILE
                )
                ssd_system.insert(0, holder)
                resources[SYSTEM_PARAMETER_FILE] = ET.tostring(
                    parameter_set_element(f"{system.name} start values", system_bound),
                    encoding="UTF-8",
                    xml_declaration=True,
                )
            ssd_system.append(_omsimulator_annotation(system, _tolerance(units)))
        experiment = ET.SubElement(
            root,
            qualified("ssd", "DefaultExperiment"),
            startTime="0",
            stopTime=repr(system.stop_time),
        )
        annotations = ET.SubElement(experiment, qualified("ssd", "Annotations"))
        annotation = ET.SubElement(
            annotations, qualified("ssc", "Annotation"), type=MASTER_ANNOTATION
        )
        ET.SubElement(
            annotation,
            "{urn:fmubeam:cosim}Master",
            stepSize=repr(system.step_size),
            method=system.method,
            extrapolation=system.extrapolation,
        )
        osp = ET.SubElement(annotations, qualified("ssc", "Annotation"), type=OSP_ANNOTATION)
        algorithm = ET.SubElement(osp, f"{{{OSP_NAMESPACE}}}Algorithm")
        ET.SubElement(
            algorithm,
            f"{{{OSP_NAMESPACE}}}FixedStepAlgorithm",
            baseStepSize=repr(system.explicit_step_size or system.step_size),
        )
        with (
            atomic_file(path, prefix=".ssp-") as temporary,
            zipfile.ZipFile(temporary, "w", zipfile.ZIP_DEFLATED) as archive,
        ):
            archive.writestr(
                "SystemStructure.ssd", ET.tostring(root, encoding="UTF-8", xml_declaration=True)
            )
            for resource, content in resources.items():
                if isinstance(content, bytes):
                    archive.writestr(resource, content)
                else:
                    archive.write(content, resource)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return path


class SSPError(ValueError):
    """An SSP file that cannot be used: the message names the file, the entry and the rule."""


# An SSP carries native code (the units' shared libraries): read one only from a source you
# trust. These limits keep a hostile or broken archive from filling the disk or the memory.
MAX_SSP_MEMBER_BYTES = 256 * 2**20  # a unit of fmubeam is well under 1 MB
MAX_SSP_XML_BYTES = 16 * 2**20
MAX_MACRO_STEPS = 10**9


def _archive_members(path: Path, archive: zipfile.ZipFile) -> dict[str, zipfile.ZipInfo]:
    """The archive's regular members by name; duplicate names and links are refused."""
    members: dict[str, zipfile.ZipInfo] = {}
    for info in archive.infolist():
        if info.filename in members:
            raise SSPError(f"{path}: the archive holds {info.filename!r} twice")
        members[info.filename] = info
    return members


def _member(
    path: Path, members: dict[str, zipfile.ZipInfo], name: str, what: str
) -> zipfile.ZipInfo:
    """The archive member ``name`` if it is a plain relative file name inside the archive."""
    if not name:
        raise SSPError(f"{path}: {what} has no source")
    parts = name.split("/")
    if (
        name.startswith("/")
        or "\\" in name
        or "\0" in name
        or ":" in parts[0]
        or any(part in ("", ".", "..") for part in parts)
    ):
        raise SSPError(
            f"{path}: {what} source {name!r} is not allowed: it must be a relative path inside "
            "the archive, with no '..', no absolute path, no drive and no backslash"
        )
    info = members.get(name)
    if info is None:
        raise SSPError(f"{path}: {what} source {name!r} is not in the archive")
    mode = info.external_attr >> 16
    if info.is_dir() or stat.S_ISLNK(mode) or (stat.S_IFMT(mode) not in (0, stat.S_IFREG)):
        raise SSPError(f"{path}: {what} source {name!r} is not a regular file (a link or folder)")
    return info


def _read_limited(archive: zipfile.ZipFile, info: zipfile.ZipInfo, limit: int, path: Path):
    """Yield the member's bytes in chunks, refusing it once more than ``limit`` bytes came."""
    if info.file_size > limit:
        raise SSPError(
            f"{path}: {info.filename!r} expands to {info.file_size} bytes; at most {limit} allowed"
        )
    count = 0
    with archive.open(info) as stream:
        while chunk := stream.read(2**20):
            count += len(chunk)
            if count > limit:  # the header may lie about the size
                raise SSPError(f"{path}: {info.filename!r} expands beyond {limit} bytes")
            yield chunk


def _read_xml(archive, members, name: str, what: str, path: Path) -> ET.Element:
    info = _member(path, members, name, what)
    data = b"".join(_read_limited(archive, info, MAX_SSP_XML_BYTES, path))
    try:
        return ET.fromstring(data)
    except ET.ParseError as error:
        raise SSPError(f"{path}: {name} is not XML: {error}") from None


def _finite(path: Path, what: str, text: str | None, positive: bool = False) -> float:
    try:
        value = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SSPError(f"{path}: {what} = {text!r}: allowed: a number") from None
    if not math.isfinite(value) or (positive and value <= 0):
        rule = "a finite number > 0" if positive else "a finite number"
        raise SSPError(f"{path}: {what} = {text!r}: allowed: {rule}")
    return value


def read_ssp(path: str | os.PathLike, unpack_dir: str | os.PathLike | None = None) -> System:
    """Read an SSP file written by :func:`write_ssp` (or a plain SSP 1.0 of FMUs).

    The units are unpacked into ``unpack_dir`` (default: a new temporary folder) and
    nowhere else: a component source must be a plain relative name of a regular file in
    the archive. Anything the file gets wrong raises :class:`SSPError` naming it.
    """
    path = Path(path)
    try:
        archive = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as error:
        raise SSPError(f"{path}: cannot read the SSP file: {error}") from None
    with archive:
        members = _archive_members(path, archive)
        root = _read_xml(archive, members, "SystemStructure.ssd", "the system structure", path)
        ssd_system = root.find("ssd:System", SSD_NAMESPACES)
        if ssd_system is None:
            raise SSPError(f"{path}: SystemStructure.ssd has no System")
        components: dict[str, zipfile.ZipInfo] = {}
        for component in ssd_system.findall("ssd:Elements/ssd:Component", SSD_NAMESPACES):
            name = component.get("name")
            if not name:
                raise SSPError(f"{path}: a component has no name")
            if name in components:
                raise SSPError(f"{path}: component {name!r} is defined twice")
            components[name] = _member(
                path, members, component.get("source", ""), f"component {name!r}"
            )
        folder = (
            Path(unpack_dir) if unpack_dir is not None else Path(tempfile.mkdtemp(prefix="ssp-"))
        )
        folder.mkdir(parents=True, exist_ok=True)
        top = folder.resolve()
        units: dict[str, Path] = {}
        for name, info in components.items():
            target = folder / info.filename
            target.parent.mkdir(parents=True, exist_ok=True)
            if not target.parent.resolve().is_relative_to(top) or target.is_symlink():
                raise SSPError(f"{path}: {info.filename!r} would be written outside {folder}")
            with open(target, "wb") as handle:
                for chunk in _read_limited(archive, info, MAX_SSP_MEMBER_BYTES, path):
                    handle.write(chunk)
            units[name] = target
        bound: dict[str, dict[str, float]] = {}
        for element in [
            ssd_system,
            *ssd_system.findall("ssd:Elements/ssd:Component", SSD_NAMESPACES),
        ]:
            for binding in element.findall(
                "ssd:ParameterBindings/ssd:ParameterBinding", SSD_NAMESPACES
            ):
                source = binding.get("source")
                if source:
                    sets = [_read_xml(archive, members, source, "a parameter binding", path)]
                else:
                    source = "inline ParameterValues"
                    sets = binding.findall("ssd:ParameterValues/ssv:ParameterSet", SSD_NAMESPACES)
                for parameter_set in sets:
                    _bind(path, source, parameter_set, element, element is ssd_system, bound)
    connections = []
    for c in ssd_system.findall("ssd:Connections/ssd:Connection", SSD_NAMESPACES):
        ends = [
            c.get(key) for key in ("startElement", "startConnector", "endElement", "endConnector")
        ]
        if not all(ends):
            raise SSPError(f"{path}: a connection lacks its element or connector: {ends}")
        connections.append(Connection(*ends))
    settings: dict[str, object] = {}
    experiment = root.find("ssd:DefaultExperiment", SSD_NAMESPACES)
    if experiment is not None:
        if experiment.get("stopTime") is not None:
            settings["stop_time"] = _finite(
                path, "DefaultExperiment stopTime", experiment.get("stopTime"), positive=True
            )
        master = experiment.find(
            f"ssd:Annotations/ssc:Annotation[@type='{MASTER_ANNOTATION}']/"
            "{urn:fmubeam:cosim}Master",
            SSD_NAMESPACES,
        )
        if master is not None:
            settings["step_size"] = _finite(
                path, "master stepSize", master.get("stepSize"), positive=True
            )
            settings["method"] = master.get("method") or "iterative"
            settings["extrapolation"] = master.get("extrapolation") or "linear"
        fixed_step = experiment.find(
            f"ssd:Annotations/ssc:Annotation[@type='{OSP_ANNOTATION}']/"
            f"{{{OSP_NAMESPACE}}}Algorithm/{{{OSP_NAMESPACE}}}FixedStepAlgorithm",
            SSD_NAMESPACES,
        )
        if fixed_step is not None:
            settings["explicit_step_size"] = _finite(
                path, "osp:FixedStepAlgorithm baseStepSize", fixed_step.get("baseStepSize"), True
            )
    stop_time = float(settings.get("stop_time", System.stop_time))
    step_size = float(settings.get("step_size", System.step_size))
    if stop_time / step_size > MAX_MACRO_STEPS:
        raise SSPError(
            f"{path}: stopTime {stop_time} with step {step_size} is {stop_time / step_size:.3g} "
            f"macro steps; at most {MAX_MACRO_STEPS} allowed"
        )
    # what the units carry, with the bindings on top (as an importer applies them)
    start_values: dict[str, dict[str, float]] = {}
    for unit, fmu in units.items():
        try:
            carried = read_start_values(fmu)
        except zipfile.BadZipFile:
            carried = {}  # not a unit at all: _check_variables says so
        except (StartValuesError, OSError, UnicodeDecodeError) as error:
            raise SSPError(f"{path}: component {unit!r}: {error}") from None
        if carried or unit in bound:
            start_values[unit] = {**carried, **bound.get(unit, {})}
    start_values.update({unit: values for unit, values in bound.items() if unit not in units})
    try:
        system = System(
            name=root.get("name") or path.stem,
            units=units,
            connections=connections,
            start_values=start_values,
            description=root.get("description", ""),
            **settings,
        )
    except ValueError as error:
        raise SSPError(f"{path}: {error}") from None
    _check_variables(path, system)
    return system


def _bind(
    path: Path,
    source: str,
    parameter_set: ET.Element,
    element: ET.Element,
    system_level: bool,
    bound: dict[str, dict[str, float]],
) -> None:
    """Add the Real values of one parameter set to ``bound[unit][variable]``.

    A system-level set names ``<unit>.<variable>``; a component-level set names the
    component's own variables.
    """
    for parameter in parameter_set.findall("ssv:Parameters/ssv:Parameter", SSD_NAMESPACES):
        full_name = parameter.get("name")
        if not full_name:
            raise SSPError(f"{path}: {source}: a parameter has no name")
        real = parameter.find("ssv:Real", SSD_NAMESPACES)
        if real is None:
            continue
        if system_level:
            unit, _, variable = full_name.partition(".")
        else:
            unit, variable = element.get("name"), full_name
        value = _finite(path, f"{source}: {full_name}", real.get("value"))
        bound.setdefault(unit, {})[variable] = value


def _check_variables(path: Path, system: System) -> None:
    """Every connected and started variable exists in its unit, with a fitting causality."""
    variables: dict[str, dict[str, str]] = {}
    for unit, fmu in system.units.items():
        try:
            description = fmpy.read_model_description(str(fmu))
        except Exception as error:  # FMPy raises several kinds for a broken unit
            raise SSPError(f"{path}: component {unit!r} is not a readable FMU: {error}") from None
        variables[unit] = {v.name: v.causality for v in description.modelVariables}
    for c in system.connections:
        for unit, variable, wanted in (
            (c.source, c.source_variable, ("output",)),
            (c.target, c.target_variable, ("input",)),
        ):
            causality = variables[unit].get(variable)
            if causality is None:
                raise SSPError(f"{path}: connection names {unit}.{variable}, which {unit} lacks")
            if causality not in wanted:
                raise SSPError(
                    f"{path}: connection {unit}.{variable} is an {causality}; allowed: {wanted[0]}"
                )
    for unit, values in system.start_values.items():
        unknown = sorted(set(values) - set(variables[unit]))
        if unknown:
            raise SSPError(
                f"{path}: start values for {unit}.{', '.join(unknown)}: {unit} has no such variable"
            )
