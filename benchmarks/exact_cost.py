"""Run cost of `exact`: its stretch condensed or as states, its mechanics as MX or SX code,
and its number of mass points, against `kane`.

The measurement is that of ``benchmarks/cured_cost.py`` (its functions): each unit is built
for Kane's spin-up profile (R = 0, outputs tip.u, tip.v) and run for 30 s (output every
0.01 s) on Wu & Haug's beam spun up to 10 rad/s, set at run time; per solver the cheapest
setting whose solver error (largest |tip.v| difference against the same unit with Radau IIA
at rtol = atol = 1e-11) is at most 1e-6 m is kept, its CPU time the least of five rounds
that run every unit in turn; the model error is the largest |tip.v error| against the
converged reference over the five benchmark cases (Radau at 1e-10).

Levers, one at a time from what `exact` was before to its default now, with 4 and 6
bending functions and 3 axial strain functions:

- the stretch condensed (algebraic, solved inside every right-hand side) or as states;
- the mass-point mechanics as an MX graph (loops, calls) or straight-line SX code;
- 12 mass points (the rule before: twice the functions, at least 12) or the functions + 4
  (at least 8).

    python -m benchmarks exact_cost [--csv PATH]

writes benchmarks/results/exact_cost.csv and prints the table of benchmarks/README.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from benchmarks.cured_cost import Variant, measure_grid
from benchmarks.outputs import RESULTS_DIR
from fmubeam.model.modes import Modes

VARIANTS = (
    Variant("condensed, MX, 12 points (before)", expand=False, axial_field="quasi_static",
            points=12),
    Variant("states, MX, 12 points", expand=False, axial_field="dynamic", points=12),
    Variant("states, SX, 12 points", axial_field="dynamic", points=12),
    Variant("states, SX, functions + 4 points (default)"),
)  # fmt: skip
KANE = ("kane", Modes(inplane=6, axial=4), Variant("modal SX (as shipped)"), False)


def grid() -> list[tuple[str, Modes, Variant, bool]]:
    """kane 6 + 4 (the scale of the ratios), then `exact` 4 + 3 and 6 + 3 in every variant."""
    runs = [KANE]
    for n in (4, 6):
        for variant in VARIANTS:
            runs.append(("exact", Modes(inplane=n, axial=3, axial_field=variant.axial_field),
                         variant, True))  # fmt: skip
    return runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--csv", type=Path, default=RESULTS_DIR / "exact_cost.csv")
    args = parser.parse_args()
    measure_grid(grid(), args.csv)


if __name__ == "__main__":
    main()
