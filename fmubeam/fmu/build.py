"""Turn a Model into an FMI unit (.fmu): sources, compilation, packaging, cache.

``build_fmu(model)`` generates the C code of the equations, adds the generic wrapper from
``fmubeam/fmu/c``, compiles one shared library serving Co-Simulation and Model Exchange,
and zips it with modelDescription.xml and the sources. ``fmi_version`` is 2 (FMI 2.0, the
default) or 3 (FMI 3.0: ``fmi3_unit.c`` over the same core, solvers and equations, array
variables, and ``sources/buildDescription.xml``). Units are cached by a hash of everything
that goes into them, so an unchanged model is never rebuilt.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import functools
import hashlib
import logging
import os
import re
import shlex
import shutil
import signal
import subprocess
import tempfile
import time
import uuid
import zipfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any, TypeVar
from xml.etree import ElementTree as ET

import casadi

from fmubeam.fmu import fmi3
from fmubeam.fmu.cache import CACHE_ENV, default_cache_dir, read_checksum
from fmubeam.fmu.codegen import (
    EQUATIONS_NAME,
    generate_equations,
    jacobian_pattern,
    model_dependencies,
    second_order_half,
)
from fmubeam.fmu.config import CONFIG_HEADER, config_header
from fmubeam.fmu.cost import BuildCost, check_build_cost, estimate_build_cost
from fmubeam.fmu.defaults import choose_solver, model_exchange_note, model_exchange_rtol
from fmubeam.fmu.description import model_description_xml
from fmubeam.fmu.files import atomic_file, locked
from fmubeam.fmu.processes import run_isolated, signals_deferred
from fmubeam.fmu.solver import METHODS_HEADER, SolverSettings, methods_header
from fmubeam.fmu.toolchain import (
    COMPILE_FLAGS,
    FMI_HEADER_VERSIONS,
    LIBRARIES,
    LINK_FLAGS,
    compiler_identity,
    find_c_compiler,
    fmi_headers_dir,
    fmubeam_version,
    platform_folder,
    toolchain_identity,
)
from fmubeam.fmu.variables import unit_variables
from fmubeam.model.contract import Model

log = logging.getLogger(__name__)
T = TypeVar("T")

FMI_VERSIONS = (2, 3)
# The core every wrapper includes (unit_core.c includes its parts and ode_solvers.c, which
# includes its methods), split by concern.
CORE_PARTS = (
    "unit_equations.c",
    "unit_lifecycle.c",
    "unit_values.c",
    "unit_start_values.c",
    "unit_state.c",
    "unit_stepping.c",
)
SOLVER_PARTS = ("ode_explicit.c", "ode_radau5.c")
SHARED_WRAPPER_FILES = ("unit_core.c", *CORE_PARTS, "ode_solvers.c", *SOLVER_PARTS, "ode_solvers.h")
WRAPPER = {2: "fmi2_unit.c", 3: "fmi3_unit.c"}  # the FMI functions of each version
WRAPPER_FILES = (WRAPPER[2], *SHARED_WRAPPER_FILES)
# Sources included by another one (the wrapper includes the core, the core the solvers, so
# that they are static): not compiled on their own.
INCLUDED_SOURCES = tuple(n for n in SHARED_WRAPPER_FILES if n.endswith(".c"))
GUID_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"
DATE_PLACEHOLDER = "1970-01-01T00:00:00Z"
BUILD_NOTE = "BUILD.txt"
# Code generation estimated to take longer runs in a child process (the fork and the
# transfer of the sources cost 28-54 ms, measured at a load average of 13).
ISOLATE_ABOVE_SECONDS = 1.0


class FmuBuildError(RuntimeError):
    """The C compiler rejected a unit's sources."""


class CacheNotWritableError(PermissionError):
    """The unit cache directory cannot be written and holds no valid copy of the unit."""


@dataclass(frozen=True)
class UnitSources:
    """Everything a unit is made of, before compilation."""

    model_identifier: str
    guid: str
    files: dict[str, str]  # file name in sources/ -> text
    model_description: str  # with DATE_PLACEHOLDER as generationDateAndTime
    fmi_version: int = 2

    @property
    def source_files(self) -> list[str]:
        return translation_units(self.files)


def translation_units(names: Iterable[str]) -> list[str]:
    """The C files to compile: every .c file but those another one includes."""
    return sorted(n for n in names if n.endswith(".c") and n not in INCLUDED_SOURCES)


def model_identifier_for(name: str) -> str:
    """A C identifier (and file name) derived from a model name."""
    identifier = re.sub(r"\W", "_", name)
    if not identifier or identifier[0].isdigit():
        identifier = "_" + identifier
    return identifier


def check_fmi_version(fmi_version: object) -> int:
    """``fmi_version`` if it is 2 or 3, else a ValueError saying what is allowed."""
    if isinstance(fmi_version, bool) or fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version must be 2 (FMI 2.0) or 3 (FMI 3.0), not {fmi_version!r}")
    return int(fmi_version)


def wrapper_sources(fmi_version: int = 2) -> dict[str, str]:
    """The generic wrapper files of an FMI version, package data of ``fmubeam.fmu``."""
    folder = resources.files("fmubeam.fmu").joinpath("c")
    names = (WRAPPER[fmi_version], *SHARED_WRAPPER_FILES)
    return {name: folder.joinpath(name).read_text() for name in names}


_HEADERS = {
    2: "The FMI 2.0 headers (fmi2Functions.h, fmi2FunctionTypes.h, fmi2TypesPlatform.h)",
    3: "The FMI 3.0 headers (fmi3Functions.h, fmi3FunctionTypes.h, fmi3PlatformTypes.h)",
}
_LISTED = {
    2: "the files listed as SourceFiles in modelDescription.xml",
    3: "the SourceFiles of sources/buildDescription.xml",
}


def _build_note(model_identifier: str, source_files: list[str], fmi_version: int = 2) -> str:
    flags = " ".join((*COMPILE_FLAGS, *LINK_FLAGS))
    units = " ".join(source_files)
    return (
        f"Unit {model_identifier}: all C sources needed to rebuild the shared library.\n"
        f"{_HEADERS[fmi_version]}\n"
        "come with every FMI tool; this unit was built with the official ones of FMI "
        f"{FMI_HEADER_VERSIONS[fmi_version]}\n(github.com/modelica/fmi-standard, "
        "shipped in fmubeam/fmu/c/include).\n\n"
        f"  cc {flags} -I<fmi{fmi_version} headers> -I. \\\n"
        f"     {units} -o {model_identifier}.so -lm\n\n"
        f"What any build tool needs:\n"
        f"- compile {_LISTED[fmi_version]} ({units});\n"
        f"  the other .c files are included by {WRAPPER[fmi_version]} (through unit_core.c;\n"
        "  compiled alone they add nothing);\n"
        "- link the C math library (-lm): the equations call sin, cos and sqrt. With FMPy:\n"
        "    fmpy.build.build_platform_binary(folder,\n"
        '        cmake_options={"CMAKE_C_STANDARD_LIBRARIES": "-lm"})\n'
        "  With CMake: target_link_libraries(<target> m).\n"
        f"Only the fmi{fmi_version}* functions are exported, whatever the visibility flags:\n"
        "the solvers are static and the generated functions have hidden visibility and\n"
        "unit-prefixed names, so several units' sources can be linked into one program\n"
        f"(define FMI{fmi_version}_FUNCTION_PREFIX as the FMI standard says for that).\n"
        "On x86_64 Linux the library built as above needs glibc 2.14 or later (memcpy;\n"
        "every libm function it calls is from glibc 2.2.5). A model whose equations use\n"
        "exp, log or pow needs glibc 2.29 (their current symbol versions).\n"
    )


def generate_unit_sources(
    model: Model,
    *,
    model_identifier: str | None = None,
    solver: SolverSettings | dict[str, float] | None = None,
    derivatives: bool = False,
    fmi_version: int = 2,
) -> UnitSources:
    """Generate a unit's C sources and modelDescription.xml (nothing is compiled).

    ``solver`` holds start values of the unit's solver settings. Without a method, the
    method (and RK4's substeps) are chosen from the model's stiffness
    (:func:`fmubeam.fmu.defaults.choose_solver`), and the unit's description says so; the
    other settings keep the wrapper's defaults unless given. ``derivatives`` adds the
    forward derivatives of the equations: exact Jacobians for Radau5 and the directional
    derivatives; without them Radau5 takes coloured finite-difference Jacobians and the
    unit does not provide directional derivatives. ``fmi_version`` is 2 or 3.
    """
    fmi_version = check_fmi_version(fmi_version)
    identifier = checked_identifier(model, model_identifier)
    settings = SolverSettings.from_values(solver)
    try:
        choice = choose_solver(model)
    except ValueError:  # the stiffness cannot be estimated: fine when a method is given
        if settings.method is None:
            raise
        choice = None
    # the description is one sentence without its full stop; the notes follow it
    note = "" if model.description.endswith(".") else "."
    if choice is not None:
        note += " " + model_exchange_note(model, choice.largest_eigenvalue, derivatives)
    if settings.method is None:
        settings = choice.settings.updated(settings)
        note += f" Default solver, chosen from the model's stiffness: {choice.reason}."
    exchange_rtol = model_exchange_rtol(model)
    if exchange_rtol is not None and settings.rtol is None:
        settings = SolverSettings(rtol=exchange_rtol).updated(settings)
        note += (
            f" Default tolerance {exchange_rtol:g} (solver.rtol and the DefaultExperiment's),"
            " for an importer's solver: at 1e-6 CVode was measured 1e-4 m off on Kane's 30 s"
            " spin-up, thirty times the model's own error with 4 bending functions."
        )
    variables = unit_variables(model, settings)
    groups = fmi3.fmi3_variables(variables) if fmi_version == 3 else []
    equations = generate_equations(model, identifier, derivatives=derivatives)
    dependencies = model_dependencies(model)
    jacobian = jacobian_pattern(dependencies, second_order_half(model, dependencies))
    files = dict(wrapper_sources(fmi_version))
    files[METHODS_HEADER] = methods_header()
    files[f"{EQUATIONS_NAME}.c"] = equations.source
    files[f"{EQUATIONS_NAME}.h"] = equations.header
    source_files = translation_units([*files, CONFIG_HEADER])
    files[BUILD_NOTE] = _build_note(identifier, source_files, fmi_version)
    if fmi_version == 3:
        files[fmi3.BUILD_DESCRIPTION] = fmi3.build_description_xml(identifier, source_files)
    default_tolerance = next(v.start for v in variables if v.name == "solver.rtol")

    def describe(guid: str) -> str:
        if fmi_version == 3:
            return fmi3.model_description_xml(
                model,
                variables,
                dependencies,
                model_identifier=identifier,
                instantiation_token=guid,
                generation_date_and_time=DATE_PLACEHOLDER,
                version=fmubeam_version(),
                default_tolerance=default_tolerance,
                directional_derivatives=derivatives,
                note=note,
            )
        return model_description_xml(
            model,
            variables,
            dependencies,
            model_identifier=identifier,
            guid=guid,
            generation_date_and_time=DATE_PLACEHOLDER,
            source_files=source_files,
            version=fmubeam_version(),
            default_tolerance=default_tolerance,
            directional_derivatives=derivatives,
            note=note,
        )

    def configure(guid: str) -> str:
        extra = fmi3.value_counts_header(groups, len(variables)) if fmi_version == 3 else []
        return config_header(
            variables, equations, jacobian, model_identifier=identifier, guid=guid, extra=extra
        )

    # The GUID is a hash of everything else, so identical inputs give identical units.
    digest = hashlib.sha256()
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + files[name].encode() + b"\0")
    digest.update(configure(GUID_PLACEHOLDER).encode() + b"\0")
    digest.update(describe(GUID_PLACEHOLDER).encode())
    guid = "{" + str(uuid.UUID(bytes=digest.digest()[:16])) + "}"
    files[CONFIG_HEADER] = configure(guid)
    return UnitSources(
        model_identifier=identifier,
        guid=guid,
        files=files,
        model_description=describe(guid),
        fmi_version=fmi_version,
    )


def checked_identifier(model: Model, model_identifier: str | None) -> str:
    """The unit's C identifier: the one given, or one derived from the model's name."""
    identifier = model_identifier or model_identifier_for(model.name)
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", identifier):
        raise ValueError(f"model identifier {identifier!r} is not a C identifier")
    return identifier


def compile_binary(sources_dir: Path, output: Path, *, cc: str | None = None) -> float:
    """Compile the sources in ``sources_dir`` into the shared library ``output``.

    Each C file is compiled in its own process (the generated equations dominate, the
    wrapper compiles alongside), then linked. Returns the elapsed time in seconds.
    """
    compiler = find_c_compiler(cc)
    c_files = [Path(sources_dir, n) for n in translation_units(os.listdir(sources_dir))]
    includes = (f"-I{fmi_headers_dir()}", f"-I{sources_dir}")
    output.parent.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="fmubeam-objects-") as objects_dir:
        objects = [Path(objects_dir, c_file.stem + ".o") for c_file in c_files]
        commands = [
            [*compiler, *COMPILE_FLAGS, *includes, "-c", str(c_file), "-o", str(obj)]
            for c_file, obj in zip(c_files, objects, strict=True)
        ]
        _run_compilers(commands, output, objects_dir)
        link = [
            *compiler, *COMPILE_FLAGS, *LINK_FLAGS, *map(str, objects), "-o", str(output),
            *LIBRARIES,
        ]  # fmt: skip
        _run_compilers([link], output, objects_dir)
    return time.perf_counter() - started


def _run_compilers(commands: list[list[str]], output: Path, scratch: str) -> None:
    """Run the commands at once and wait for all; raise FmuBuildError for the first that
    fails. Each runs in a session of its own with its temporary files in ``scratch``, so
    that an interruption (Ctrl-C, SIGTERM turned into an exception) kills every process
    the compiler started and leaves no temporary file."""
    environment = {**os.environ, "TMPDIR": scratch}
    processes: list[subprocess.Popen] = []
    try:
        for command in commands:
            with signals_deferred():  # an interruption now would lose the started compiler
                processes.append(subprocess.Popen(
                    command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                    env=environment, start_new_session=True,
                ))  # fmt: skip
        for command, process in zip(commands, processes, strict=True):
            _, errors = process.communicate()
            if process.returncode != 0:
                _raise_build_error(output, command, process.returncode, errors)
    finally:
        for process in processes:
            if process.returncode is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.pid, signal.SIGKILL)
                process.wait()


def _raise_build_error(output: Path, command: list[str], code: int, errors: str) -> None:
    raise FmuBuildError(
        f"building {output.name} failed (exit code {code}):\n{shlex.join(command)}\n"
        f"{errors.strip()}"
    )


def _generation_time() -> str:
    """Now as xs:dateTime (UTC), or ``$SOURCE_DATE_EPOCH`` for reproducible archives."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    moment = dt.datetime.fromtimestamp(int(epoch), tz=dt.UTC) if epoch else dt.datetime.now(dt.UTC)
    return moment.strftime("%Y-%m-%dT%H:%M:%SZ")


def _flags() -> tuple[str, ...]:
    """The flags :func:`compile_binary` passes (read when called: a benchmark may set them)."""
    return (*COMPILE_FLAGS, *LINK_FLAGS, *LIBRARIES)


def cache_key(sources: UnitSources, cc: str | None = None) -> str:
    """Hash of the generated and wrapper sources, the description and the toolchain
    (:func:`~fmubeam.fmu.toolchain.toolchain_identity`): the key of a model whose origin is
    unknown, whose code has to be generated first."""
    digest = hashlib.sha256()
    for name in sorted(sources.files):
        digest.update(name.encode() + b"\0" + sources.files[name].encode() + b"\0")
    digest.update(sources.model_description.encode() + b"\0")
    for part in toolchain_identity(cc, sources.fmi_version, _flags()):
        digest.update(part.encode() + b"\0")
    return digest.hexdigest()


# The code that turns a request into a unit: its text is part of every request key.
_BUILDING_PACKAGES = ("fmubeam.model", "fmubeam.fmu")
_BUILDING_SUFFIXES = (".py", ".c", ".h")


def code_digest(folders: Iterable[tuple[str, Traversable]]) -> str:
    """Hash of the Python and C files under each named folder (recursively) and of
    CasADi's version."""
    digest = hashlib.sha256(f"casadi {casadi.__version__}\0".encode())

    def visit(folder: Traversable, prefix: str) -> None:
        for item in sorted(folder.iterdir(), key=lambda entry: entry.name):
            name = f"{prefix}/{item.name}"
            if item.is_dir() and item.name != "__pycache__":
                visit(item, name)
            elif item.is_file() and item.name.endswith(_BUILDING_SUFFIXES):
                digest.update(name.encode() + b"\0" + item.read_bytes() + b"\0")

    for name, folder in folders:
        visit(folder, name)
    return digest.hexdigest()


@functools.lru_cache(maxsize=1)
def building_code_digest() -> str:
    """:func:`code_digest` of fmubeam's model and unit code (Python and the C wrapper): a
    change to any of them can change what the same request builds. Computed once per
    process (about 10 ms)."""
    return code_digest((package, resources.files(package)) for package in _BUILDING_PACKAGES)


def request_key(
    model: Model,
    identifier: str,
    solver: SolverSettings,
    derivatives: bool,
    cc: str | None = None,
    fmi_version: int = 2,
) -> str | None:
    """The cache key of a unit from what its model was built from, without generating code:
    the model's origin (formulation, beam, hub, modes, outputs, fixed values, name), its
    variables and experiment, the unit's identifier, solver start values, derivatives and FMI
    version, fmubeam's building code and the toolchain (headers, compiler, flags, fmubeam's
    version). None when the model's origin is unknown (then :func:`cache_key` of the
    generated sources is the key)."""
    origin = model.origin_text
    if origin is None:
        return None
    parts = [
        "request",
        origin,
        model.name,
        model.description,
        repr((model.states, model.inputs, model.parameters, model.outputs)),
        repr((model.stop_time, model.output_interval)),
        identifier,
        repr(sorted(solver.values().items())),
        f"derivatives={bool(derivatives)}",
        f"fmi={fmi_version}",
        building_code_digest(),
        *toolchain_identity(cc, fmi_version, _flags()),
    ]
    digest = hashlib.sha256()
    for part in parts:
        digest.update(part.encode() + b"\0")
    return digest.hexdigest()


def write_fmu(sources: UnitSources, output: Path, *, cc: str | None = None) -> float:
    """Compile and package ``sources`` into the .fmu file ``output`` (written atomically).

    Returns the compile time in seconds.
    """
    platform, extension = platform_folder(sources.fmi_version)
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".build-", dir=output.parent) as work:
        root = Path(work, "unit")
        sources_dir = root / "sources"
        sources_dir.mkdir(parents=True)
        for name, text in sources.files.items():
            (sources_dir / name).write_text(text)
        binary = root / "binaries" / platform / (sources.model_identifier + extension)
        compile_time = compile_binary(sources_dir, binary, cc=cc)
        description = sources.model_description.replace(DATE_PLACEHOLDER, _generation_time())
        (root / "modelDescription.xml").write_text(description)
        archive = Path(work, "unit.fmu")
        with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    zf.write(path, path.relative_to(root).as_posix())
        os.replace(archive, output)
    return compile_time


def _file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _checksum_text(entry: Path, key: str, guid: str, compiler: str) -> str:
    """The checksum file of a cache entry: its SHA-256, the cache key, the unit's GUID and
    the compiler that built it (:func:`~fmubeam.fmu.toolchain.compiler_identity`)."""
    return f"sha256 {_file_sha256(entry)}\nkey {key}\nguid {guid}\ncompiler {compiler}\n"


def _archive_guid(entry: Path) -> str | None:
    """The GUID (FMI 3.0: the instantiation token) in the modelDescription.xml of the unit
    ``entry`` (None if unreadable)."""
    try:
        with zipfile.ZipFile(entry) as archive:
            root = ET.fromstring(archive.read("modelDescription.xml"))
            return root.get("guid") or root.get("instantiationToken")
    except Exception:  # not a zip archive, no description, not XML, ...: not this unit
        return None


def _valid_cache_entry(entry: Path, checksum: Path, key: str, guid: str | None) -> bool:
    """True if ``entry`` is whole (its SHA-256) and is this unit: the checksum file names
    this build's cache key and the archive holds this unit's GUID (``guid``; None for a unit
    looked up by its request, whose code is not generated: the GUID the checksum file
    records). Another unit's .fmu and checksum file under this entry's name are rebuilt,
    never served."""
    if not (entry.is_file() and checksum.is_file()):
        return False
    recorded = read_checksum(checksum)
    if "key" not in recorded:
        log.info("cached unit %s has a checksum file of an earlier format: rebuilding", entry)
        return False
    if recorded["key"] != key:
        log.warning("cached unit %s was not written for this build (its checksum file does "
                    "not name cache key %s): rebuilding", entry, key)  # fmt: skip
        return False
    if recorded.get("sha256") != _file_sha256(entry):
        log.warning("cached unit %s does not match its checksum: rebuilding", entry)
        return False
    found, guid = _archive_guid(entry), guid or recorded.get("guid")
    if found != guid:
        log.warning("cached unit %s is another unit (GUID %s, this one's is %s): rebuilding",
                    entry, found, guid)  # fmt: skip
        return False
    return True


def _copy_atomically(source: Path, destination: Path) -> None:
    with atomic_file(destination, prefix=".copy-") as temporary:
        shutil.copyfile(source, temporary)


def build_fmu(
    model: Model,
    path: str | os.PathLike | None = None,
    cache_dir: str | os.PathLike | None = None,
    *,
    model_identifier: str | None = None,
    solver: SolverSettings | dict[str, float] | None = None,
    cc: str | None = None,
    use_cache: bool = True,
    derivatives: bool = False,
    fmi_version: int = 2,
) -> Path:
    """Build the FMI unit (Co-Simulation + Model Exchange) of ``model``.

    Parameters:
        model             the model to export
        path              where to put the .fmu; None returns the cached file itself
        cache_dir         unit cache (default ``$FMUBEAM_CACHE`` or ``~/.cache/fmubeam/fmus``);
                          a read-only cache serves the valid units it holds and raises
                          CacheNotWritableError for any other
        model_identifier  C name of the unit (default: derived from ``model.name``)
        solver            start values of the unit's solver settings: a SolverSettings, or
                          ``{"solver.method": 2, ...}`` by name
        cc                C compiler command (default ``$CC``, then cc, gcc, clang)
        use_cache         False always compiles (still writes atomically)
        fmi_version       2 (FMI 2.0) or 3 (FMI 3.0: array variables, buildDescription.xml)
        derivatives       True adds the forward derivatives of the equations (exact
                          Jacobians for Radau5, directional derivatives); they
                          are most of the C of a large model and of its compile time

    A model from :func:`fmubeam.model.assembly.build_model` is looked up in the cache by
    what it was built from (no code is generated for a cache hit); another model by the
    hash of its generated sources.

    A build whose estimated cost passes ``$FMUBEAM_BUILD_MINUTES`` or ``$FMUBEAM_BUILD_GB``
    raises BuildTooLargeError (:mod:`fmubeam.fmu.cost`): before any code is generated if
    the generation alone passes them, before compiling otherwise (a cached unit is served;
    one found by its request needs no generation, so no limit applies to it).
    Code generation estimated to take more than ``ISOLATE_ABOVE_SECONDS`` runs in a child
    process and every compiler in a session of its own, so that an interruption
    (KeyboardInterrupt, or SIGTERM raised as one) stops them at once and leaves no
    temporary file; a build that waits for another process building the same unit logs
    a warning saying so.

    Returns:
        the path of the .fmu
    """
    if path is not None and Path(path).is_dir():
        raise IsADirectoryError(f"path {str(path)!r} is a folder: give the .fmu file to write")
    fmi_version = check_fmi_version(fmi_version)
    identifier = checked_identifier(model, model_identifier)
    settings = SolverSettings.from_values(solver)
    if not isinstance(derivatives, bool):
        raise TypeError(f"derivatives must be True or False, not {derivatives!r}")

    @functools.cache
    def cost() -> BuildCost:  # estimated only when code is to be generated
        return estimate_build_cost(model)

    def generate() -> UnitSources:
        check_build_cost(cost(), identifier, compiling=False)
        # CasADi's code generator holds the interpreter, so that a Ctrl-C or SIGTERM waits
        # for it; a long generation runs in a child process, killed at once instead.
        isolated = cost().generation_seconds > ISOLATE_ABOVE_SECONDS
        return (run_isolated if isolated else _call)(
            generate_unit_sources,
            model,
            model_identifier=identifier,
            solver=settings,
            derivatives=derivatives,
            fmi_version=fmi_version,
        )

    if not use_cache:
        if path is None:
            raise ValueError("use_cache=False needs an output path")
        sources = generate()
        check_build_cost(cost(), identifier)
        seconds = write_fmu(sources, Path(path), cc=cc)
        log.info("built %s in %.2f s (compile)", path, seconds)
        return Path(path)

    cache = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    sources: UnitSources | None = None
    key = request_key(model, identifier, settings, derivatives, cc, fmi_version)
    if key is None:
        sources = generate()
        key = cache_key(sources, cc)
    guid = None if sources is None else sources.guid
    entry = cache / f"{identifier}-{key[:24]}.fmu"
    checksum = entry.with_suffix(".sha256")
    if not _cache_writable(cache):
        # a read-only cache (e.g. shared, filled beforehand) still serves the units it holds
        if not _valid_cache_entry(entry, checksum, key, guid):
            raise CacheNotWritableError(
                f"unit cache {cache} is not writable and has no valid {entry.name}: "
                f"point cache_dir or ${CACHE_ENV} at a writable folder, or pass "
                "use_cache=False with a path"
            )
        log.debug("unit %s found in the read-only cache", entry.name)
        return _deliver(entry, path)
    lock = entry.with_suffix(".lock")
    with locked(lock, waiting=f"waiting for another process building {entry.name} "
                f"(it holds the lock {lock})"):  # fmt: skip
        if _valid_cache_entry(entry, checksum, key, guid):
            log.debug("unit %s found in the cache", entry.name)
        else:
            sources = sources or generate()
            check_build_cost(cost(), identifier)
            seconds = write_fmu(sources, entry, cc=cc)
            with atomic_file(checksum, prefix=".sha-") as temporary:
                compiler = compiler_identity(tuple(find_c_compiler(cc)))
                temporary.write_text(_checksum_text(entry, key, sources.guid, compiler))
            log.info("built %s in %.2f s (compile)", entry.name, seconds)
    return _deliver(entry, path)


def _call(function: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    return function(*args, **kwargs)


def _cache_writable(cache: Path) -> bool:
    """Create the cache folder if needed; False if it exists but cannot be written."""
    try:
        cache.mkdir(parents=True, exist_ok=True)
    except PermissionError:
        return False
    if not cache.is_dir():
        raise NotADirectoryError(f"unit cache {cache} exists but is not a folder")
    return os.access(cache, os.W_OK | os.X_OK)


def _deliver(entry: Path, path: str | os.PathLike | None) -> Path:
    """The cached unit itself, or an atomic copy of it at ``path``."""
    if path is None:
        return entry
    destination = Path(path)
    _copy_atomically(entry, destination)
    return destination
