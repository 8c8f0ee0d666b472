"""Hanagud & Sarkar's nonlinear-strain formulation (Sharf §2.3-2.4, DF-1 / SE-1).

The conventional modal expansion of u, v, w (Eq. 3) with the moderate-deformation axial
strain ε = u' + ½(v'² + w'²) (Eq. 15) in U = ½∫EA ε² (Eq. 14): the strain energy gains the
cubic term ½∫EA u'(v'² + w'²) and the quartic ⅛∫EA(v'² + w'²)², which carry the
stiffening. The kinetic energy is exact.

The axial field is discretised by default through its strain (``axial_basis = "strain"``,
:mod:`fmubeam.model.pointwise`): ε = Σ χᵢ aᵢ/L is the field and u follows pointwise,
u' = ε − ½(v'² + w'²). The displacements and the energies are the same; only the trial
space of u changes, so that the strain can vanish at the free tip where v' does not. A
modal u (``"rod"`` or ``"complete"``: the model as Hanagud and Sarkar wrote it) cannot do
that, and the axial field then locks the bending (membrane locking). The strain
coordinates are states (``axial_field = "auto"``): the axial frequencies make the unit
stiff, which Radau IIA handles at less cost than condensing them (``axial_field =
"quasi_static"``, :mod:`fmubeam.model.condensation`: not stiff, but each right-hand side
then solves for them; ``benchmarks/cured_cost.py``). What remains is the strain measure's
own error (the moderate strain and the curvature v''), measured in ``docs/accuracy.md``.

Torsion (opt-in, ``Modes.torsion``) is the shared linear twist of
:func:`fmubeam.model.energies.twist_energies` with the tip body untruncated; the strain
basis carries none, so ``auto`` takes the complete modal axial basis with torsion.
"""

from .base import Formulation, register

HANAGUD_SARKAR = register(
    Formulation(
        key="hanagud_sarkar",
        school="Hanagud & Sarkar",
        reference="Hanagud & Sarkar 1989; Sharf Eqs. 14, 15",
        classification="DF-1 / SE-1",
        axial="displacement",
        axial_coordinate="u",
        axial_strain="moderate",
        stiffening_enters="cubic and quartic strain energy, Eq. 15",
        character="nonlinear; axial strain as stiff states (Radau)",
    )
)
