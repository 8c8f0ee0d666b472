"""Model Exchange under an importer's defaults: the unit's description says how stiff its
state equations are, and the non-stiff form (the axial field quasi-static) of every
formulation runs Kane's spin-up under FMPy's CVode at the error of the Co-Simulation unit."""

from __future__ import annotations

import re

import fmpy
import numpy as np
import pytest

from fmubeam.fmu import build_fmu
from fmubeam.fmu.build import generate_unit_sources
from fmubeam.fmu.defaults import (
    EXACT_MODEL_EXCHANGE_RTOL,
    RK4_STABLE,
    largest_eigenvalue,
    model_exchange_rtol,
)
from fmubeam.model.assembly import build_model
from fmubeam.model.formulations.base import REGISTRY
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.studies.reference import load_converged


def spinup_model(formulation: str, field: str):
    """Kane's spin-up to 4 rad/s with 4 bending modes, the axial field as ``field`` (1 rod
    mode, or 3 strain functions for the strain basis of exact, hanagud_sarkar, nonlinear)."""
    axial = 3 if formulation in ("exact", "hanagud_sarkar", "nonlinear") else 1
    modes = Modes(inplane=4, axial=axial, axial_field=field)
    return build_model(formulation, "kane1987", HubMotion(kind="spinup"), modes, outputs=("tip.v",))


def kane_model(field: str):
    return spinup_model("kane", field)


def description_of(model) -> str:
    text = generate_unit_sources(model).model_description
    return re.search(r'description="([^"]*)"', text).group(1)


def test_the_description_says_what_model_exchange_costs() -> None:
    """With the axial field as states the explicit step bound is that of the axial mode
    (2.5 / |λ|, |λ| near Kane's first axial frequency, 759 rad/s) and the description names
    the non-stiff form; quasi-static, the bound is the bending modes' and no advice."""
    for field, advice in (("dynamic", True), ("quasi_static", False)):
        model = kane_model(field)
        text = description_of(model)
        bound = RK4_STABLE / largest_eigenvalue(model)
        assert f"explicit solver needs steps below {bound:.2g} s" in text
        assert ("axial_field = quasi_static" in text) == advice


def test_exact_units_without_axial_states_carry_the_tolerance_an_importer_needs() -> None:
    """The DefaultExperiment tolerance, which FMPy's simulate_fmu takes when given none, is
    tighter for exact's quasi-static form (its model error is far below the truncated
    formulations'); units with stiff axial states keep the solver's default (their
    Co-Simulation runs unchanged), and so do the truncated formulations."""

    exchange = spinup_model("exact", "quasi_static")
    text = generate_unit_sources(exchange).model_description
    default_experiment = re.search(r'DefaultExperiment[^>]*tolerance="([^"]*)"', text)
    assert float(default_experiment.group(1)) == EXACT_MODEL_EXCHANGE_RTOL
    assert 'name="solver.rtol"' in text and model_exchange_rtol(exchange) is not None
    assert model_exchange_rtol(spinup_model("exact", "dynamic")) is None
    assert model_exchange_rtol(kane_model("quasi_static")) is None


def errors_under_fmpy_defaults(path, unit_for_co_simulation=None) -> dict[str, float]:
    """The largest |tip.v error| against the converged reference of ``path`` in Model
    Exchange and of ``unit_for_co_simulation`` (default: the same) in Co-Simulation, both
    through simulate_fmu with its default options over the 30 s spin-up."""
    reference = load_converged("kane_4")
    errors = {}
    for fmi_type, unit in (("CoSimulation", unit_for_co_simulation or path),
                           ("ModelExchange", path)):  # fmt: skip
        result = fmpy.simulate_fmu(unit, stop_time=30.0, fmi_type=fmi_type, output=["tip.v"])
        assert result["time"][-1] == pytest.approx(30.0)
        exact = np.interp(result["time"], reference.t, reference.tip_v)
        errors[fmi_type] = float(np.max(np.abs(result["tip.v"] - exact)))
    return errors


# "The same error": CVode's integration error adds at most a quarter of the model's own
# error (what the Co-Simulation unit shows: its solver's error is below 1e-6 of the peak
# deflection by the unit's default accuracy, three orders below the model errors here).
SAME_ERROR = 1.25


@pytest.mark.slow  # a cold build of the condensed code: 5 s on an idle machine, 12 s loaded
def test_exact_model_exchange_with_fmpy_defaults_meets_the_model_error(fmu_cache_dir) -> None:
    """exact's quasi-static unit (model error 3.3e-6 m on this case, docs/accuracy.md) through
    FMPy's CVode with its defaults: no failure to 30 s, the error of Co-Simulation (at the
    solver's default tolerance of 1e-6 CVode would be 1e-4 m off)."""
    path = build_fmu(spinup_model("exact", "quasi_static"), cache_dir=fmu_cache_dir)
    errors = errors_under_fmpy_defaults(path)
    assert errors["ModelExchange"] < SAME_ERROR * errors["CoSimulation"]


@pytest.mark.slow
@pytest.mark.parametrize("formulation", sorted(REGISTRY))
def test_every_model_exchange_form_runs_with_fmpy_defaults(formulation, fmu_cache_dir) -> None:
    """FMPy's simulate_fmu(fmi_type="ModelExchange") with its default options integrates
    each formulation's non-stiff unit (axial field quasi-static) over the 30 s spin-up
    without a solver failure, at the error against the converged reference that the shipped
    unit (axial field as states) has in Co-Simulation. `conventional` diverges without
    geometric stiffening (1e10 m in both): only the run to 30 s is checked."""
    exchange = build_fmu(spinup_model(formulation, "quasi_static"), cache_dir=fmu_cache_dir)
    shipped = build_fmu(spinup_model(formulation, "auto"), cache_dir=fmu_cache_dir)
    errors = errors_under_fmpy_defaults(exchange, shipped)
    if REGISTRY[formulation].stiffens:
        assert errors["ModelExchange"] < SAME_ERROR * errors["CoSimulation"]


def test_the_model_exchange_form_of_a_scene_has_no_axial_states() -> None:
    """``fmubeam build --model-exchange`` builds Scene.model_exchange_form(): the same beam,
    motion and modes with the axial field quasi-static, the units named apart."""
    from fmubeam.studies.scenes import load_scene

    scene = load_scene("kane_spinup").only(["kane", "exact"])
    form = scene.model_exchange_form()
    for key in ("kane", "exact"):
        shipped, exchange = scene.model(key), form.model(key)
        assert exchange.name == f"kane_spinup_me_{key}"
        assert shipped.summary.axial_field == "dynamic"
        assert exchange.summary.axial_field == "quasi_static"
        assert len(exchange.states) == len(shipped.states) - 2 * shipped.summary.axial


def test_the_straight_line_condensed_equations_are_the_mx_ones(monkeypatch) -> None:
    """The condensed right-hand side and outputs expanded to SX (symbolic QR) give the MX
    code's values (QR with pivoting) at a deflected, spinning state, to rounding."""
    import casadi as ca

    from fmubeam.model import point_assembly

    def evaluate(model) -> np.ndarray:
        f = ca.Function("f", [model.t, model.x, model.u, model.p], [model.xdot, model.y])
        x = [0.05 / (1 + i) for i in range(len(model.states))]
        p = [v.start for v in model.parameters]
        return np.concatenate([np.ravel(np.asarray(r)) for r in f(12.0, x, [], p)])

    straight = spinup_model("exact", "quasi_static")
    monkeypatch.setattr(point_assembly, "EXPAND_CONDENSED", False)
    mx = spinup_model("exact", "quasi_static")
    arguments = [straight.t, straight.x, straight.u, straight.p]
    assert ca.Function("f", arguments, [straight.xdot]).n_instructions() < 10  # one SX call
    arguments = [mx.t, mx.x, mx.u, mx.p]
    assert ca.Function("f", arguments, [mx.xdot]).n_instructions() > 10  # the MX graph
    expected = evaluate(mx)
    np.testing.assert_allclose(evaluate(straight), expected, rtol=1e-9, atol=1e-12)
