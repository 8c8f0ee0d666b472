"""An independent reference outside the assumed-modes family: geometrically exact planar
beam finite elements on a spinning hub, integrated by Radau IIA of order 5.

- :func:`simulate_reference`: one run at a given mesh and time step;
- :func:`refinement_study`: separate refinements in space and time with the observed
  orders and the estimated error of the finest run; :func:`convergence_study`,
  :func:`converged_reference`: mesh and step refined together;
- :func:`load_converged`: the converged trajectories stored with the package
  (:data:`CONVERGED_CASES`), read without recomputing;
- :func:`natural_frequencies`, :func:`steady_spin_state`: steady spin without time
  integration;
- :class:`Rod`, :func:`simulate_rod`, :func:`converged_rod`: the 3D rod with torsion,
  unequal bending stiffnesses and a tip body off the axis
  (:mod:`fmubeam.studies.reference.rod`), on any prescribed hub rotation and origin
  acceleration; the motions as closed forms of time shared with the units, and the 3D
  cases, are in :mod:`fmubeam.studies.reference.motions`.

Elements (:mod:`fmubeam.studies.reference.element`): an extensible Euler-Bernoulli (Kirchhoff)
rod with exact strain measures, cubic Hermite interpolation of the hub-frame position and
tangent. Equations (:mod:`fmubeam.studies.reference.solver`): Lagrange's equations in the hub
frame, with the exact centrifugal, Coriolis and Euler terms; for a free hub the spin angle
is one more unknown. Integrators (:mod:`fmubeam.studies.reference.integrators`): Radau IIA
(default, order 5, L-stable) or generalised-α (order 2), Newton with banded solves.

Stored cases (T_s = 15 s, R = 0, from rest, 0–30 s every 0.01 s; 128 elements,
dt = 0.01 s). Estimated errors, largest over 0–30 s, from meshes of 16/32/64/128 elements
(observed order 4.0–4.2) plus steps of 0.04/0.02/0.01 s (observed order 3.3–4.5):

================ ============ ========= ================ ================
case             peak tip v   at t (s)  error tip v (m)  error tip u (m)
================ ============ ========= ================ ================
kane_4           −0.4001158   6.9505    1.2e-10          2.8e-12
kane_6           −0.5737868   6.7619    3.9e-10          6.7e-12
kane_10          −0.8579801   6.4500    2.3e-9           5.4e-11
wu_haug_4        −0.5335931   6.7651    3.1e-10          4.8e-12
wu_haug_10       −1.0830809   6.1680    9.5e-9           2.6e-10
kane_free_hub    −0.3982944   7.1463    3.7e-9           3.5e-11
================ ============ ========= ================ ================

``kane_free_hub``: J = 40 kg·m², driven by τ = 440 N·m·s² · ω̇_Kane(t) (Ω_s = 4 rad/s),
zero after T_s. Method, levels, CPU times and the check of the estimator:
``docs/reference.md``; regenerate with ``benchmarks/reference_data.py``.
"""

from fmubeam.studies.reference.converged import CASES as CONVERGED_CASES
from fmubeam.studies.reference.converged import load_converged
from fmubeam.studies.reference.convergence import (
    converged_reference,
    convergence_study,
    estimate_error,
    refinement_study,
)
from fmubeam.studies.reference.estimates import ConvergenceEstimate, Refinement, RefinementEstimate
from fmubeam.studies.reference.frequencies import (
    SpinFrequencies,
    SteadySpin,
    natural_frequencies,
    steady_spin_state,
)
from fmubeam.studies.reference.integrators import GeneralizedAlpha, RadauIIA
from fmubeam.studies.reference.rod import Rod
from fmubeam.studies.reference.rod_run import RodResult, converged_rod, simulate_rod
from fmubeam.studies.reference.solver import (
    ReferenceResult,
    peak_of,
    simulate_reference,
    steady_spin_coordinates,
)

__all__ = [
    "CONVERGED_CASES",
    "ConvergenceEstimate",
    "GeneralizedAlpha",
    "RadauIIA",
    "ReferenceResult",
    "Refinement",
    "RefinementEstimate",
    "Rod",
    "RodResult",
    "SpinFrequencies",
    "SteadySpin",
    "converged_reference",
    "converged_rod",
    "convergence_study",
    "estimate_error",
    "load_converged",
    "natural_frequencies",
    "peak_of",
    "refinement_study",
    "simulate_reference",
    "simulate_rod",
    "steady_spin_coordinates",
    "steady_spin_state",
]
