"""Error budgets kept on the shipped scenes: the unit each budget picks, built and run as
``fmubeam build SCENE --error-budget B`` and ``fmubeam simulate`` make and run it, is
compared with the scene's converged reference (not with the measurement that picked it)."""

from __future__ import annotations

import pytest

from fmubeam.studies import metrics
from fmubeam.studies.recommend import BUDGET_MARGIN, measurements, reference_case, within_budget
from fmubeam.studies.reference import load_converged
from fmubeam.studies.scenes import build_scene_units, load_scene, simulate_scene

TABLE_BUDGETS = sorted({float(b) for table in measurements()["cases"].values() for b in table})


def test_the_table_covers_the_micrometre_and_the_scenes_stop_time() -> None:
    """A 1e-6 m row measured on both of Kane's rates, over the 30 s the scenes run, each
    pick within half its budget."""
    table = measurements()
    assert table["stop_time"] >= load_scene("kane_spinup_omega10").stop_time
    assert min(TABLE_BUDGETS) <= 1e-6
    for case in ("kane_spinup_Omega4", "kane_spinup_Omega10"):
        entry = table["cases"][case]["1e-06"]
        assert entry["reachable"] and entry["formulation"] == "exact"
        assert entry["max_error_m"] <= BUDGET_MARGIN * 1e-6


def pick_error(scene_name: str, budget: float, only: list[str] | None = None) -> float:
    """Largest |tip.v − reference| of the unit the budget picks for the scene, over the
    scene's run."""
    scene = load_scene(scene_name)
    scene = scene.only(only) if only else scene
    reference = load_converged(reference_case(scene))
    reduced, _ = within_budget(scene, budget)
    (unit,) = simulate_scene(reduced, build_scene_units(reduced)).values()
    return metrics.max_difference(
        unit.result["time"], unit.result["tip.v"], reference.t, reference.tip_v
    )


@pytest.mark.slow
@pytest.mark.parametrize("scene_name", ["kane_spinup", "kane_spinup_omega10"])
def test_every_tabulated_budget_is_kept_on_the_shipped_scene(scene_name: str) -> None:
    """Kane's beam at 4 and 10 rad/s: the shipped table's pick for each of its budgets."""
    for budget in TABLE_BUDGETS:
        assert pick_error(scene_name, budget) <= budget, f"budget {budget:g} m"


@pytest.mark.slow
@pytest.mark.parametrize("budget", [1e-5, 1e-6])
def test_a_budget_measured_on_demand_is_kept_on_wu_and_haugs_scene(budget: float) -> None:
    """Wu & Haug's beam (no shipped table: measured on demand against ``wu_haug_4``), down
    to the micrometre with ``exact``."""
    assert pick_error("wu_haug_spinup", budget, only=["exact"]) <= budget
