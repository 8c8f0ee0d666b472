"""What a beam model says about itself: its one-line description and its summary (what it
was built from), from the request :func:`fmubeam.model.assembly.build_model` checked."""

from __future__ import annotations

from typing import TYPE_CHECKING

from fmubeam.model.axial import DYNAMIC, QUASI_STATIC
from fmubeam.model.contract import BeamSummary

if TYPE_CHECKING:
    from fmubeam.model.contract import Mechanics
    from fmubeam.model.formulations.context import BeamSymbols
    from fmubeam.model.request import Request


def describe(request: Request) -> str:
    """One line saying what the model is: beam, formulation, hub, modes and additions."""
    hub, spec, beam = request.hub, request.spec, request.beam
    na, nv, nw = request.counts
    extras = [
        phrase
        for phrase, present in (
            ("a body at the tip", beam.tip),
            ("Kelvin-Voigt damping", beam.damping),
            ("mounted on a bus", hub.mount),
            ("torsion", request.modes.torsion or None),
        )
        if present is not None
    ]
    driven = " driven by the rigid spin-up torque" if hub.drive_type.adds_rigid_torque else ""
    return (
        f"{beam.name} beam, {spec.key} formulation ({spec.school}), {hub.kind} hub{driven}"
        f", modes: {nv} in-plane, {nw} out-of-plane, {na} axial"
        + "".join(f", {phrase}" for phrase in extras)
    )


def summarize(
    request: Request, symbols: BeamSymbols, mechanics: Mechanics, fixed: dict[str, float]
) -> BeamSummary:
    """What the model was built from, for reports and linearisation."""
    na, nv, nw = request.counts
    return BeamSummary(
        formulation=request.spec.key,
        hub_kind=request.hub.kind,
        beam=request.beam.name,
        inplane=nv,
        outofplane=nw,
        axial=na,
        torsion=request.modes.torsion,
        axial_basis=symbols.axial_basis,
        axial_field=(QUASI_STATIC if mechanics.algebraic else DYNAMIC).name if na else None,
        fixed=fixed,
        tip=request.beam.tip,
        damping=request.beam.damping,
        mount=request.hub.mount,
    )
