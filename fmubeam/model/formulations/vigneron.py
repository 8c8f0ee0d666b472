"""Vigneron's (and Hughes & Fung's) inextensible foreshortening model (Sharf §3.1-3.2).

DF-2 with the stretch u_s set to zero (inextensibility): the axial displacement is the
foreshortening alone, u = −u_f, u_f = ½∫₀ˣ(v'² + w'²) (Eqs. 21, 22). The kinetic energy is
kept to second order (Eq. 29), whose term −Ω²∫ρ(R + x)u_f is the geometric stiffness;
the strain energy is bending only. Linear equations, no axial coordinate.

Torsion (opt-in, ``Modes.torsion``) is the shared linear twist of
:func:`fmubeam.model.energies.twist_energies`, the tip body kept to second order with the
rest of T: linear twist, coupled to bending only through the body.
"""

from .base import Formulation, register

VIGNERON = register(
    Formulation(
        key="vigneron",
        school="Vigneron; Hughes & Fung",
        reference="Vigneron 1975; Hughes & Fung 1971; Sharf Eqs. 22, 29",
        classification="DF-2 / SE-1, second order, inextensible",
        axial="inextensible",
        axial_coordinate=None,
        axial_strain=None,
        kinetic_order=2,
        stiffening_enters="kinetic term −ω²∫ρ(R+x)u_f (Eqs. 22, 29)",
        character="linear",
    )
)
