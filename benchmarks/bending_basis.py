"""Which bending basis for the section angle of the exact formulation: a static check.

The quasi-static part of a spinning beam's deflection is the response to distributed loads
(Euler load ∝ ξ, uniform loads) under the centrifugal tension N(ξ) = λ(1 − ξ²)/2, with
λ = ρAΩ²L⁴/EI (86 for Kane's beam at 10 rad/s, 146 for Wu & Haug's). For the uniform
Euler-Bernoulli cantilever (EI = L = 1) the Galerkin solution of

    ∫ v'' δv'' + ∫ N v' δv' = ∫ q δv

is computed in three bases of n functions, and its tip deflection compared with that of 24
integrated Legendre polynomials (converged): the clamped-free modes, the modes with the
last two replaced by the static deflections under a uniform and a linear load
(:func:`fmubeam.modes.corrected_bending_shapes`), and integrated Legendre polynomials
(v = ∫∫ P_{k−1}, spectral). The highest Ritz frequency of each basis (non-rotating, in
units of √(EI/ρAL⁴)) says how stiff an explicit integrator finds it.

    python -m benchmarks bending_basis
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import legendre
from scipy.linalg import eigh

from fmubeam.model.modes import bending_shapes, corrected_bending_shapes

NODES, WEIGHTS = legendre.leggauss(80)
XI, W = (NODES + 1) / 2, WEIGHTS / 2


def integrated_legendre(count: int, xi: np.ndarray) -> np.ndarray:
    """(3, count, points): v, v', v'' of v = ∫₀^ξ∫₀^η P_{k−1}(2ζ − 1)."""
    x = 2 * xi - 1
    out = np.empty((3, count, xi.size))
    for k in range(count):
        unit = np.zeros(k + 1)
        unit[-1] = 1.0
        once = 0.5 * legendre.legint(unit, lbnd=-1)
        twice = 0.5 * legendre.legint(once, lbnd=-1)
        out[:, k] = [legendre.legval(x, twice), legendre.legval(x, once), legendre.legval(x, unit)]
    return out


BASES = {
    "clamped-free modes": lambda n, xi: bending_shapes(n, xi)[:3],
    "modes + 2 static-load shapes": lambda n, xi: corrected_bending_shapes(n, xi)[:3],
    "integrated Legendre": integrated_legendre,
}


def tip_deflection(basis, n: int, tension: float, load) -> float:
    v, slope, curvature = basis(n, XI)
    stiffness = (curvature * W) @ curvature.T + (slope * (W * tension * (1 - XI**2) / 2)) @ slope.T
    coefficients = np.linalg.solve(stiffness, (v * W) @ load(XI))
    return float(coefficients @ basis(n, np.array([1.0]))[0][:, 0])


def highest_frequency(basis, n: int) -> float:
    v, _, curvature = basis(n, XI)
    return float(np.sqrt(eigh((curvature * W) @ curvature.T, (v * W) @ v.T, eigvals_only=True)[-1]))


def main() -> None:
    counts = (4, 6, 8)
    loads = {"Euler load q = ξ": lambda x: x, "uniform load": np.ones_like}
    for tension in (50.0, 150.0):
        for name, load in loads.items():
            exact = tip_deflection(integrated_legendre, 24, tension, load)
            print(f"\nλ = {tension:g}, {name}: relative tip error for n = {counts}")
            for label, basis in BASES.items():
                errors = [abs(tip_deflection(basis, n, tension, load) / exact - 1) for n in counts]
                print(f"  {label:30s}" + "".join(f"{e:10.1e}" for e in errors))
    print(f"\nhighest Ritz frequency for n = {counts}")
    for label, basis in BASES.items():
        print(f"  {label:30s}" + "".join(f"{highest_frequency(basis, n):10.0f}" for n in counts))


if __name__ == "__main__":
    main()
