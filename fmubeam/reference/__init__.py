"""An independent reference outside the assumed-modes family: geometrically exact planar
beam finite elements on a spinning hub, integrated by the generalised-α method."""

from fmubeam.reference.solver import (
    ConvergenceEstimate,
    GeneralizedAlpha,
    ReferenceResult,
    simulate_reference,
    steady_spin_coordinates,
)

__all__ = [
    "ConvergenceEstimate",
    "GeneralizedAlpha",
    "ReferenceResult",
    "simulate_reference",
    "steady_spin_coordinates",
]
