"""Axial bases and axial fields: how a model's axial field is discretised and how it moves.

``Modes.axial_basis`` names a registered :class:`AxialBasis` (:data:`AXIAL_BASES`):

- ``"rod"``: the fixed-free rod modes sin((2i−1)πξ/2) of the axial displacement u, whose
  slopes all vanish at the tip;
- ``"complete"``: sin(iπξ/2), i = 1, 2, …: the rod modes and shapes with a tip slope, so a
  strain u' + ½v'² can vanish at the free tip (no membrane locking);
- ``"strain"``: the axial strain is the discretised field and u follows from it, at mass
  points (:mod:`fmubeam.model.pointwise`);
- ``"auto"``: chosen per formulation by :meth:`AutoBasis.choose`.

``Modes.axial_field`` names a registered :class:`AxialField` (:data:`AXIAL_FIELDS`):
``"dynamic"`` (the axial coordinates are states), ``"quasi_static"`` (algebraic unknowns of
their quasi-static equation, :mod:`fmubeam.model.condensation`) or ``"auto"`` (states).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np


class AxialBasis:
    """A way of discretising the axial field (``[modes] axial_basis = NAME``)."""

    name: ClassVar[str]
    modal: ClassVar[bool] = False  # a modal basis of the axial displacement (shapes below)
    pointwise: ClassVar[bool] = False  # the strain is the field, at mass points
    automatic: ClassVar[bool] = False  # resolved per formulation by AutoBasis.choose

    def wavenumbers(self, count: int) -> np.ndarray:
        """k_i of the shapes sin(k_i ξ), i = 1..count (modal bases only)."""
        raise ValueError(f"axial basis {self.name!r} has no modal shapes; allowed: {MODAL}")


class AxialField:
    """How the axial coordinates move (``[modes] axial_field = NAME``)."""

    name: ClassVar[str]
    quasi_static: ClassVar[bool] = False  # algebraic: condensed by the quasi-static equation
    automatic: ClassVar[bool] = False


AXIAL_BASES: dict[str, AxialBasis] = {}
AXIAL_FIELDS: dict[str, AxialField] = {}


def _register(registry: dict, what: str, kind: type):
    if kind.name in registry:
        raise ValueError(f"{what} {kind.name!r} is registered twice")
    registry[kind.name] = kind()
    return registry[kind.name]


def axial_basis(name: str) -> AxialBasis:
    """The registered basis ``name``, or a ValueError listing the bases."""
    try:
        return AXIAL_BASES[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown axial basis {name!r}; allowed: {', '.join(AXIAL_BASES)}"
        ) from None


def axial_field(name: str) -> AxialField:
    """The registered field ``name``, or a ValueError listing the fields."""
    try:
        return AXIAL_FIELDS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown axial field {name!r}; allowed: {', '.join(AXIAL_FIELDS)}"
        ) from None


class AutoBasis(AxialBasis):
    name = "auto"
    automatic = True

    def choose(
        self, strain: str | None, pointwise: bool, appended: bool, loaded: bool
    ) -> tuple[AxialBasis, str | None]:
        """The basis "auto" takes for a formulation of axial ``strain`` and why, when that
        is not the plain default (None otherwise).

        ``pointwise``: the strain basis exists for this strain; it is then the default (no
        membrane locking), the rod modes otherwise. The strain basis carries a tip body,
        damping, a mount or torsion (``appended``) only with the exact kinematics: the
        complete modal basis is taken instead; a tip mass's tension (``loaded``) needs a
        strain at the tip, which the rod modes cannot give: again the complete basis.
        """
        if pointwise and (strain == "exact" or not appended):
            return STRAIN, None
        if pointwise:
            return COMPLETE, "the strain basis carries no tip body, damping, mount or torsion"
        if loaded:
            return COMPLETE, "a tip mass's tension needs a strain at the tip"
        return ROD, None


class RodBasis(AxialBasis):
    name = "rod"
    modal = True

    def wavenumbers(self, count: int) -> np.ndarray:
        return (2 * np.arange(1, count + 1) - 1) * np.pi / 2


class CompleteBasis(AxialBasis):
    name = "complete"
    modal = True

    def wavenumbers(self, count: int) -> np.ndarray:
        return np.arange(1, count + 1) * np.pi / 2


class StrainBasis(AxialBasis):
    name = "strain"
    pointwise = True


class AutoField(AxialField):
    name = "auto"
    automatic = True  # states: with Radau IIA cheaper than condensing (pointwise.py)


class DynamicField(AxialField):
    name = "dynamic"


class QuasiStaticField(AxialField):
    name = "quasi_static"
    quasi_static = True


AUTO = _register(AXIAL_BASES, "axial basis", AutoBasis)
ROD = _register(AXIAL_BASES, "axial basis", RodBasis)
COMPLETE = _register(AXIAL_BASES, "axial basis", CompleteBasis)
STRAIN = _register(AXIAL_BASES, "axial basis", StrainBasis)
MODAL = ", ".join(name for name, basis in AXIAL_BASES.items() if basis.modal)
AUTO_FIELD = _register(AXIAL_FIELDS, "axial field", AutoField)
DYNAMIC = _register(AXIAL_FIELDS, "axial field", DynamicField)
QUASI_STATIC = _register(AXIAL_FIELDS, "axial field", QuasiStaticField)
