"""Peers of fmubeam's units outside fmubeam: general multibody codes run on the same cases.

:mod:`exudyn_ancf`: Exudyn with ANCF cable elements on the spin-up benchmarks.
"""
