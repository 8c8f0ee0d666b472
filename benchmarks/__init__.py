"""fmubeam's benchmarks: every speed and accuracy goal, measured by code.

Run one with the entry point, from the repository's root::

    python -m benchmarks                          # the list, one line each
    python -m benchmarks NAME [--quick] [...]     # one benchmark (its own options follow)
    python -m benchmarks NAME --update-results    # rewrite the tracked results and docs

Results go to ``out/benchmarks/`` (untracked) unless ``--results DIR`` or
``--update-results`` says otherwise, each file stamped with the commit, machine, load and
date it was measured on (:mod:`benchmarks.outputs`). The modules import each other as
``benchmarks.common`` and so on: no ``sys.path`` changes.
"""
