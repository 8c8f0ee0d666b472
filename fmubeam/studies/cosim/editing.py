"""Edit an SSP file's start values consistently, and check that its bindings agree.

An SSP file from :func:`~.ssp.write_ssp` carries each start value twice: in the
component-level binding (``resources/<unit>.ssv``, what libcosim and OMSimulator apply;
a file written for OMSimulator repeats them in a system-level binding) and in the unit
copy (``resources/<unit>.fmu``: its start attributes and ``resources/start_values.txt``,
what a master that applies no binding, FMPy's ``simulate_ssp`` or ecos, starts from).
An edit of one alone reaches only some masters:

- :func:`set_start_values` edits both (``fmubeam ssp set system.ssp bus.bus.J=500``);
- :func:`binding_mismatches` lists every binding whose value differs from the value the
  unit would start with where no binding is applied (``fmubeam validate system.ssp``).

A value is named ``<component>.<variable>`` with the component's own variable name
(``bus.bus.J``: variable ``bus.J`` of component ``bus``).
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from fmubeam.fmu.files import atomic_file
from fmubeam.fmu.start_values import StartValuesError, read_start_values, with_start_values
from fmubeam.studies.cosim.ssp import (
    BINDABLE,
    SSD_NAMESPACES,
    SSPError,
    parameter_file,
    parameter_set_element,
    qualified,
)

SSD = "SystemStructure.ssd"


@dataclass(frozen=True)
class _Component:
    name: str
    source: str  # archive member of its unit
    bindings: tuple[str, ...]  # archive members of its component-level parameter sets


def _components(path: Path, archive: zipfile.ZipFile) -> tuple[ET.Element, dict[str, _Component]]:
    try:
        root = ET.fromstring(archive.read(SSD))
    except (KeyError, ET.ParseError) as error:
        raise SSPError(f"{path}: cannot read {SSD}: {error}") from None
    found = {}
    for element in root.iterfind("ssd:System/ssd:Elements/ssd:Component", SSD_NAMESPACES):
        sources = tuple(
            b.get("source")
            for b in element.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", SSD_NAMESPACES)
            if b.get("source")
        )
        name = element.get("name", "")
        found[name] = _Component(name, element.get("source", ""), sources)
    return root, found


def _bound_values(data: bytes) -> dict[str, float]:
    """The Real values of a parameter set (an ``.ssv`` file)."""
    values = {}
    for parameter in ET.fromstring(data).iterfind("ssv:Parameters/ssv:Parameter", SSD_NAMESPACES):
        real = parameter.find("ssv:Real", SSD_NAMESPACES)
        if real is not None and parameter.get("name"):
            values[parameter.get("name")] = float(real.get("value"))
    return values


def _unit_start_values(unit: Path) -> tuple[dict[str, float], dict[str, str]]:
    """The values a unit starts from with nothing set (its start-values file over its
    start attributes) and each variable's causality."""
    with zipfile.ZipFile(unit) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    starts, causality = {}, {}
    for variable in root.iter("ScalarVariable"):
        name = variable.get("name")
        causality[name] = variable.get("causality", "local")
        for typed in variable:
            if typed.get("start") is not None and typed.tag in ("Real", "Integer"):
                starts[name] = float(typed.get("start"))
    for variable in root.find("ModelVariables") if root.get("fmiVersion", "")[:1] == "3" else []:
        causality[variable.get("name")] = variable.get("causality", "local")
        if variable.get("start") is not None and variable.find("Dimension") is None:
            with contextlib.suppress(ValueError):  # a string or boolean start
                starts[variable.get("name")] = float(variable.get("start"))
    starts.update(read_start_values(unit))
    return starts, causality


def _system_bindings(root: ET.Element) -> tuple[str, ...]:
    """The archive members of the system-level parameter sets (names
    ``<component>.<variable>``; written for OMSimulator)."""
    found = root.iterfind("ssd:System/ssd:ParameterBindings/ssd:ParameterBinding", SSD_NAMESPACES)
    return tuple(b.get("source") for b in found if b.get("source"))


def binding_mismatches(path: str | os.PathLike) -> list[str]:
    """Every binding (component- or system-level) whose value differs from the value its
    unit copy starts with (what a master that applies no binding runs with), one message
    each."""
    path = Path(path)
    messages = []
    with zipfile.ZipFile(path) as archive, tempfile.TemporaryDirectory() as scratch:
        root, components = _components(path, archive)
        bound = []  # (component, variable, value, member)
        for component in components.values():
            for member in component.bindings:
                values = _bound_values(archive.read(member))
                bound += [(component.name, v, x, member) for v, x in values.items()]
        for member in _system_bindings(root):
            for name, value in _bound_values(archive.read(member)).items():
                bound.append((*_split(name, components, path), value, member))
        starts: dict[str, dict[str, float]] = {}
        for name, variable, value, member in bound:
            if name not in starts:
                unit = Path(scratch) / f"{name}.fmu"
                unit.write_bytes(archive.read(components[name].source))
                starts[name] = _unit_start_values(unit)[0]
            carried = starts[name].get(variable)
            if carried is None or not math.isclose(carried, value, rel_tol=1e-15):
                messages.append(
                    f"{name}.{variable}: bound to {value!r} in {member}, but the unit "
                    f"{components[name].source} starts from {carried!r}: masters that apply "
                    "bindings (libcosim, OMSimulator) and those that do not (FMPy's "
                    "simulate_ssp, ecos) run different systems; fix it with "
                    f"`fmubeam ssp set {path.name} {name}.{variable}=VALUE`"
                )
    return messages


def _split(name: str, components: Mapping[str, _Component], path: Path) -> tuple[str, str]:
    """``<component>.<variable>`` → (component, variable): the longest component name."""
    matches = [c for c in components if name.startswith(c + ".")]
    if not matches:
        raise SSPError(
            f"{path}: {name!r} names no component; write <component>.<variable> with one of "
            f"{', '.join(components)}"
        )
    component = max(matches, key=len)
    return component, name[len(component) + 1 :]


def set_start_values(path: str | os.PathLike, values: Mapping[str, float]) -> Path:
    """Set start values of an SSP file's components in the unit copies and, for parameters
    and inputs, in their component-level bindings (created where missing); rewrites the
    file in place. ``values`` maps ``<component>.<variable>`` to a number."""
    path = Path(path)
    for prefix, uri in SSD_NAMESPACES.items():
        ET.register_namespace(prefix, uri)
    with zipfile.ZipFile(path) as archive:
        root, components = _components(path, archive)
        by_component: dict[str, dict[str, float]] = {}
        for name, value in values.items():
            component, variable = _split(name, components, path)
            by_component.setdefault(component, {})[variable] = float(value)
        members = {info.filename: archive.read(info) for info in archive.infolist()}
    with tempfile.TemporaryDirectory() as scratch:
        for name, edits in by_component.items():
            component = components[name]
            unit, edited = Path(scratch) / f"{name}.fmu", Path(scratch) / f"{name}.edited.fmu"
            unit.write_bytes(members[component.source])
            _, causality = _unit_start_values(unit)
            unknown = [v for v in edits if v not in causality]
            if unknown:
                raise SSPError(
                    f"{path}: component {name} has no variable {', '.join(unknown)}"
                    + _hint(unknown, causality)
                )
            try:
                with_start_values(unit, edits, edited)
            except StartValuesError as error:
                raise SSPError(f"{path}: component {name}: {error}") from None
            members[component.source] = edited.read_bytes()
            bindable = {v: x for v, x in edits.items() if causality[v] in BINDABLE}
            if bindable:
                _bind(root, members, component, bindable)
                for member in _system_bindings(root):  # OMSimulator's copy of the bindings
                    system_bound = _bound_values(members[member])
                    system_bound.update({f"{name}.{v}": x for v, x in bindable.items()})
                    members[member] = ET.tostring(
                        parameter_set_element(
                            root.get("name", "system") + " start values", system_bound
                        ),
                        encoding="UTF-8",
                        xml_declaration=True,
                    )
    members["SystemStructure.ssd"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    with (
        atomic_file(path, prefix=".ssp-") as temporary,
        zipfile.ZipFile(temporary, "w", zipfile.ZIP_DEFLATED) as archive,
    ):
        for member, data in members.items():
            archive.writestr(member, data)
    return path


def _hint(unknown: list[str], causality: Mapping[str, str]) -> str:
    close = [n for n in causality if any(n.endswith("." + u) or u.endswith(n) for u in unknown)]
    return f" (did you mean {', '.join(close)}?)" if close else ""


def _bind(root: ET.Element, members: dict, component: _Component, values: dict) -> None:
    """Put ``values`` into the component's first binding file (a new one if it has none)."""
    if component.bindings:
        member = component.bindings[0]
        bound = _bound_values(members[member])
    else:
        member, bound = parameter_file(component.name), {}
        for element in root.iterfind("ssd:System/ssd:Elements/ssd:Component", SSD_NAMESPACES):
            if element.get("name") == component.name:
                holder = ET.SubElement(element, qualified("ssd", "ParameterBindings"))
                ET.SubElement(holder, qualified("ssd", "ParameterBinding"), source=member)
    bound.update(values)
    members[member] = ET.tostring(
        parameter_set_element(f"{component.name} start values", bound),
        encoding="UTF-8",
        xml_declaration=True,
    )
