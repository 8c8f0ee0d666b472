"""Units of a unit's variables: SI base-unit exponents, display units, derivative units.

Unit strings follow the Modelica/FMI convention: factors joined by ``.``, one optional
``/`` denominator, integer exponents written after the symbol (``kg.m2/s``, ``rad/s2``,
``N.m``). A string this module cannot parse is still declared, just without a BaseUnit.
"""

from __future__ import annotations

import math
import re

BASE_UNIT_ATTRIBUTES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

# SI symbols in terms of base units (exponents).
SYMBOLS: dict[str, dict[str, int]] = {
    "kg": {"kg": 1},
    "m": {"m": 1},
    "s": {"s": 1},
    "A": {"A": 1},
    "K": {"K": 1},
    "mol": {"mol": 1},
    "cd": {"cd": 1},
    "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "Hz": {"s": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "1": {},
}

DEGREES_PER_RADIAN = 180.0 / math.pi

# Display units offered for a unit: (name, factor), display value = factor * value.
DISPLAY_UNITS: dict[str, tuple[tuple[str, float], ...]] = {
    "rad": (("deg", DEGREES_PER_RADIAN),),
    "rad/s": (("deg/s", DEGREES_PER_RADIAN), ("rpm", 30.0 / math.pi)),
    "rad/s2": (("deg/s2", DEGREES_PER_RADIAN),),
}

_FACTOR = re.compile(r"^([A-Za-z]+|1)(-?[0-9]+)?$")


def _parse_product(text: str) -> dict[str, int] | None:
    exponents: dict[str, int] = {}
    for factor in text.split("."):
        match = _FACTOR.match(factor)
        if not match or match.group(1) not in SYMBOLS:
            return None
        power = int(match.group(2)) if match.group(2) else 1
        for base, exponent in SYMBOLS[match.group(1)].items():
            exponents[base] = exponents.get(base, 0) + exponent * power
    return exponents


def base_unit_exponents(unit: str) -> dict[str, int] | None:
    """SI base-unit exponents of ``unit`` (zeros dropped), or None if it is not understood."""
    numerator, _, denominator = unit.partition("/")
    top = _parse_product(numerator)
    if top is None:
        return None
    if denominator:
        bottom = _parse_product(denominator)
        if bottom is None:
            return None
        for base, exponent in bottom.items():
            top[base] = top.get(base, 0) - exponent
    return {base: exponent for base, exponent in top.items() if exponent != 0}


def derivative_unit(unit: str) -> str:
    """Unit of the time derivative: ``m`` -> ``m/s``, ``rad/s`` -> ``rad/s2``, ``""`` -> ``1/s``."""
    if unit in ("", "1"):
        return "1/s"
    match = re.match(r"^(.*)/s(-?[0-9]+)?$", unit)
    if match:
        power = int(match.group(2)) if match.group(2) else 1
        return f"{match.group(1)}/s{power + 1}"
    if "/" in unit:
        numerator, denominator = unit.split("/", 1)
        return f"{numerator}/{denominator}.s"
    return f"{unit}/s"
