"""The conventional linear model: premature linearisation (Sharf §1, DF-1 / linear).

The three elastic translations u, v, w are expanded in modes (Eq. 3) and the strain energy
uses the linear axial strain ε = u'. Because the kinetic energy of Eq. (17) is then exact
but the transverse displacements never feed the axial strain, no term stiffens the beam:
the centrifugal softening Ω²∫ρv² remains and the in-plane tip deflection diverges once the
spin passes the first bending frequency, the failure Kane, Ryan and Banerjee exposed.

Torsion (opt-in, ``Modes.torsion``) is the shared linear twist of
:func:`fmubeam.model.energies.twist_energies`; here exact for the twist itself (the model
is linear, the tip body kept to second order), with no twist–bending coupling but the
body's.
"""

from .base import Formulation, register

CONVENTIONAL = register(
    Formulation(
        key="conventional",
        school="linear elasticity, premature linearisation",
        reference="Kane, Ryan & Banerjee 1987 (the model they criticise); Sharf Eq. 3",
        classification="DF-1 / linear",
        axial="displacement",
        axial_coordinate="u",
        axial_strain="linear",
        stiffening_enters="nothing",
        character="linear; diverges for spin above the first bending frequency",
        stiffens=False,
    )
)
