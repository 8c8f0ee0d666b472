"""FMI 2.0 and FMI 3.0 units (Co-Simulation and Model Exchange in one binary) from a
:class:`Model`.

from fmubeam.fmu import build_fmu
path = build_fmu(model)                 # an FMI 2.0 unit, cached by content hash
path = build_fmu(model, fmi_version=3)  # an FMI 3.0 unit (array variables)
path = build_fmu(model, "beam.fmu", solver=SolverSettings(method=SolverMethod.RADAU5))
"""

from fmubeam.fmu.build import (
    CacheNotWritableError,
    FmuBuildError,
    UnitSources,
    build_fmu,
    cache_key,
    compile_binary,
    generate_unit_sources,
    write_fmu,
)
from fmubeam.fmu.cache import cache_summary, clear_cache, default_cache_dir
from fmubeam.fmu.cost import BuildCost, BuildTooLargeError, estimate_build_cost
from fmubeam.fmu.solver import (
    SOLVER_PARAMETER_NAMES,
    SOLVER_PARAMETERS,
    SolverMethod,
    SolverSettings,
)
from fmubeam.fmu.toolchain import CompilerNotFoundError, find_c_compiler, fmi_headers_dir

__all__ = [
    "SOLVER_PARAMETERS",
    "SOLVER_PARAMETER_NAMES",
    "BuildCost",
    "BuildTooLargeError",
    "CacheNotWritableError",
    "CompilerNotFoundError",
    "FmuBuildError",
    "SolverMethod",
    "SolverSettings",
    "UnitSources",
    "build_fmu",
    "cache_key",
    "cache_summary",
    "clear_cache",
    "compile_binary",
    "default_cache_dir",
    "estimate_build_cost",
    "find_c_compiler",
    "fmi_headers_dir",
    "generate_unit_sources",
    "write_fmu",
]
