"""What an FMI 3.0 unit adds to the FMI 2.0 one: array variables, its modelDescription.xml,
buildDescription.xml and the value counts its wrapper (``c/fmi3_unit.c``) reads.

The unit's scalars and value references are those of :func:`fmubeam.fmu.variables.
unit_variables`, the same table the FMI 2.0 unit is written from. FMI 3.0 groups them:
scalars named ``base[1]``, ``base[2]``, ... ``base[n]``, one after the other and no
others, are one array variable ``base`` (the modal coordinates ``q.v``, their rates
``dq.v``, the derivatives ``der(q.v)``, the vector inputs ``hub.omega`` and outputs
``root.force``); every other scalar is a scalar variable. An array variable's value
reference is that of its first element and its values are the elements in order, so the C
core reads and writes element ``i`` at value reference ``vr + i``, the same as in the FMI
2.0 unit.

An array has one value for each attribute. Its elements must agree on unit, min, max and
causality; the nominal of an array is the smallest of its elements' (the unit still reports
each state's own nominal through ``fmi3GetNominalsOfContinuousStates``, which is what
solvers use), and its description is the elements' with the index written as ``i``.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from fmubeam.fmu.codegen import Dependencies, ModelDependencies
from fmubeam.fmu.description import GENERATION_TOOL, append_shared_sections, number
from fmubeam.fmu.variables import UnitVariable
from fmubeam.model.contract import Model

BUILD_DESCRIPTION = "buildDescription.xml"
LANGUAGE = "C99"
# what the element of a derivative or a state is called: base name and index
_ELEMENT = re.compile(r"^(der\()?(.+)\[([0-9]+)\](\))?$")


@dataclass(frozen=True)
class Fmi3Variable:
    """One FMI 3.0 variable: a scalar, or an array of consecutive scalars."""

    name: str
    elements: tuple[UnitVariable, ...]
    array: bool

    @property
    def first(self) -> UnitVariable:
        return self.elements[0]

    @property
    def value_reference(self) -> int:
        return self.first.value_reference

    @property
    def size(self) -> int:
        return len(self.elements)

    @property
    def type(self) -> str:
        return "Float64" if self.first.type == "Real" else "Int32"


def _base_and_index(name: str) -> tuple[str, int] | None:
    """``("q.v", 2)`` for ``q.v[2]``, ``("der(q.v)", 2)`` for ``der(q.v[2])``, else None."""
    match = _ELEMENT.match(name)
    if not match or bool(match.group(1)) != bool(match.group(4)):
        return None
    base = f"der({match.group(2)})" if match.group(1) else match.group(2)
    return base, int(match.group(3))


_SHARED = ("kind", "type", "causality", "variability", "initial", "unit", "min", "max")


def _check_array(name: str, elements: list[UnitVariable]) -> None:
    first = elements[0]
    for element in elements[1:]:
        for attribute in (*_SHARED, "min_exclusive"):
            if getattr(element, attribute) != getattr(first, attribute):
                raise ValueError(
                    f"array variable {name!r}: {element.name} and {first.name} differ in "
                    f"{attribute} ({getattr(element, attribute)!r} against "
                    f"{getattr(first, attribute)!r}); the elements of an FMI 3.0 array share it"
                )


def _arrays(variables: list[UnitVariable]) -> dict[str, int]:
    """The base names whose elements are ``base[1]`` … ``base[n]``, one after the other and
    no others, with the position of ``base[1]``."""
    found: dict[str, list[tuple[int, int]]] = {}
    for position, variable in enumerate(variables):
        parsed = _base_and_index(variable.name)
        if parsed is not None:
            found.setdefault(parsed[0], []).append((position, parsed[1]))
    arrays = {}
    for base, members in found.items():
        first = members[0][0]
        if members == [(first + k, k + 1) for k in range(len(members))]:
            arrays[base] = first
    return arrays


def fmi3_variables(variables: list[UnitVariable]) -> list[Fmi3Variable]:
    """The unit's scalars grouped into FMI 3.0 variables, in value-reference order.

    The elements of a vector that a pruned model keeps only in part (``root.moment[3]``
    alone, of a beam moving in its plane) stay scalar variables with those names, as FMI
    3.0's structured naming allows when no variable ``root.moment`` exists."""
    arrays = _arrays(variables)
    grouped: list[Fmi3Variable] = []
    position = 0
    while position < len(variables):
        variable = variables[position]
        parsed = _base_and_index(variable.name)
        if parsed is None or arrays.get(parsed[0]) != position:
            grouped.append(Fmi3Variable(variable.name, (variable,), array=False))
            position += 1
            continue
        base = parsed[0]
        size = sum(1 for v in variables if (_base_and_index(v.name) or ("",))[0] == base)
        elements = variables[position : position + size]
        _check_array(base, elements)
        grouped.append(Fmi3Variable(base, tuple(elements), array=True))
        position += size
    names = [v.name for v in grouped]
    clash = sorted({n for n in names if names.count(n) > 1})
    if clash:
        raise ValueError(f"FMI 3.0 variable names clash: {clash}")
    return grouped


def value_counts_header(groups: list[Fmi3Variable], scalar_count: int) -> list[str]:
    """C lines: how many values the variable each value reference names has (0 for the
    value reference of an element other than the first, which names no variable)."""
    sizes = [0] * scalar_count
    for group in groups:
        sizes[group.value_reference] = group.size
    body = ", ".join(str(s) for s in sizes)
    return [
        "/* FMI 3.0: values of the variable whose value reference is the index (0: none) */",
        f"#define UNIT_VR_COUNT {scalar_count}u",
        f"static const unsigned int unit_variable_size[{scalar_count}] = {{{body}}};",
    ]


def _description(group: Fmi3Variable) -> str:
    """The elements' description with the index as ``i`` when only the index differs."""
    texts = [e.description for e in group.elements]
    if not group.array:
        return texts[0]
    first = texts[0]
    for marker in (" 1", "[1]", "1"):
        cut = first.rfind(marker)
        if cut < 0:
            continue
        prefix, suffix = first[:cut], first[cut + len(marker) :]
        generic = [f"{prefix}{marker.replace('1', str(k + 1))}{suffix}" for k in range(len(texts))]
        if generic == texts:
            return f"{prefix}{marker.replace('1', 'i')}{suffix}"
    return f"{first} (element 1; the others alike)"


def _variable_element(group: Fmi3Variable, by_vr: dict[int, Fmi3Variable]) -> ET.Element:
    first = group.first
    attributes = {"name": group.name, "valueReference": str(group.value_reference)}
    description = _description(group)
    if description:
        attributes["description"] = description
    attributes["causality"] = first.causality
    attributes["variability"] = first.variability
    if first.initial:
        attributes["initial"] = first.initial
    if first.unit and group.type == "Float64":
        attributes["unit"] = first.unit
    if first.min is not None:
        attributes["min"] = number(first.min)
    if first.max is not None:
        attributes["max"] = number(first.max)
    nominals = [e.nominal for e in group.elements if e.nominal is not None]
    if nominals and group.type == "Float64":
        attributes["nominal"] = number(min(nominals))
    if first.start is not None:
        attributes["start"] = " ".join(number(e.start) for e in group.elements)
    if first.derivative is not None:
        state_vr = first.derivative - 1  # ModelVariables index (FMI 2.0) -> value reference
        attributes["derivative"] = str(by_vr[state_vr].value_reference)
    if first.derivative_of is not None:  # an input that is the time derivative of another
        rate = next(
            g
            for g in by_vr.values()
            if any(e.kind == "input" and e.index == first.derivative_of for e in g.elements)
        )
        attributes["derivative"] = str(rate.value_reference)
    element = ET.Element(group.type, attributes)
    if group.array:
        ET.SubElement(element, "Dimension", start=str(group.size))
    return element


def _dependency_text(
    rows: list[Dependencies],
    by_kind: dict[str, list[UnitVariable]],
    owner: dict[int, int],
    initial: bool,
) -> str:
    """The value references of the variables any of ``rows`` (one per element) depends on."""
    scalars: set[int] = set()
    for row in rows:
        scalars.update(by_kind["state"][i].value_reference for i in row.states)
        scalars.update(by_kind["input"][i].value_reference for i in row.inputs)
        if initial:
            scalars.update(by_kind["parameter"][i].value_reference for i in row.parameters)
        if row.time:
            scalars.add(by_kind["time"][0].value_reference)
    return " ".join(str(vr) for vr in sorted({owner[s] for s in scalars}))


def _model_structure(
    groups: list[Fmi3Variable], variables: list[UnitVariable], dependencies: ModelDependencies
) -> ET.Element:
    by_kind: dict[str, list[UnitVariable]] = {}
    for variable in variables:
        by_kind.setdefault(variable.kind, []).append(variable)
    owner = {e.value_reference: g.value_reference for g in groups for e in g.elements}
    structure = ET.Element("ModelStructure")

    def rows(group: Fmi3Variable) -> list[Dependencies]:
        table = (
            dependencies.derivatives if group.first.kind == "derivative" else dependencies.outputs
        )
        return [table[e.index] for e in group.elements]

    def add(tag: str, group: Fmi3Variable, depends_on: str) -> None:
        ET.SubElement(
            structure, tag, valueReference=str(group.value_reference), dependencies=depends_on
        )

    # a state's output is the state itself, a known
    for group in groups:
        if group.first.kind == "state":
            add("Output", group, str(group.value_reference))
        elif group.first.kind == "output":
            add("Output", group, _dependency_text(rows(group), by_kind, owner, False))
    derivatives = [g for g in groups if g.first.kind == "derivative"]
    for group in derivatives:
        add(
            "ContinuousStateDerivative", group, _dependency_text(rows(group), by_kind, owner, False)
        )
    for group in [*derivatives, *(g for g in groups if g.first.kind == "output")]:
        add("InitialUnknown", group, _dependency_text(rows(group), by_kind, owner, True))
    return structure


def model_description_xml(
    model: Model,
    variables: list[UnitVariable],
    dependencies: ModelDependencies,
    *,
    model_identifier: str,
    instantiation_token: str,
    generation_date_and_time: str,
    version: str,
    default_tolerance: float,
    directional_derivatives: bool = True,
    note: str = "",
) -> str:
    """The FMI 3.0 modelDescription.xml text (Model Exchange and Co-Simulation); ``note`` is
    appended to the model's description."""
    groups = fmi3_variables(variables)
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "3.0",
            "modelName": model.name,
            "instantiationToken": instantiation_token,
            "description": model.description + note,
            "generationTool": f"{GENERATION_TOOL} {version}",
            "generationDateAndTime": generation_date_and_time,
            "variableNamingConvention": "structured",
        },
    )
    capabilities = {
        "modelIdentifier": model_identifier,
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "providesDirectionalDerivatives": "true" if directional_derivatives else "false",
    }
    ET.SubElement(root, "ModelExchange", {**capabilities, "needsCompletedIntegratorStep": "false"})
    ET.SubElement(
        root,
        "CoSimulation",
        {
            **capabilities,
            "canHandleVariableCommunicationStepSize": "true",
            "maxOutputDerivativeOrder": "0",
            "hasEventMode": "false",
        },
    )
    append_shared_sections(root, model, variables, default_tolerance)
    model_variables = ET.SubElement(root, "ModelVariables")
    by_vr = {g.value_reference: g for g in groups}
    for group in groups:
        model_variables.append(_variable_element(group, by_vr))
    root.append(_model_structure(groups, variables, dependencies))
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def build_description_xml(model_identifier: str, source_files: list[str]) -> str:
    """sources/buildDescription.xml: the C files to compile (C99) and the math library."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = ET.SubElement(root, "BuildConfiguration", modelIdentifier=model_identifier)
    files = ET.SubElement(configuration, "SourceFileSet", language=LANGUAGE)
    for name in source_files:
        ET.SubElement(files, "SourceFile", name=name)
    ET.SubElement(
        configuration,
        "Library",
        name="m",
        external="true",
        description="the C math library (link with -lm): the equations call sin, cos, sqrt",
    )
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
