"""The geometrically exact beam: exact kinematics of the axis, no membrane locking.

Not one of Sharf's schools: the beam of Reissner (1972) and Simo & Vu-Quoc (1986) without
shear (a Kirchhoff rod), discretised by its section angle. With X the arc length of the
undeformed axis, ψ(X) the angle of the axis tangent in the plane of spin and ε(X) the
stretch of the axis, the hub-frame position of the axis is

    r(X) = (R, 0) + ∫₀ˣ (1 + ε)(cos ψ, sin ψ) dξ,

so |r'| − 1 = ε and the curvature is κ = dψ/dX, both exactly, for any deflection. The
strain energy is that of the extensible Kirchhoff rod,

    U = ½∫EA ε² dX + ½∫EI κ² dX,

the same as the in-package reference's (ε = |r'| − 1, κ = dφ/dX), and T = ½∫ρ|ṙ + ω × r|²
is untruncated. Nothing is expanded in the deflection: no foreshortening approximation, no
moderate-rotation strain, no premature linearisation. Out of plane, θ(X) is the angle of
the tangent above the plane of spin, r' = (1 + ε)(cos θ cos ψ, cos θ sin ψ, sin θ) and the
bending energy is ½∫EI_z (cos θ ψ')² + EI_y θ'² dX: the axis and its stretch are exact, the
curvatures are those of the section frame that follows the tangent without twisting about
it, which is exact for EI_y = EI_z; with unequal stiffnesses the coupling to torsion (twist
ψ' sin θ, second order in the out-of-plane angle) is neglected, as every formulation here
neglects torsion and the rotary inertia of the section. So: exact in the plane of spin;
out of it exact kinematics and exact curvature to second order in θ, where the other
formulations truncate the kinematics at second order in w.

Discretisation (:mod:`fmubeam.model.pointwise`): ψ = Σ φⱼ'(ξ) q_vⱼ / L and θ = Σ φⱼ'(ξ) q_wⱼ / L,
so for small deflection q_vⱼ are modal coordinates of v (the states keep the names q.v[j]);
ε = s' with the stretch s = Σ sin((2i − 1)πξ/2) q_sᵢ. The bending functions φⱼ are the
clamped-free modes with the last two replaced by the static deflections under a uniform and
a linearly growing load (:func:`fmubeam.model.modes.corrected_bending_shapes`; modes only below
three functions). Why: the mode series of a deflection under distributed load converges
only like n⁻⁴, and a spinning beam's quasi-static deflection is exactly that, under tension.
In the static check of ``benchmarks/bending_basis.py`` (Euler load, tension of Wu & Haug's
beam at 10 rad/s) 8 functions leave a relative tip error of 1.9e-4 with modes, 9.0e-7 with
the corrected basis and 3.9e-7 with integrated Legendre polynomials, whose highest
frequency is however 2591 against 928 and 555 (units √(EI/ρAL⁴)): the corrected basis is
nearly as accurate as the polynomial one at a third of its stiffness for explicit solvers.
The energies are evaluated at a Gauss-Legendre rule of 4 points more than the bending
functions (at least 8), the position by the rule's spectral running integral; cos and sin are not
polynomials, so there are no modal tensors: the energies are SX expressions at the points,
and the equations of motion are the same Lagrange equations written for mass points
(:func:`fmubeam.model.pointwise.point_mechanics`, checked against CasADi's differentiation of T).

Measured against the converged reference shipped with the package (``docs/accuracy.md``,
``benchmarks/accuracy.py``: max |tip.v error| over 0–30 s, Kane's beam at Ω_s = 4, 6,
10 rad/s and Wu & Haug's at 4, 10; 3 axial strain functions as states, Radau IIA at
1e-10): at most 1.3e-4 m with 4 bending functions (Wu & Haug's beam at 10 rad/s; 4.1e-5 m
on Kane's at 10 rad/s, at most 9.1e-6 m on the other three cases), 3.5e-6 m with 6,
2.9e-7 m with 8, 1.1e-7 m with 10 and 9.9e-8 m with 12. tip.u is within 1.0e-6 m from 6
functions on, the error of the 3 axial strain functions. With the stretch condensed
(below) tip.v is the same to two digits with 4 and 6 functions and 3.1e-7 m with 8, tip.u
within 1.3e-6 m: the condensation drops the stretch's inertia.

The stretch carries frequencies far above the bending ones (its first near
(π/2)√(EA/ρA)/L, about 1000 rad/s on Wu & Haug's beam), so by default (``axial_field =
"auto"``) its coordinates are stiff states, for the implicit solver the unit then starts
with (Radau IIA, :mod:`fmubeam.fmu.defaults`), and the mechanics are straight-line code:
one right-hand side with 4 + 1 functions costs about 2 µs, a 30 s spin-up at 1e-5 m a few
milliseconds (``benchmarks/README.md``). ``axial_field = "quasi_static"`` makes them
algebraic unknowns solved inside the equations (:mod:`fmubeam.model.condensation`): an
explicit, non-stiff ODE of the bending coordinates, for explicit solvers, at about ten
times the cost of one right-hand side.

A body at the tip, Kelvin–Voigt damping and a mount on a bus are carried by the mass points
as well. The body sits at the exact tip position (the running integral at ξ = 1) with the
exact tip angles ψ(L), θ(L) of the section-angle fields, in the section of the torsionally
rigid beam: the twist-free frame Rz(ψ)Ry(−θ) of the tangent turns about it at the rate ψ'
sin θ along the bent axis, the section does not, so the body's axes are Rz(ψ)Ry(−θ)Rx(χ)
with χ = −∫₀ᴸ ψ' sin θ dX (by the quadrature of the points;
:func:`fmubeam.model.pointwise._rigid_twist`). A moment about the tangent, such as that of
a panel off the axis accelerated across it, then reaches the bending: on Kane's spin-up
with a 5 kg panel 0.5 m above the axis, 6 + 6 functions put ``tip.w`` within 5.6e-6 m of
the 3D reference rod with GJ = 1000 EI over 0–15 s, 2.2e-3 m without χ
(``tests/test_appendage.py``). Without torsion the bending energy keeps the twist-free
frame's curvatures (χ along the axis would turn them where EI_y ≠ EI_z). The body's kinetic
energy and the potential of the origin's acceleration on it are untruncated
(``body_kinetic_order`` is None), and its Lagrange equations, derived by CasADi in the
tip's coordinates (P, ψ, θ, χ), reach q through their Jacobian
(:func:`fmubeam.model.tip.body_equations`). With a body of some mass or inertia the last
four bending functions (of four or more) are the static deflections under a tip force, a
tip moment and the two distributed loads, and the strain functions are the slopes of
sin(iπξ/2), some non-zero at the tip, where the body's tension acts: with six functions the
first frequency of Kane's beam carrying half its own mass at the tip is within 8.1e-12 of
the frequency equation (``tests/test_appendage.py``; six clamped-free modes in ``kane``:
4.3e-5). The damping acts on the rates of the curvatures of the bending energy, D = ½∫(EI_z
(d/dt(cos θ ψ'))² + EI_y θ̇'²) dX, with the force −η ∂D/∂q̇, so that at rest every bending
mode decays at ζω = ηω²/2 as in the modal formulations. A mount changes only the motion of
the root the mass points see and the axes of the loads (:mod:`fmubeam.model.mount`).

Torsion, opt-in (``Modes.torsion`` = N twist functions, a beam with ``GJ`` and ``rhoIp``,
both bending planes; :mod:`fmubeam.model.twist`): a twist field φ = Σ φᵢ(ξ) q_φᵢ with
φᵢ = sin((2i − 1)πξ/2), the last two replaced by ξ − ξ²/2 and ξ when a body is at the tip
(the twists under a uniform and a tip torque: the shaft modes have no slope at the tip and
converge like 1/n there). The
material frame is Rz(ψ)Ry(−θ)Rx(χ + φ) with χ(X) = −∫₀ˣ ψ' sin θ (running integral at the
points); its curvatures are exactly κ₁ = φ', κ₂ = −θ' cos β + ψ' cos θ sin β,
κ₃ = θ' sin β + ψ' cos θ cos β (β = χ + φ), and U = ½∫(EA ε² + GJ κ₁² + EI_y κ₂² + EI_z κ₃²)
with unequal EI_y = ``EI_w``, EI_z = ``EI``. The section's rotary inertia about the
tangent adds ½∫ρI_p ω₁² with ω₁ = Ω·t + ψ̇ sin θ + χ̇ + φ̇, the tip body sits on the material
tip section (its sixth tip coordinate is χ(L) + φ(L), so its offset and inertia couple
bending and twist exactly) and ``tip.twist`` = χ(L) + φ(L). Exact: kinematics, strain
measures, the torsional inertia, the body. Not exact or not modelled: the Gauss rule and
the bases (discretisation), the bending rotary inertia (as in every Euler–Bernoulli
formulation here), damping of the twist (η acts on the twist-free frame's bending
curvatures), torsion with a free hub or condensed stretch (refused). Measured: the shaft
with a tip inertia, (ωL/c) tan(ωL/c) = ρI_p L / I_tip, within 1e-11 with 4 twist functions
(2.6 % with the four shaft modes alone); the static tip twist under an offset body's torque
T L / GJ to 1e-7; Kane's spin-up with a 5 kg panel 0.5 m above the axis against the
converged 3D rod (estimated error 5.5e-6 m in v), 6 + 6 bending and 4 twist functions:
for GJ = EI/1.3 tip.v 1.8e-6 m, tip.w 5.9e-8 m, tip.u 1.7e-7 m, tip.twist 1.1e-8 rad (peak
9.5e-3 rad); for GJ = EI/10 1.8e-6 m, 5.9e-8 m, 1.7e-7 m and 6.1e-8 rad (peak 0.079 rad);
for GJ = EI/10 with EI_y = 10 EI_z 1.0e-6 m, 1.3e-6 m, 1.1e-7 m and 1.2e-7 rad
(peak 0.092 rad), where with the shaft modes and ξ alone w was 1.4e-4 m off (1.0e-5 m with
8 twist functions): the torque that (EI_y − EI_z) κ₂κ₃ spreads along the span is what
ξ − ξ²/2 takes. On a rest-to-rest slew of 1 rad in 10 s about the hub axis (1, 1, 1)/√3
with the root 1 m from the hub's centre (0–15 s, the motion prescribed as closed forms of
time, :mod:`fmubeam.studies.reference.motions`) the same basis is within 8.1e-8 m (v),
5.0e-8 m (w) and 1.0e-7 rad (twist, peak 1.3e-3 rad) for GJ = EI/1.3, 8.4e-8 m, 5.0e-8 m
and 9.5e-8 rad (peak 9.5e-3 rad) for GJ = EI/10, and 1.1e-7 m, 1.2e-8 m and 1.1e-7 rad
(peak 9.1e-3 rad) with EI_y = 10 EI_z; tip.u within 7e-10 m (``tests/test_torsion.py``).
"""

from .base import Formulation, register
from .context import BeamEnergies, BeamSymbols


def exact_energies(symbols: BeamSymbols) -> BeamEnergies:
    """The energies stage: the beam as mass points with the exact kinematics (imported on
    use: :mod:`fmubeam.model.pointwise` itself uses this package's types)."""
    from fmubeam.model.pointwise import strain_basis_energies

    return strain_basis_energies("exact")(symbols)


EXACT = register(
    Formulation(
        key="exact",
        school="geometrically exact beam (Reissner; Simo & Vu-Quoc), beyond Sharf's list",
        reference="Reissner 1972; Simo & Vu-Quoc 1986; exact Kirchhoff rod",
        classification="section angle and stretch / exact",
        axial="angle",
        axial_coordinate="s",
        axial_strain="exact",
        stiffening_enters="exact kinematics r' = (1 + ε)(cos ψ, sin ψ), κ = ψ'",
        character="nonlinear, exact; stretch as stiff states (implicit solver)",
        energies=exact_energies,
    )
)
