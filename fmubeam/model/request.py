"""What :func:`fmubeam.model.assembly.build_model` is asked to build, once checked: the
formulation, beam, hub motion, modes, outputs and fixed values, and what follows from them
(the axial basis "auto" takes, the coordinate counts). Its own module so that the stages
that read it (the assembly, the model's description and summary) need not import each
other."""

from __future__ import annotations

from dataclasses import dataclass, replace

from fmubeam.model.axial import AUTO, AxialBasis, axial_basis
from fmubeam.model.beam import BeamProperties
from fmubeam.model.formulations.base import Formulation
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.model.pointwise import KINEMATICS, AxialTreatment, axial_treatment


@dataclass(frozen=True)
class Request:
    """What to build, checked."""

    spec: Formulation
    beam: BeamProperties
    hub: HubMotion
    modes: Modes
    outputs: tuple[str, ...] | None
    name: str | None
    fixed: dict[str, float]

    @property
    def free(self) -> bool:
        return self.hub.type.free

    @property
    def treatment(self) -> AxialTreatment:
        """The axial basis and whether the axial coordinates are states ("auto" resolved by
        :meth:`fmubeam.model.axial.AutoBasis.choose`)."""
        return axial_treatment(self.spec, replace(self.modes, axial_basis=self.auto_basis[0].name))

    @property
    def auto_basis(self) -> tuple[AxialBasis, str | None]:
        """The requested basis, or the one "auto" takes and why when not its plain default."""
        requested = axial_basis(self.modes.axial_basis)
        if not requested.automatic:
            return requested, None
        appended = self.modes.torsion > 0 or any(
            x is not None for x in (self.beam.tip, self.beam.damping, self.hub.mount)
        )
        loaded = self.beam.tip is not None and self.beam.tip.mass > 0
        strain = self.spec.axial_strain
        return AUTO.choose(strain, strain in KINEMATICS, appended, loaded)

    @property
    def counts(self) -> tuple[int, int, int]:
        """Axial, in-plane and out-of-plane coordinates."""
        na = self.modes.axial if self.spec.has_axial_field else 0
        return na, self.modes.inplane, self.modes.outofplane
