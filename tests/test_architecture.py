"""The package's layers: no import climbs from a lower layer into a higher one.

Data flows one way, scene → symbolic model → C → unit → run → studies, and the
subpackages are those layers, lowest first:

    fmubeam.model  <-  fmubeam.fmu  <-  fmubeam.runtime  <-  fmubeam.studies  <-  fmubeam.cli

A module may import from its own layer and the layers below it, at module level or inside
a function alike. ``fmubeam/__init__.py`` (the front door, which re-exports the public
API) and ``fmubeam/__main__.py`` stand above every layer. No module is much longer than
800 lines, and neither is a C file of the units (the official FMI headers aside).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "fmubeam"
LAYERS = ("model", "fmu", "runtime", "studies", "cli")
FRONT_DOOR = ("fmubeam", "fmubeam.__main__")
LONGEST_MODULE = 800


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imported_modules(name: str, path: Path) -> set[str]:
    """Every fmubeam module ``name`` imports (relative imports resolved, any depth)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.add(module)
            found.update(f"{module}.{alias.name}" for alias in node.names)
    return {m for m in found if m == "fmubeam" or m.startswith("fmubeam.")}


def layer_of(module: str) -> int | None:
    """Index of the module's layer in LAYERS; None for the front door."""
    parts = module.split(".")
    if module in FRONT_DOOR or len(parts) < 2:
        return None
    return LAYERS.index(parts[1])


def test_every_module_belongs_to_a_layer() -> None:
    for name in MODULES:
        if name not in FRONT_DOOR:
            assert name.split(".")[1] in LAYERS, f"{name} is in no layer of {LAYERS}"


def climbing_imports(modules: dict[str, Path]) -> list[str]:
    """'a imports b' for each import of a module b from a higher layer than a's."""
    found = []
    for name, path in modules.items():
        own = layer_of(name)
        if own is None:
            continue
        for target in sorted(imported_modules(name, path)):
            theirs = layer_of(target)
            if theirs is not None and theirs > own:
                found.append(f"{name} imports {target} ({LAYERS[theirs]} is above {LAYERS[own]})")
    return found


def test_no_import_climbs_a_layer() -> None:
    assert climbing_imports(MODULES) == []


def test_the_check_sees_a_climbing_import(tmp_path: Path) -> None:
    """The check itself: a model module that imports the runtime is reported."""
    offender = tmp_path / "offender.py"
    offender.write_text("def f():\n    from fmubeam.runtime import simulate\n")
    reported = climbing_imports({"fmubeam.model.offender": offender})
    assert reported == [
        "fmubeam.model.offender imports fmubeam.runtime (runtime is above model)",
        "fmubeam.model.offender imports fmubeam.runtime.simulate (runtime is above model)",
    ]


def test_no_module_is_over_800_lines() -> None:
    lengths = {name: path.read_text(encoding="utf-8").count("\n") for name, path in MODULES.items()}
    assert {name: n for name, n in lengths.items() if n > LONGEST_MODULE} == {}


def test_no_c_file_is_over_800_lines() -> None:
    """The C of the units and the stepping loops is split by concern like the Python."""
    sources = [*PACKAGE.rglob("*.c"), *PACKAGE.rglob("*.h")]
    own = [p for p in sources if "include" not in p.relative_to(PACKAGE).parts]
    assert len(own) > 10  # the wrappers, the core and its parts, the solvers, the stepper
    lengths = {str(p.relative_to(PACKAGE)): p.read_text(encoding="utf-8").count("\n") for p in own}
    assert {name: n for name, n in lengths.items() if n > LONGEST_MODULE} == {}


def private_imports(modules: dict[str, Path]) -> list[str]:
    """'a imports b._c' for each underscore name a module of runtime/ or studies/ imports
    from another module: what a module keeps private is not another module's API."""
    found = []
    for name, path in modules.items():
        if layer_of(name) not in (LAYERS.index("runtime"), LAYERS.index("studies")):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module != "__future__":
                found.extend(
                    f"{name} imports {node.module or '.'}.{alias.name}"
                    for alias in node.names
                    if alias.name.startswith("_") and not alias.name.startswith("__")
                )
    return found


def test_runtime_and_studies_import_no_private_names() -> None:
    assert private_imports(MODULES) == []


def test_the_check_sees_a_private_import(tmp_path: Path) -> None:
    offender = tmp_path / "offender.py"
    offender.write_text("from fmubeam.runtime.instance import _fast, open_instance\n")
    assert private_imports({"fmubeam.studies.offender": offender}) == [
        "fmubeam.studies.offender imports fmubeam.runtime.instance._fast"
    ]


def test_the_run_loops_neither_branch_on_the_fmi_version_nor_reach_into_an_instance() -> None:
    """What differs between FMI 2.0 and 3.0 lives in one class per version
    (fmubeam.runtime.versions); the instance, the run loop and the co-simulation master
    use the instance's public API."""
    for name in ("runtime.instance", "runtime.simulate", "studies.cosim.master"):
        text = MODULES[f"fmubeam.{name}"].read_text(encoding="utf-8")
        assert "fmi_version ==" not in text, name
        assert not re.search(r"\bunit\._[a-z]", text), name
