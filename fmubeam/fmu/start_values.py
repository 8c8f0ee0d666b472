"""Start values carried inside a unit: a copy of a unit that starts where it says.

:func:`with_start_values` writes a copy of a unit in which the given start values replace
the built-in ones twice over, so that the two cannot disagree:

- in ``modelDescription.xml``, as the ``start`` attributes of the variables;
- in ``resources/start_values.txt``, which the instantiation of fmubeam's units reads
  (``fmi2Instantiate`` through ``fmuResourceLocation``, ``fmi3Instantiate*`` through
  ``resourcePath``; the code is the wrappers' shared core ``unit_core.c``): one ``name =
  value`` per line, ``#`` starts a comment, an FMI 3.0 array element named as its scalar
  (``q.v[2]``); every value goes through the range checks of the setters, and a malformed
  file makes the instantiation fail with a message naming the file and line.

Any importer that instantiates the copy gets those start values without setting anything,
which is what lets an SSP file run as written in tools that do not apply the SSP's
parameter bindings. The GUID stays the unit's: the binary is the same, only the values it
starts from change. Values can be given to states (their initial value), inputs,
parameters and the ``solver.*`` settings.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from fmubeam.fmu.files import atomic_file

START_VALUES_RESOURCE = "resources/start_values.txt"
# the C core of both wrappers (FMI 2.0 and 3.0), which reads the file at instantiation
CORE_SOURCE = "sources/unit_core.c"
MAX_START_VALUES_BYTES = 2**20


class StartValuesError(ValueError):
    """Start values that a unit cannot take: the message names the unit, variable and rule."""


def _settable(variable: ET.Element) -> bool:
    """Does this variable take a start value (state, input, parameter)?"""
    causality = variable.get("causality", "local")
    if causality in ("parameter", "input"):
        return True
    return causality == "output" and variable.get("initial") == "exact"


def _typed(variable: ET.Element) -> ET.Element | None:
    for kind in ("Real", "Integer"):
        element = variable.find(kind)
        if element is not None:
            return element
    return None


# FMI 3.0 types by the FMI 2.0 type the start-values file treats them as
_FMI3_KINDS = {"Float64": "Real", "Int32": "Integer"}


@dataclass(frozen=True)
class _Scalar:
    """A scalar of a unit's modelDescription.xml: its variable, the element that holds its
    start, min and max (FMI 2.0: the Real or Integer child; FMI 3.0: the variable) and, for
    an element of an FMI 3.0 array, its position in the array's start values."""

    name: str
    variable: ET.Element
    typed: ET.Element | None
    kind: str | None
    index: int | None = None

    def set_start(self, text: str) -> None:
        if self.index is None:
            self.typed.set("start", text)
            return
        values = (self.typed.get("start") or "").split()
        values[self.index] = text
        self.typed.set("start", " ".join(values))


def _scalars(root: ET.Element) -> dict[str, _Scalar]:
    """Every scalar of the description by name (an FMI 3.0 array element as ``name[i]``)."""
    if not root.get("fmiVersion", "").startswith("3"):
        return {
            v.get("name"): _Scalar(v.get("name"), v, _typed(v), getattr(_typed(v), "tag", None))
            for v in root.iter("ScalarVariable")
        }
    scalars = {}
    for variable in root.find("ModelVariables"):
        name, kind = variable.get("name"), _FMI3_KINDS.get(variable.tag)
        typed = variable if kind else None
        dimension = variable.find("Dimension")
        if dimension is None:
            scalars[name] = _Scalar(name, variable, typed, kind)
            continue
        size = int(dimension.get("start"))
        if typed is not None and len((variable.get("start") or "").split()) != size:
            typed = None  # no start values to replace one of
        for k in range(size):
            scalars[f"{name}[{k + 1}]"] = _Scalar(f"{name}[{k + 1}]", variable, typed, kind, k)
    return scalars


def _format_value(kind: str, value: float) -> str:
    return str(int(value)) if kind == "Integer" else repr(float(value))


def _check_value(unit: str, scalar: _Scalar, value: float) -> float:
    name, typed = scalar.name, scalar.typed
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise StartValuesError(f"unit {unit}: start value of {name} must be a number") from None
    if not math.isfinite(number):
        raise StartValuesError(f"unit {unit}: start value {value!r} of {name} is not finite")
    if scalar.kind == "Integer" and number != math.floor(number):
        raise StartValuesError(f"unit {unit}: {name} is an Integer, not {value!r}")
    low, high = typed.get("min"), typed.get("max")
    if (low is not None and number < float(low)) or (high is not None and number > float(high)):
        raise StartValuesError(
            f"unit {unit}: start value {number!r} of {name} is outside its range "
            f"[{low if low is not None else '-inf'}, {high if high is not None else 'inf'}]"
        )
    return number


def format_start_values(model_identifier: str, values: Mapping[str, tuple[str, float]]) -> str:
    """The text of ``resources/start_values.txt``: ``values[name] = (type, value)``."""
    lines = [
        f"# Start values of unit {model_identifier}, read when it is instantiated.",
        "# The same values are the start attributes in modelDescription.xml.",
    ]
    lines += [f"{name} = {_format_value(kind, value)}" for name, (kind, value) in values.items()]
    return "\n".join(lines) + "\n"


def parse_start_values(text: str, source: str) -> dict[str, float]:
    """``name = value`` lines (``#`` comments, blank lines) as a dict; ValueError names the
    line of ``source`` that is malformed. The same grammar the C wrapper reads."""
    values: dict[str, float] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        name, equals, value = stripped.partition("=")
        name = name.strip()
        if not equals or not name or any(c.isspace() for c in name):
            raise StartValuesError(f"{source}, line {number}: expected 'name = value'")
        try:
            values[name] = float(value)
        except ValueError:
            raise StartValuesError(
                f"{source}, line {number}: the value of {name} is not a number"
            ) from None
        if not math.isfinite(values[name]):
            raise StartValuesError(f"{source}, line {number}: the value of {name} is not finite")
    return values


def read_start_values(fmu: str | os.PathLike) -> dict[str, float]:
    """The start values a unit carries in ``resources/start_values.txt`` ({} if none)."""
    with zipfile.ZipFile(fmu) as archive:
        try:
            info = archive.getinfo(START_VALUES_RESOURCE)
        except KeyError:
            return {}
        if info.file_size > MAX_START_VALUES_BYTES:
            raise StartValuesError(
                f"{fmu}: {START_VALUES_RESOURCE} has {info.file_size} bytes; "
                f"at most {MAX_START_VALUES_BYTES} allowed"
            )
        with archive.open(info) as stream:
            data = stream.read(MAX_START_VALUES_BYTES + 1)
    if len(data) > MAX_START_VALUES_BYTES:
        raise StartValuesError(f"{fmu}: {START_VALUES_RESOURCE} is larger than its header says")
    return parse_start_values(data.decode("utf-8"), f"{fmu}: {START_VALUES_RESOURCE}")


def carries_start_values(fmu: str | os.PathLike) -> bool:
    """Does the unit's instantiation read ``resources/start_values.txt`` (fmubeam's units of
    this version)? Units of other tools do not: their start values travel as bindings."""
    with zipfile.ZipFile(fmu) as archive:
        names = archive.namelist()
        return CORE_SOURCE in names and b"START_VALUES_FILE" in archive.read(CORE_SOURCE)


def with_start_values(
    fmu: str | os.PathLike, values: Mapping[str, float], target: str | os.PathLike
) -> Path:
    """Write a copy of unit ``fmu`` to ``target`` that starts from ``values`` (by name).

    Values the copy already carries are kept unless ``values`` replaces them. Raises
    :class:`StartValuesError`, before writing anything, for a name the unit lacks or cannot
    start from, a value that is not finite, not an integer where it must be, or outside the
    declared range, and for a unit whose wrapper does not read start values at
    instantiation (not built by this version of fmubeam). FMI 2.0 and FMI 3.0 units alike;
    the element of an FMI 3.0 array is named as its scalar (``q.v[2]``).
    """
    fmu, target = Path(fmu), Path(target)
    if not carries_start_values(fmu):
        raise StartValuesError(
            f"unit {fmu}: its instantiation does not read start values from its "
            "resources (not a unit of this fmubeam version); rebuild it with build_fmu"
        )
    with zipfile.ZipFile(fmu) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    unit = root.get("modelName", fmu.stem)
    scalars = _scalars(root)
    carried = dict(read_start_values(fmu))
    carried.update(values)
    typed_values: dict[str, tuple[str, float]] = {}
    for name, value in carried.items():
        scalar = scalars.get(name)
        if scalar is None:
            raise StartValuesError(f"unit {unit} has no variable {name!r}")
        if scalar.typed is None or not _settable(scalar.variable):
            raise StartValuesError(
                f"unit {unit}: {name} takes no start value (only states, inputs and parameters do)"
            )
        number = _check_value(unit, scalar, value)
        scalar.set_start(_format_value(scalar.kind, number))
        typed_values[name] = (scalar.kind, number)
    identifier = root.find("CoSimulation").get("modelIdentifier")
    description = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    start_file = format_start_values(identifier, typed_values).encode()

    with (
        atomic_file(target, prefix=".fmu-") as temporary,
        zipfile.ZipFile(fmu) as source,
        zipfile.ZipFile(temporary, "w") as copy,
    ):
        for info in source.infolist():
            if info.filename in ("modelDescription.xml", START_VALUES_RESOURCE):
                continue
            copy.writestr(info, source.read(info))
        copy.writestr("modelDescription.xml", description, zipfile.ZIP_DEFLATED)
        copy.writestr(START_VALUES_RESOURCE, start_file, zipfile.ZIP_DEFLATED)
    return target
