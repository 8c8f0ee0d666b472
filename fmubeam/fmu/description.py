"""modelDescription.xml of a unit (FMI 2.0, Co-Simulation and Model Exchange)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from fmubeam.fmu.codegen import Dependencies, ModelDependencies
from fmubeam.fmu.units import BASE_UNIT_ATTRIBUTES, DISPLAY_UNITS, base_unit_exponents
from fmubeam.fmu.variables import UnitVariable
from fmubeam.model.contract import Model

GENERATION_TOOL = "fmubeam"

# The same list, in the same order, is in c/unit_core.c.
LOG_CATEGORIES: tuple[tuple[str, str], ...] = (
    ("logStatusWarning", "warnings (always reported)"),
    ("logStatusDiscard", "failed solver steps and evaluations (always reported)"),
    ("logStatusError", "errors, e.g. illegal calls or values (always reported)"),
    ("logStatusFatal", "fatal errors (always reported)"),
    ("logCalls", "every FMI function call (debug logging)"),
    ("logSolver", "solver statistics of each communication step (debug logging)"),
)


def number(value: float | int) -> str:
    """An XML attribute value: integers as they are, floats with every digit."""
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def _dependency_list(
    dependencies: Dependencies, by_kind: dict[str, list[UnitVariable]], initial: bool
) -> str:
    indices = [by_kind["state"][i].model_variables_index for i in dependencies.states]
    indices += [by_kind["input"][i].model_variables_index for i in dependencies.inputs]
    if initial:
        indices += [by_kind["parameter"][i].model_variables_index for i in dependencies.parameters]
    if dependencies.time:
        indices.append(by_kind["time"][0].model_variables_index)
    return " ".join(str(i) for i in sorted(indices))


def unit_definitions(variables: list[UnitVariable]) -> ET.Element | None:
    """UnitDefinitions of every unit the variables use (the same in FMI 2.0 and 3.0)."""
    units = sorted({v.unit for v in variables if v.unit})
    if not units:
        return None
    element = ET.Element("UnitDefinitions")
    for unit in units:
        unit_element = ET.SubElement(element, "Unit", name=unit)
        exponents = base_unit_exponents(unit)
        if exponents is not None:
            ET.SubElement(
                unit_element,
                "BaseUnit",
                {k: str(exponents[k]) for k in BASE_UNIT_ATTRIBUTES if k in exponents},
            )
        for name, factor in DISPLAY_UNITS.get(unit, ()):
            ET.SubElement(unit_element, "DisplayUnit", name=name, factor=repr(factor))
    return element


def append_shared_sections(
    root: ET.Element, model: Model, variables: list[UnitVariable], default_tolerance: float
) -> None:
    """UnitDefinitions, LogCategories and DefaultExperiment, in the order both FMI 2.0 and
    3.0 want them after the interface elements."""
    definitions = unit_definitions(variables)
    if definitions is not None:
        root.append(definitions)
    categories = ET.SubElement(root, "LogCategories")
    for name, description in LOG_CATEGORIES:
        ET.SubElement(categories, "Category", name=name, description=description)
    ET.SubElement(
        root,
        "DefaultExperiment",
        startTime="0.0",
        stopTime=number(float(model.stop_time)),
        tolerance=number(float(default_tolerance)),
        stepSize=number(float(model.output_interval)),
    )


def _scalar_variable(variable: UnitVariable) -> ET.Element:
    attributes = {
        "name": variable.name,
        "valueReference": str(variable.value_reference),
        "description": variable.description,
        "causality": variable.causality,
        "variability": variable.variability,
    }
    if not variable.description:
        del attributes["description"]
    if variable.initial:
        attributes["initial"] = variable.initial
    element = ET.Element("ScalarVariable", attributes)
    type_attributes: dict[str, str] = {}
    if variable.unit and variable.type == "Real":
        type_attributes["unit"] = variable.unit
    if variable.min is not None:
        type_attributes["min"] = number(variable.min)
    if variable.max is not None:
        type_attributes["max"] = number(variable.max)
    if variable.nominal is not None and variable.type == "Real":
        type_attributes["nominal"] = number(variable.nominal)
    if variable.start is not None:
        type_attributes["start"] = number(variable.start)
    if variable.derivative is not None:
        type_attributes["derivative"] = str(variable.derivative)
    ET.SubElement(element, variable.type, type_attributes)
    return element


def _model_structure(variables: list[UnitVariable], dependencies: ModelDependencies) -> ET.Element:
    by_kind: dict[str, list[UnitVariable]] = {}
    for variable in variables:
        by_kind.setdefault(variable.kind, []).append(variable)
    for kind in ("state", "derivative", "input", "parameter", "output"):
        by_kind.setdefault(kind, [])
    structure = ET.Element("ModelStructure")
    # a state is itself a known: its output depends on no other known (Reference FMUs)
    outputs = [(state.model_variables_index, "") for state in by_kind["state"]]
    outputs += [
        (
            output.model_variables_index,
            _dependency_list(dependencies.outputs[output.index], by_kind, False),
        )
        for output in by_kind["output"]
    ]
    derivatives = [
        (
            derivative.model_variables_index,
            _dependency_list(dependencies.derivatives[derivative.index], by_kind, False),
        )
        for derivative in by_kind["derivative"]
    ]
    initial = [
        (
            derivative.model_variables_index,
            _dependency_list(dependencies.derivatives[derivative.index], by_kind, True),
        )
        for derivative in by_kind["derivative"]
    ]
    initial += [
        (
            output.model_variables_index,
            _dependency_list(dependencies.outputs[output.index], by_kind, True),
        )
        for output in by_kind["output"]
    ]
    # the schema wants at least one Unknown in each list that is present
    for tag, unknowns in (
        ("Outputs", outputs),
        ("Derivatives", derivatives),
        ("InitialUnknowns", initial),
    ):
        if unknowns:
            section = ET.SubElement(structure, tag)
            for index, depends_on in unknowns:
                ET.SubElement(section, "Unknown", index=str(index), dependencies=depends_on)
    return structure


def model_description_xml(
    model: Model,
    variables: list[UnitVariable],
    dependencies: ModelDependencies,
    *,
    model_identifier: str,
    guid: str,
    generation_date_and_time: str,
    source_files: list[str],
    version: str,
    default_tolerance: float,
    directional_derivatives: bool = True,
    note: str = "",
) -> str:
    """The modelDescription.xml text; ``note`` is appended to the model's description."""
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": model.name,
            "guid": guid,
            "description": model.description + note,
            "generationTool": f"{GENERATION_TOOL} {version}",
            "generationDateAndTime": generation_date_and_time,
            "variableNamingConvention": "structured",
            "numberOfEventIndicators": "0",
        },
    )
    capabilities = {
        "modelIdentifier": model_identifier,
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "true" if directional_derivatives else "false",
    }
    model_exchange = ET.SubElement(
        root, "ModelExchange", {**capabilities, "completedIntegratorStepNotNeeded": "true"}
    )
    co_simulation = ET.SubElement(
        root,
        "CoSimulation",
        {
            **capabilities,
            "canHandleVariableCommunicationStepSize": "true",
            "canInterpolateInputs": "true",
            "maxOutputDerivativeOrder": "0",
            "canRunAsynchronuously": "false",
        },
    )
    for interface in (model_exchange, co_simulation):
        files = ET.SubElement(interface, "SourceFiles")
        for name in source_files:
            ET.SubElement(files, "File", name=name)

    append_shared_sections(root, model, variables, default_tolerance)
    model_variables = ET.SubElement(root, "ModelVariables")
    for variable in variables:
        model_variables.append(_scalar_variable(variable))
    root.append(_model_structure(variables, dependencies))
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
