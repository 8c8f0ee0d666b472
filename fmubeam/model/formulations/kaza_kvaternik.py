"""Kaza & Kvaternik's (and Lips & Modi's) extensible foreshortening model (Sharf §3.1).

DF-2: u = u_s − u_f with the stretch displacement u_s a coordinate (Eq. 21). The kinetic
energy of Eq. (28) is kept to third order (its fourth-order terms dropped) and the axial
strain is ε = u_s' + ½u_s'² (Eq. 32), the strain energy kept to third order as well, so
the equations are nonlinear (second order in the coordinates) and, with the axial field,
stiff.

Torsion (opt-in, ``Modes.torsion``) is the shared linear twist of
:func:`fmubeam.model.energies.twist_energies`, the tip body kept to third order with the
rest of T; the span's own twist–bending coupling is left out.
"""

from .base import Formulation, register

KAZA_KVATERNIK = register(
    Formulation(
        key="kaza_kvaternik",
        school="Kaza & Kvaternik; Lips & Modi",
        reference="Kaza & Kvaternik 1977; Lips & Modi 1980; Sharf Eqs. 21, 28, 32",
        classification="DF-2 / SE-1, third order, extensible",
        axial="stretch",
        axial_coordinate="us",
        axial_strain="stretch_green",
        kinetic_order=3,
        strain_order=3,
        stiffening_enters="Eq. 28 without fourth-order terms, strain Eq. 32",
        character="nonlinear, stiff",
    )
)
