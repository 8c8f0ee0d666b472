"""An independent reference outside the assumed-modes family: geometrically exact planar
beam finite elements on a spinning hub, integrated by the generalised-α method.

- :func:`simulate_reference`: one run at a given mesh and time step;
- :func:`convergence_study`, :func:`converged_reference`: refined runs with their own
  error estimate;
- :func:`natural_frequencies`, :func:`steady_spin_state`: steady spin without time
  integration.
"""

from fmubeam.reference.convergence import (
    converged_reference,
    convergence_study,
    estimate_error,
)
from fmubeam.reference.frequencies import (
    SpinFrequencies,
    SteadySpin,
    natural_frequencies,
    steady_spin_state,
)
from fmubeam.reference.solver import (
    ConvergenceEstimate,
    GeneralizedAlpha,
    ReferenceResult,
    peak_of,
    simulate_reference,
    steady_spin_coordinates,
)

__all__ = [
    "ConvergenceEstimate",
    "GeneralizedAlpha",
    "ReferenceResult",
    "SpinFrequencies",
    "SteadySpin",
    "converged_reference",
    "convergence_study",
    "estimate_error",
    "natural_frequencies",
    "peak_of",
    "simulate_reference",
    "steady_spin_coordinates",
    "steady_spin_state",
]
