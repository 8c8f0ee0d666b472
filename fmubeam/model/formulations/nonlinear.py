"""The complete model within assumed modes (Sharf Eq. 11, DF-1 / SE-1 exact).

u, v, w expanded in modes, the exact Green strain of the elastic axis
ε = u' + ½(u'² + v'² + w'²) (Eq. 11) in U = ½∫EA ε², and the untruncated kinetic energy.
Within the assumed-modes family it is the reference the simplified formulations are
judged against.

As for ``hanagud_sarkar``, the axial field is discretised by default through its strain
(:mod:`fmubeam.model.pointwise`), u' = √(1 + 2ε − v'² − w'²) − 1 solving the Green strain for u'
exactly, with the strain coordinates as (stiff) states: no membrane locking
(``axial_field = "quasi_static"`` condenses them, :mod:`fmubeam.model.condensation`: not
stiff, but dearer with Radau; ``benchmarks/cured_cost.py``). ``axial_basis = "rod"`` or
``"complete"`` with
``axial_field = "dynamic"`` is the modal model as before (locking, stiff). What remains is
the curvature v'' (not the exact curvature of the deformed axis), measured in
``docs/accuracy.md``.

Torsion (opt-in, ``Modes.torsion``) is the shared linear twist of
:func:`fmubeam.model.energies.twist_energies` with the tip body untruncated: the twist
linear, the span's own twist–bending coupling left out (``exact`` has it); the strain
basis carries none, so ``auto`` takes the complete modal axial basis with torsion.
"""

from .base import Formulation, register

NONLINEAR = register(
    Formulation(
        key="nonlinear",
        school="the complete model",
        reference="Sharf Eq. 11 (exact Green strain of the elastic axis)",
        classification="DF-1 / SE-1 exact",
        axial="displacement",
        axial_coordinate="u",
        axial_strain="green",
        stiffening_enters="exact Green strain Eq. 11, T untruncated",
        character="nonlinear; axial strain as stiff states (Radau)",
    )
)
