"""The C toolchain of a unit: the compiler, its identity, the flags and the FMI headers.

The FMI 2.0 and 3.0 headers are the official ones of the FMI standard's repository
(modelica/fmi-standard, tags v2.0.5 and v3.0.2), shipped in ``fmubeam/fmu/c/include``
with their licence (BSD 2-Clause), so that a build does not depend on which FMI tool is
installed. What a unit's binary depends on, :func:`toolchain_identity`, is part of every
unit cache key: the headers' version and content, the compiler's resolved path and
``--version``, the flags, the platform folder and fmubeam's version.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shlex
import shutil
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import fmpy

# -O1: measured against -O2 on the generated equations (benchmarks/README.md, "Unit build
# time"): 1.5 to 13 times faster to compile, the same run time within the noise.
# -ffp-contract=off: no fused multiply-add unless the C asks for it, so that gcc and clang
# (whose default fuses where the target has FMA) compute the same numbers, and two units
# made of the same equations (FMI 2.0 and 3.0) agree bit for bit on every target.
COMPILE_FLAGS = ("-O1", "-fPIC", "-fvisibility=hidden", "-std=c99", "-ffp-contract=off")
LINK_FLAGS = ("-shared",)
LIBRARIES = ("-lm",)
FMI_HEADER_VERSIONS = {2: "2.0.5", 3: "3.0.2"}  # the tags of modelica/fmi-standard
FMI_HEADER_FILES = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}
VERSION_TIMEOUT_SECONDS = 30


class CompilerNotFoundError(RuntimeError):
    """No C compiler could be found to build a unit."""


def fmi_headers_dir() -> Path:
    """The folder of the FMI 2.0 and 3.0 headers shipped with fmubeam (package data)."""
    return Path(__file__).resolve().parent / "c" / "include"


@functools.cache
def fmi_headers_digest(fmi_version: int) -> str:
    """SHA-256 of the shipped headers of an FMI version (names and bytes)."""
    digest = hashlib.sha256()
    for name in FMI_HEADER_FILES[fmi_version]:
        digest.update(name.encode() + b"\0" + (fmi_headers_dir() / name).read_bytes() + b"\0")
    return digest.hexdigest()


def fmubeam_version() -> str:
    """The installed fmubeam's version ("0" when it is not installed, e.g. a bare tree)."""
    try:
        return version("fmubeam")
    except PackageNotFoundError:
        return "0"


def find_c_compiler(cc: str | None = None) -> list[str]:
    """The compiler command: ``cc`` argument, else ``$CC``, else the first of cc, gcc, clang."""
    requested = cc or os.environ.get("CC")
    if requested:
        command = shlex.split(requested)
        if not command or shutil.which(command[0]) is None:
            source = "the cc argument" if cc else "the CC environment variable"
            raise CompilerNotFoundError(
                f"C compiler {requested!r} (from {source}) was not found on PATH; "
                "install it or point CC at a working C compiler"
            )
        return command
    for candidate in ("cc", "gcc", "clang"):
        if shutil.which(candidate):
            return [candidate]
    raise CompilerNotFoundError(
        "no C compiler found (tried cc, gcc, clang on PATH): building an FMU needs one; "
        "install gcc or set the CC environment variable"
    )


@functools.cache
def compiler_identity(command: tuple[str, ...]) -> str:
    """``<resolved path> [arguments] (<first line of --version>)`` of a compiler command.

    The path is resolved through links (``cc`` -> ``/usr/bin/x86_64-linux-gnu-gcc-12``), so
    that two names of one compiler are one compiler and an upgrade is another. Asked once
    per process and command (gcc 28 ms, clang 0.1 to 0.5 s at a load average of 8).
    """
    found = shutil.which(command[0])
    path = os.path.realpath(found) if found else command[0]
    try:
        answer = subprocess.run(
            [*command, "--version"], capture_output=True, text=True,
            timeout=VERSION_TIMEOUT_SECONDS, check=False,
        )  # fmt: skip
        lines = (answer.stdout or answer.stderr).strip().splitlines()
        first = lines[0].strip() if lines else f"no --version answer, exit code {answer.returncode}"
    except (OSError, subprocess.TimeoutExpired) as error:
        first = f"--version failed: {type(error).__name__}"
    return " ".join([path, *command[1:]]) + f" ({first})"


def platform_folder(fmi_version: int = 2) -> tuple[str, str]:
    """The binaries/ folder of this platform (FMI 3.0 names it by a platform tuple) and the
    shared library's extension."""
    folder = fmpy.platform_tuple if fmi_version == 3 else fmpy.platform
    return folder, fmpy.sharedLibraryExtension


def toolchain_identity(
    cc: str | None = None,
    fmi_version: int = 2,
    flags: tuple[str, ...] = (*COMPILE_FLAGS, *LINK_FLAGS, *LIBRARIES),
) -> list[str]:
    """What of the toolchain goes into a unit's cache key: the FMI headers (version and
    content), the compiler (:func:`compiler_identity`; "no compiler" when none is found,
    the build then says so), the flags, the platform folder and fmubeam's version."""
    try:
        compiler = compiler_identity(tuple(find_c_compiler(cc)))
    except CompilerNotFoundError:
        compiler = "no compiler"
    return [
        f"fmi headers {FMI_HEADER_VERSIONS[fmi_version]} {fmi_headers_digest(fmi_version)}",
        f"compiler {compiler}",
        "flags " + " ".join(flags),
        "platform " + "/".join(platform_folder(fmi_version)),
        f"fmubeam {fmubeam_version()}",
    ]
