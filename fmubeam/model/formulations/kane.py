"""Kane, Ryan & Banerjee's stretch formulation (Sharf §2.1, DF-3 / SE-1).

Coordinates are the stretch s of the elastic axis (Eq. 2) and v, w. With Hanagud and
Sarkar's consistent form of the stretch (Eq. 7) and small strain (Eqs. 12-13), the axial
displacement is u = s − ½∫₀ˣ(v'² + w'²) dx and the axial strain energy stays quadratic,
U_P = ½∫EA s'² (Eq. 6). The foreshortening enters the kinetic energy only; Kane's
linearisation keeps T to second order in the elastic coordinates, so the equations are
linear in q and the stiffening appears as the linear term −Ω²∫ρ(R + x)u_f.

Torsion (opt-in, ``Modes.torsion``) is the shared linear twist of
:func:`fmubeam.model.energies.twist_energies`, the tip body kept to second order with the
rest of T: the twist and its coupling to bending through the body are linear, the
span's own twist–bending coupling is left out (measured against the 3D rod in
``tests/test_modal_torsion.py``).
"""

from .base import Formulation, register

KANE = register(
    Formulation(
        key="kane",
        school="Kane, Ryan & Banerjee, with Hanagud-Sarkar's consistent stretch",
        reference="Kane, Ryan & Banerjee 1987; Sharf Eqs. 1, 2, 6, 7, 13",
        classification="DF-3 / SE-1",
        axial="stretch",
        axial_coordinate="s",
        axial_strain="linear",
        kinetic_order=2,
        stiffening_enters="kinetic energy, via u = s − ½∫₀ˣ(v'² + w'²)",
        character="linear after Kane's linearisation",
    )
)
