"""Building units: cache, compiler discovery, reproducibility, shipped sources, beams."""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import casadi as ca
import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

import fmubeam.fmu.build as build
import fmubeam.fmu.toolchain as toolchain
from fmubeam.fmu import (
    CompilerNotFoundError,
    SolverMethod,
    SolverSettings,
    build_fmu,
    find_c_compiler,
    fmi_headers_dir,
    generate_unit_sources,
    units,
)
from fmubeam.model.contract import Model, Variable
from fmubeam.runtime.simulate import simulate


def decay_model(rate: float = 0.5, name: str = "decay") -> Model:
    """x' = -a x, x(0) = 1: x = exp(-a t)."""
    t = ca.MX.sym("t")
    x = ca.MX.sym("x", 1)
    u = ca.MX.sym("u", 0)
    p = ca.MX.sym("p", 1)
    return Model(
        name=name,
        description="exponential decay",
        t=t,
        x=x,
        u=u,
        p=p,
        xdot=-p[0] * x,
        y=ca.vertcat(2 * x),
        states=(Variable("x", 1.0),),
        inputs=(),
        parameters=(Variable("a", rate, "1/s", variability="tunable"),),
        outputs=(Variable("y"),),
        stop_time=2.0,
        output_interval=0.1,
    )


@pytest.fixture(scope="module")
def decay_fmu(fmu_cache_dir: Path) -> Path:
    return build_fmu(decay_model(), cache_dir=fmu_cache_dir)


def test_decay_unit_is_valid_and_correct(decay_fmu: Path) -> None:
    assert validate_fmu(str(decay_fmu)) == []
    result = simulate(decay_fmu, start_values={"solver.rtol": 1e-10, "solver.atol": 1e-12})
    np.testing.assert_allclose(result["x"], np.exp(-0.5 * result["time"]), atol=1e-9)


def test_cache_hit_does_not_recompile(
    decay_fmu: Path, fmu_cache_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def no_compiler(*args, **kwargs):
        raise AssertionError("the compiler ran on a cache hit")

    monkeypatch.setattr(build, "compile_binary", no_compiler)
    assert build_fmu(decay_model(), cache_dir=fmu_cache_dir) == decay_fmu


def test_path_argument_and_cache_environment_variable(
    tmp_path: Path, decay_fmu: Path, fmu_cache_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("FMUBEAM_CACHE", str(fmu_cache_dir))
    target = tmp_path / "out" / "decay.fmu"
    assert build_fmu(decay_model(), target) == target
    assert target.read_bytes() == decay_fmu.read_bytes()  # taken from the cache


def test_corrupt_cache_entry_is_rebuilt(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    entry = build_fmu(decay_model(), cache_dir=cache)
    entry.write_bytes(b"truncated")
    rebuilt = build_fmu(decay_model(), cache_dir=cache)
    assert rebuilt == entry
    assert zipfile.is_zipfile(rebuilt) and validate_fmu(str(rebuilt)) == []


def test_a_changed_model_gets_a_new_unit(fmu_cache_dir: Path, decay_fmu: Path) -> None:
    same = generate_unit_sources(decay_model())
    assert same.guid == generate_unit_sources(decay_model()).guid  # reproducible
    changed = generate_unit_sources(decay_model(rate=0.7))  # another start value
    assert changed.guid != same.guid
    assert build.cache_key(changed) != build.cache_key(same)
    assert fmpy.read_model_description(str(decay_fmu)).guid == same.guid


def test_missing_compiler_is_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CC", "no-such-compiler-fmubeam")
    with pytest.raises(CompilerNotFoundError, match=r"no-such-compiler-fmubeam.*CC"):
        build_fmu(decay_model(name="no_compiler"), cache_dir=tmp_path)
    monkeypatch.delenv("CC")
    monkeypatch.setattr(build.shutil, "which", lambda name: None)
    with pytest.raises(CompilerNotFoundError, match="no C compiler found"):
        build.find_c_compiler()


def test_concurrent_builds_share_one_cache_entry(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    script = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_fmu_build import decay_model
        from fmubeam.fmu import build_fmu
        print(build_fmu(decay_model(name="concurrent"), cache_dir={str(cache)!r}))
        """
    )
    processes = [
        subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    paths = {process.communicate()[0].strip() for process in processes}
    assert all(process.returncode == 0 for process in processes)
    assert len(paths) == 1
    assert sorted(p.name for p in cache.glob("*.fmu")) == [Path(paths.pop()).name]
    assert not list(cache.glob(".build-*"))
    (entry,) = cache.glob("*.fmu")
    assert validate_fmu(str(entry)) == []


def test_shipped_sources_rebuild_the_unit(decay_fmu: Path, tmp_path: Path) -> None:
    directory = Path(fmpy.extract(str(decay_fmu), unzipdir=str(tmp_path / "unit")))
    sources = directory / "sources"
    binary = directory / "binaries" / fmpy.platform / f"decay{fmpy.sharedLibraryExtension}"
    binary.unlink()
    c_files = sorted(str(p) for p in sources.glob("*.c"))
    subprocess.run(
        [*find_c_compiler(), *build.COMPILE_FLAGS, *build.LINK_FLAGS, f"-I{fmi_headers_dir()}",
         f"-I{sources}", *c_files, "-o", str(binary), "-lm"],
        check=True,
    )  # fmt: skip
    assert "cc " in (sources / "BUILD.txt").read_text()
    result = simulate(directory, stop_time=1.0)
    np.testing.assert_allclose(result["x"], np.exp(-0.5 * result["time"]), atol=1e-6)


@pytest.fixture(scope="module")
def beam_fmu(fmu_cache_dir: Path) -> Path:
    """A small beam unit: its equations call sin and cos."""
    from fmubeam.model.assembly import build_model
    from fmubeam.model.modes import Modes

    model = build_model("kane", modes=Modes(inplane=2))
    return build_fmu(
        model, cache_dir=fmu_cache_dir, solver=SolverSettings(method=SolverMethod.RADAU5)
    )


PLAIN_MASTER = r"""
#include <dlfcn.h>
#include <stdio.h>
/* Loads a unit as a C master linked without libm would, resolving every symbol now. */
int main(int argc, char **argv) {
    void *unit = argc > 1 ? dlopen(argv[1], RTLD_NOW | RTLD_LOCAL) : NULL;
    if (!unit) {
        printf("%s\n", dlerror());
        return 1;
    }
    const char *(*version)(void) = (const char *(*)(void))dlsym(unit, "fmi2GetVersion");
    printf("%s\n", version ? version() : "no fmi2GetVersion");
    return version ? 0 : 2;
}
"""


def check_binary_is_self_contained(binary: Path, folder: Path) -> None:
    """Only fmi2* symbols are exported, and a plain C master (no libm of its own) loads it:
    every libm symbol it uses comes with a DT_NEEDED entry for libm."""
    listing = subprocess.run(
        ["nm", "-D", "--defined-only", str(binary)], capture_output=True, text=True, check=True
    ).stdout
    exported = [line.split()[-1] for line in listing.splitlines() if line.strip()]
    assert exported and all(name.startswith("fmi2") for name in exported), exported
    source = folder / "plain_master.c"
    source.write_text(PLAIN_MASTER)
    master = folder / "plain_master"
    subprocess.run(["gcc", str(source), "-o", str(master), "-ldl"], check=True)
    needed = subprocess.run(["ldd", str(master)], capture_output=True, text=True).stdout
    assert "libm." not in needed  # the master itself does not bring libm along
    loaded = subprocess.run([str(master), str(binary)], capture_output=True, text=True)
    assert loaded.returncode == 0 and loaded.stdout.strip() == "2.0", loaded.stdout


@pytest.mark.slow
@pytest.mark.skipif(
    shutil.which("cmake") is None or shutil.which("nm") is None or shutil.which("gcc") is None,
    reason="cmake, nm or gcc is not installed",
)
@pytest.mark.parametrize("which", ["decay_fmu", "beam_fmu"])
def test_fmpy_rebuilds_the_unit_from_its_sources(
    which: str, request: pytest.FixtureRequest, tmp_path: Path
) -> None:
    """Regression: a unit rebuilt by a generic tool (FMPy's CMake build, no visibility
    flags) exported about 70 internal symbols, some unprefixed (ode_integrate), and failed
    to load in a plain C master for want of libm. BUILD.txt says what such tools need."""
    from fmpy.build import build_platform_binary

    path = request.getfixturevalue(which)
    directory = Path(fmpy.extract(str(path), unzipdir=str(tmp_path / "unit")))
    description = fmpy.read_model_description(str(directory))
    identifier = description.coSimulation.modelIdentifier
    binary = directory / "binaries" / fmpy.platform / f"{identifier}{fmpy.sharedLibraryExtension}"
    binary.unlink()
    assert 'CMAKE_C_STANDARD_LIBRARIES": "-lm"' in (directory / "sources/BUILD.txt").read_text()
    build_platform_binary(directory, cmake_options={"CMAKE_C_STANDARD_LIBRARIES": "-lm"})
    check_binary_is_self_contained(binary, tmp_path)
    result = simulate(directory, stop_time=1.0)
    if which == "decay_fmu":
        np.testing.assert_allclose(result["x"], np.exp(-0.5 * result["time"]), atol=1e-6)
    else:
        assert np.all(np.isfinite(result["tip.v"]))


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_wrapper_compiles_without_warnings(tmp_path: Path, fmi_version: int) -> None:
    sources = generate_unit_sources(decay_model(), fmi_version=fmi_version)
    for name, text in sources.files.items():
        (tmp_path / name).write_text(text)
    wrapper = build.WRAPPER[fmi_version]  # it includes unit_core.c and ode_solvers.c
    completed = subprocess.run(
        [*find_c_compiler(), "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", "-c",
         f"-I{fmi_headers_dir()}", f"-I{tmp_path}", str(tmp_path / wrapper),
         "-o", str(tmp_path / "wrapper.o")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert completed.returncode == 0, completed.stderr


@pytest.mark.skipif(
    shutil.which("nm") is None or shutil.which("gcc") is None, reason="nm or gcc is missing"
)
def test_only_fmi_functions_are_exported(beam_fmu: Path, tmp_path: Path) -> None:
    directory = Path(fmpy.extract(str(beam_fmu), unzipdir=str(tmp_path / "unit")))
    (binary,) = (directory / "binaries" / fmpy.platform).glob(f"*{fmpy.sharedLibraryExtension}")
    check_binary_is_self_contained(binary, tmp_path)


GLIBC_VERSION = re.compile(r"\bGLIBC_(\d+)\.(\d+)(?:\.(\d+))?")


@pytest.mark.skipif(shutil.which("objdump") is None, reason="objdump is not installed")
def test_shipped_binary_loads_on_old_glibc(beam_fmu: Path, tmp_path: Path) -> None:
    """Regression: hypot@GLIBC_2.35 (the solver's complex pivoting) made units need glibc
    2.35. The wrapper calls no libm function newer than glibc 2.2.5: a beam unit built here
    needs glibc 2.14 (memcpy) on x86_64, so RHEL 7 (2.17) and Ubuntu 18.04 (2.27) load it."""
    directory = Path(fmpy.extract(str(beam_fmu), unzipdir=str(tmp_path / "unit")))
    (binary,) = (directory / "binaries" / fmpy.platform).glob(f"*{fmpy.sharedLibraryExtension}")
    table = subprocess.run(
        ["objdump", "-T", str(binary)], capture_output=True, text=True, check=True
    ).stdout
    versions = {tuple(int(p or 0) for p in m.groups()) for m in GLIBC_VERSION.finditer(table)}
    assert versions and max(versions) <= (2, 17, 0), sorted(versions)
    assert "hypot" not in table and " pow" not in table


def test_solver_defaults_are_build_options(tmp_path: Path) -> None:
    sources = generate_unit_sources(decay_model(), solver={"solver.method": 2})
    assert 'name="solver.method"' in sources.model_description
    assert "#define UNIT_SOLVER_METHOD_START 2" in sources.files["unit_config.h"]
    configured = generate_unit_sources(decay_model(), solver={"solver.rtol": 1e-9})
    # no method given: chosen from the model, |λ| = a = 0.5 1/s, h |λ| = 0.05: RK4 (0)
    assert "#define UNIT_SOLVER_METHOD_START 0" in configured.files["unit_config.h"]
    assert "chosen from the model's stiffness" in configured.model_description
    assert "#define UNIT_SOLVER_RTOL_START 1e-09" in configured.files["unit_config.h"]
    with pytest.raises(KeyError, match=r"solver\.nope"):
        generate_unit_sources(decay_model(), solver={"solver.nope": 1})
    with pytest.raises(ValueError, match=r"solver\.method"):
        generate_unit_sources(decay_model(), solver={"solver.method": 5})


def test_small_beam_unit_is_valid_and_runs(beam_fmu: Path) -> None:
    path = beam_fmu
    assert validate_fmu(str(path)) == []
    description = fmpy.read_model_description(str(path))
    names = {v.name for v in description.modelVariables}
    assert {"tip.v", "hub.theta", "solver.method"} <= names
    for fmi_type in ("CoSimulation", "ModelExchange"):
        result = simulate(path, stop_time=1.0, output_interval=0.05, fmi_type=fmi_type)
        assert np.all(np.isfinite(result["tip.v"]))


@pytest.mark.parametrize(
    ("unit", "exponents"),
    [
        ("N.m", {"kg": 1, "m": 2, "s": -2}),
        ("kg.m2/s", {"kg": 1, "m": 2, "s": -1}),
        ("rad/s2", {"rad": 1, "s": -2}),
        ("1/s", {"s": -1}),
        ("J", {"kg": 1, "m": 2, "s": -2}),
        ("furlong", None),
    ],
)
def test_base_unit_exponents(unit: str, exponents: dict | None) -> None:
    assert units.base_unit_exponents(unit) == exponents


@pytest.mark.parametrize(
    ("unit", "derivative"),
    [("m", "m/s"), ("rad/s", "rad/s2"), ("m/s2", "m/s3"), ("", "1/s"), ("N/m", "N/m.s")],
)
def test_derivative_units(unit: str, derivative: str) -> None:
    assert units.derivative_unit(unit) == derivative
    assert units.base_unit_exponents(derivative) is not None


# -- cache keys from the request ----------------------------------------------------------


def _kane(**changes):
    """Arguments of a small Kane beam model, with ``changes``."""
    from fmubeam.model.hub import HubMotion
    from fmubeam.model.modes import Modes

    arguments = {
        "formulation": "kane",
        "beam": "kane1987",
        "hub": HubMotion(kind="spinup", Omega_s=4.0, T_s=15.0),
        "modes": Modes(inplane=2, axial=1),
        "outputs": ("tip.v",),
        "fixed": {"hub.R": 0.0},
    }
    arguments.update(changes)
    return arguments


def test_request_key_changes_with_everything_a_unit_is_built_from(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from fmubeam.model.assembly import build_model
    from fmubeam.model.beam import Damping, preset
    from fmubeam.model.hub import HubMotion
    from fmubeam.model.modes import Modes
    from fmubeam.model.tip import TipBody

    def key(
        solver: SolverSettings | None = None, derivatives: bool = False, fmi: int = 2, **changes
    ) -> str:
        model = build_model(**_kane(**changes))
        settings = solver or SolverSettings()
        found = build.request_key(model, "unit", settings, derivatives, fmi_version=fmi)
        assert found is not None
        return found

    base = key()
    assert key() == base  # the same request, built again
    variants = {
        "formulation": key(formulation="vigneron"),
        "beam": key(beam=preset("wu_haug1988")),
        "beam value": key(beam=dataclasses.replace(preset("kane1987"), EI=1.5e4)),
        "hub": key(hub=HubMotion(kind="spinup", Omega_s=6.0, T_s=15.0)),
        "hub kind": key(hub=HubMotion(kind="constant", Omega=4.0)),
        "modes": key(modes=Modes(inplane=3, axial=1)),
        "axial basis": key(modes=Modes(inplane=2, axial=1, axial_basis="complete")),
        "axial field": key(modes=Modes(inplane=2, axial=1, axial_field="dynamic")),
        "tip body": key(tip=TipBody(mass=0.1)),
        "damping": key(damping=Damping(eta=1e-3)),
        "outputs": key(outputs=("tip.v", "tip.u")),
        "fixed": key(fixed={"hub.R": 0.5}),
        "solver": key(solver=SolverSettings(method=SolverMethod.RADAU5)),
        "derivatives": key(derivatives=True),
        "fmi version": key(fmi=3),
    }
    monkeypatch.setattr(toolchain, "fmubeam_version", lambda: "99.0")
    variants["version"] = key()
    monkeypatch.undo()
    monkeypatch.setattr(toolchain, "fmi_headers_digest", lambda version: "other headers")
    variants["headers"] = key()
    monkeypatch.undo()
    monkeypatch.setattr(toolchain, "compiler_identity", lambda command: "cc (version 2)")
    variants["compiler version"] = key()
    monkeypatch.undo()
    monkeypatch.setattr(toolchain, "find_c_compiler", lambda cc: ["another-cc"])
    variants["compiler"] = key()
    monkeypatch.undo()
    monkeypatch.setattr(build, "building_code_digest", lambda: "other code")
    variants["code"] = key()
    monkeypatch.undo()
    monkeypatch.setattr(build, "COMPILE_FLAGS", ("-O3", "-fPIC"))
    variants["flags"] = key()
    assert all(value != base for value in variants.values()), [
        name for name, value in variants.items() if value == base
    ]
    assert len(set(variants.values())) == len(variants)


def test_code_digest_changes_with_any_c_or_python_source(tmp_path: Path) -> None:
    from importlib import resources

    shutil.copytree(resources.files("fmubeam.fmu").joinpath("c"), tmp_path / "c")
    (tmp_path / "notes.txt").write_text("not code")
    before = build.code_digest([("fmu", tmp_path)])
    (tmp_path / "notes.txt").write_text("still not code")
    assert build.code_digest([("fmu", tmp_path)]) == before
    source = tmp_path / "c" / "ode_solvers.c"
    source.write_text(source.read_text() + "\n/* changed */\n")
    assert build.code_digest([("fmu", tmp_path)]) != before


def test_cache_hit_of_a_built_model_generates_no_code(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from fmubeam.model.assembly import build_model

    cache = tmp_path / "cache"
    entry = build_fmu(build_model(**_kane()), cache_dir=cache)

    def no_generation(*args, **kwargs):
        raise AssertionError("code was generated on a cache hit")

    monkeypatch.setattr(build, "generate_unit_sources", no_generation)
    assert build_fmu(build_model(**_kane()), cache_dir=cache) == entry
    # a copy whose equations were replaced has no origin: it is not served by the request
    model = build_model(**_kane())
    changed = dataclasses.replace(model, y=2 * model.y)
    assert changed.origin_text is None
    with pytest.raises(AssertionError, match="code was generated"):
        build_fmu(changed, cache_dir=cache)


def test_units_without_derivative_code_refuse_directional_derivatives(
    tmp_path: Path,
) -> None:
    """Radau5's finite-difference Jacobian gives the exact Jacobian's answer to well within
    the tolerance; such a unit declares and refuses directional derivatives."""
    from fmpy.fmi1 import FMICallException

    from fmubeam.runtime.instance import UnitInstance

    radau = {"solver.method": int(SolverMethod.RADAU5), "solver.rtol": 1e-8, "solver.atol": 1e-8}
    runs = {}
    for derivatives in (False, True):
        path = build_fmu(decay_model(rate=50.0), cache_dir=tmp_path, derivatives=derivatives)
        description = fmpy.read_model_description(str(path))
        assert description.coSimulation.providesDirectionalDerivative is derivatives
        runs[derivatives] = simulate(path, start_values=radau)["x"]
        if not derivatives:
            with UnitInstance(path) as unit:
                unit.start()
                with pytest.raises(FMICallException):
                    unit.fmu.getDirectionalDerivative(
                        [unit.variable("y").valueReference], [unit.variable("x").valueReference],
                        [1.0],
                    )  # fmt: skip
                assert "built without derivative code" in " ".join(unit.log.failures())
    exact = np.exp(-50.0 * np.arange(21) * 0.1)
    np.testing.assert_allclose(runs[False], exact, atol=1e-7)
    np.testing.assert_allclose(runs[False], runs[True], atol=1e-8)


# -- the toolchain: vendored FMI headers, the compiler in the cache key, the cache command --


def test_the_shipped_fmi_headers_are_the_official_releases() -> None:
    """The headers come from the FMI standard's repository with their BSD 2-Clause licence;
    the version the cache key names is the one the FMI 2.0 header states."""
    folder = fmi_headers_dir()
    assert folder.is_relative_to(Path(build.__file__).parent)  # fmubeam's, not FMPy's
    for names in toolchain.FMI_HEADER_FILES.values():
        for name in names:
            assert "2-Clause BSD License" in (folder / name).read_text(), name
    assert (
        f"FMI {toolchain.FMI_HEADER_VERSIONS[2]} Model Exchange"
        in (folder / "fmi2Functions.h").read_text()
    )
    assert '#define fmi3Version "3.0"' in (folder / "fmi3Functions.h").read_text()
    licence = (folder / "LICENSE.txt").read_text()
    assert "BSD 2-Clause" in licence and "Modelica Association" in licence
    assert toolchain.fmi_headers_digest(2) != toolchain.fmi_headers_digest(3)


def test_the_compiler_identity_names_the_resolved_path_and_version() -> None:
    command = find_c_compiler()
    identity = toolchain.compiler_identity(tuple(command))
    assert identity.startswith(os.path.realpath(shutil.which(command[0])))
    assert re.search(r"\(.*\d+\.\d+", identity), identity  # --version's first line


@pytest.mark.skipif(
    shutil.which("gcc") is None or shutil.which("clang") is None, reason="needs gcc and clang"
)
def test_gcc_and_clang_builds_are_two_cache_entries(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    from fmubeam.cli import main
    from fmubeam.fmu import cache_summary

    cache = tmp_path / "cache"
    paths = {}
    for compiler in ("gcc", "clang"):
        monkeypatch.setenv("CC", compiler)
        paths[compiler] = build_fmu(decay_model(name="two_compilers"), cache_dir=cache)
        result = fmpy.simulate_fmu(str(paths[compiler]), stop_time=1.0)
        np.testing.assert_allclose(result["x"], np.exp(-0.5 * result["time"]), atol=1e-6)
    assert paths["gcc"] != paths["clang"]
    summary = cache_summary(cache)
    assert summary.units == 2 and len(summary.by_compiler) == 2
    assert [c for c in summary.by_compiler if "clang" in c]
    assert main(["cache", "info", "--cache-dir", str(cache)]) == 0
    printed = capsys.readouterr().out
    assert f"unit cache {cache}" in printed and "units: 2" in printed and "clang" in printed
    (cache / "notes.txt").write_text("not fmubeam's")
    assert main(["cache", "clear", "--cache-dir", str(cache)]) == 0
    assert "(2 units)" in capsys.readouterr().out
    assert [p.name for p in cache.iterdir()] == ["notes.txt"]
    assert cache_summary(cache).units == 0


def linear_model(name: str, x: ca.MX, xdot: ca.MX, x0: np.ndarray, outputs: dict) -> Model:
    """A parameterless model x' = xdot(x) from x0, with the named outputs."""
    return dataclasses.replace(
        decay_model(name=name),
        x=x,
        p=ca.MX.sym("p", 0),
        xdot=xdot,
        y=ca.vertcat(*outputs.values()),
        states=tuple(Variable(f"x{i}", float(value)) for i, value in enumerate(x0)),
        parameters=(),
        outputs=tuple(Variable(key) for key in outputs),
    )


def test_dense_matrix_products_are_accumulated_by_columns_and_exact(
    fmu_cache_dir: Path,
) -> None:
    """x' = -Bᵀ(B X) with X the 7 x 2 state matrix and constant dense B (6 x 7): the
    generated products are the column form (CasADi's text was found and replaced) and
    the unit's solution is expm(-BᵀB t) X0 to the solver's tolerance."""
    from scipy.linalg import expm

    from fmubeam.fmu.codegen import generate_equations

    rng = np.random.default_rng(3)
    b = rng.standard_normal((6, 7)) / 3.0
    x = ca.MX.sym("x", 14)
    states = ca.reshape(x, 7, 2)
    xdot = ca.vec(-ca.mtimes(ca.DM(b.T), ca.mtimes(ca.DM(b), states)))
    x0 = rng.standard_normal(14)
    model = linear_model("products", x, xdot, x0, {"first": x[0], "last": x[13]})
    source = generate_equations(model, "products", derivatives=False).source
    assert "zi[j] += (x0[j]*y0 + x1[j]*y1) + (x2[j]*y2 + x3[j]*y3);" in source
    assert "z[j + i*nrow_x] += x[j + k*nrow_x] * y[k + i*ncol_x];" not in source
    tight = SolverSettings(method=SolverMethod.RADAU5, rtol=1e-10, atol=1e-10)
    path = build_fmu(model, cache_dir=fmu_cache_dir, solver=tight)
    result = simulate(path, stop_time=2.0)
    exact = expm(-b.T @ b * 2.0) @ x0.reshape(2, 7).T
    assert result["first"][-1] == pytest.approx(exact[0, 0], abs=1e-8)
    assert result["last"][-1] == pytest.approx(exact[6, 1], abs=1e-8)


def oscillator_model(velocity_factor: float) -> tuple[Model, np.ndarray, np.ndarray]:
    """q' = c v, v' = -K q - D v with dense K, D (3 modes): the model, its matrix and x0."""
    rng = np.random.default_rng(5)
    root = rng.standard_normal((3, 3))
    stiffness, damping = root @ root.T + 3.0 * np.eye(3), 0.1 * np.eye(3) + 0.05 * root
    x = ca.MX.sym("x", 6)
    q, v = x[:3], x[3:]
    xdot = ca.vertcat(
        velocity_factor * v, -ca.mtimes(ca.DM(stiffness), q) - ca.mtimes(ca.DM(damping), v)
    )
    x0 = rng.standard_normal(6)
    model = linear_model(f"oscillator{int(velocity_factor)}", x, xdot, x0, {"q0": x[0], "v2": x[5]})
    zero, eye = np.zeros((3, 3)), np.eye(3)
    matrix = np.block([[zero, velocity_factor * eye], [-stiffness, -damping]])
    return model, matrix, x0


@pytest.mark.parametrize("velocity_factor", [1.0, 2.0])
def test_radau5_on_second_order_states_solves_the_half_size_systems(
    fmu_cache_dir: Path, velocity_factor: float
) -> None:
    """der(q) = v is found (k = 3; der(q) = 2 v is not) and Radau5 with the k x k Newton
    systems gives expm(A t) x0 to its tolerance, as the full systems do, with the exact
    Newton matrix of a linear problem: at most two iterations (six right-hand sides) and
    the one at the step's end per step."""
    from scipy.linalg import expm

    from fmubeam.fmu.codegen import model_dependencies, second_order_half
    from fmubeam.runtime.simulate import UnitRunner

    model, matrix, x0 = oscillator_model(velocity_factor)
    expected_half = 3 if velocity_factor == 1.0 else 0
    assert second_order_half(model, model_dependencies(model)) == expected_half
    tight = SolverSettings(method=SolverMethod.RADAU5, rtol=1e-10, atol=1e-10)
    path = build_fmu(model, cache_dir=fmu_cache_dir, solver=tight)
    with UnitRunner(str(path), logging_on=True, keep_log=None) as runner:
        runner.fmu.setDebugLogging(True, ["logSolver"])
        result = runner.simulate(stop_time=2.0)
        counts = [re.search(r"(\d+) steps, (\d+) rejected, (\d+) f,", r.message)
                  for r in runner.log.records if "totals" not in r.message]  # fmt: skip
    steps = sum(int(c.group(1)) + int(c.group(2)) for c in counts if c)
    evaluations = sum(int(c.group(3)) for c in counts if c)
    assert 0 < evaluations <= 7 * steps + len(counts)
    exact = expm(matrix * 2.0) @ x0
    assert result["q0"][-1] == pytest.approx(exact[0], abs=1e-8)
    assert result["v2"][-1] == pytest.approx(exact[5], abs=1e-8)
