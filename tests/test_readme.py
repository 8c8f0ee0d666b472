"""The README's and the docs' examples run as written and give the numbers they show.

Each ```python block of README.md runs in one namespace, in order, in a temporary folder
(the examples write kane.fmu to the current folder). A line ``expression  # -0.40033``
in the README states the value of the expression: the test checks it to the digits shown.
The same holds for each docs/*.md file's Python blocks (one namespace per file). A
```text block that starts with ``$ fmubeam ...`` shows a command and its output: the
command runs and prints those lines. The command synopsis names only options that the
commands take (and so does every command or benchmark script shown in the other docs), the
formulations table is the registry's, and the TOML block is a scene.
The install blocks (```sh) are what CI runs itself; what a non-editable install copies is
checked against the package's files.
"""

from __future__ import annotations

import ast
import math
import re
import tomllib
from pathlib import Path

import pytest

from fmubeam import formulations
from fmubeam.studies.scenes import parse_scene

README = Path(__file__).resolve().parent.parent / "README.md"
DOCS = sorted((README.parent / "docs").glob("*.md"))
BLOCK = re.compile(r"^```python\n(.*?)^```", re.MULTILINE | re.DOTALL)
TOML_BLOCK = re.compile(r"^```toml\n(.*?)^```", re.MULTILINE | re.DOTALL)
TEXT_BLOCK = re.compile(r"^```text\n(.*?)^```", re.MULTILINE | re.DOTALL)
# docs whose Python examples build and co-simulate several units: run with the slow tests
# Examples that take minutes (co-simulations) or need a running cluster: checked for what
# they use instead of run.
COSTLY_DOCS = ("cosimulation.md", "cluster.md")
STATED = re.compile(r"^(?P<expression>[^#=\n]+?)\s+#\s*(?P<value>[-+]?\d+\.\d+)\b")


def python_blocks(path: Path = README) -> list[str]:
    return BLOCK.findall(path.read_text(encoding="utf-8"))


def stated_values(block: str) -> list[tuple[str, float, int]]:
    """(expression, value, decimals) of each line that states its value in a comment."""
    found = []
    for line in block.splitlines():
        match = STATED.match(line)
        if match:
            text = match["value"]
            found.append((match["expression"].strip(), float(text), len(text.split(".")[1])))
    return found


def test_the_readme_has_python_examples() -> None:
    blocks = python_blocks()
    assert len(blocks) >= 3
    for block in blocks:
        ast.parse(block)  # each is valid Python on its own


def test_the_readme_scene_is_a_valid_scene() -> None:
    (block,) = TOML_BLOCK.findall(README.read_text(encoding="utf-8"))
    scene = parse_scene(tomllib.loads(block), source="README.md")
    assert scene.name == "kane_spinup" and scene.formulations == formulations.KEYS


def run_blocks(path: Path) -> None:
    """Every Python block of ``path`` in one namespace, with the values its lines state."""
    namespace: dict = {}
    for block in python_blocks(path):
        exec(compile(block, str(path), "exec"), namespace)
        for expression, value, decimals in stated_values(block):
            got = eval(expression, namespace)
            assert math.isclose(got, value, abs_tol=0.6 * 10**-decimals), (expression, got)


@pytest.mark.slow
def test_the_readme_examples_run_and_give_their_numbers(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    run_blocks(README)


DOC_FILES = [path for path in DOCS if python_blocks(path)]


@pytest.mark.parametrize("path", DOC_FILES, ids=[path.name for path in DOC_FILES])
def test_the_docs_examples_run_and_give_their_numbers(path: Path, tmp_path, monkeypatch) -> None:
    """Cheap examples run; those that build and co-simulate several units (minutes) are
    checked for what they use: every imported name exists and every call's keywords are
    the function's."""
    if path.name not in COSTLY_DOCS:
        monkeypatch.chdir(tmp_path)
        run_blocks(path)
        return
    import importlib
    import importlib.util
    import inspect

    for block in python_blocks(path):
        tree = ast.parse(block)
        names: dict[str, object] = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                outside = not node.module.startswith("fmubeam")
                if outside and importlib.util.find_spec(node.module.split(".")[0]) is None:
                    continue  # a tool the page tells the reader to install (dask-jobqueue)
                module = importlib.import_module(node.module)
                for alias in node.names:  # a name of the module, or a submodule
                    found = getattr(module, alias.name, None)
                    if found is None:
                        found = importlib.import_module(f"{node.module}.{alias.name}")
                    names[alias.asname or alias.name] = found
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Call) and node.keywords):
                continue
            target = node.func
            if isinstance(target, ast.Attribute) and isinstance(target.value, ast.Name):
                function = getattr(names.get(target.value.id), target.attr, None)
            elif isinstance(target, ast.Name):
                function = names.get(target.id)
            else:
                function = None
            if callable(function):
                keywords = {k.arg: None for k in node.keywords if k.arg}
                parameters = inspect.signature(function).parameters
                assert all(k in parameters for k in keywords), (ast.unparse(node), keywords)


def shown_commands() -> list[tuple[list[str], list[str]]]:
    """(argv, output lines) of each ```text block that starts with ``$ fmubeam``."""
    shown = []
    for block in TEXT_BLOCK.findall(README.read_text(encoding="utf-8")):
        first, *output = block.splitlines()
        if first.startswith("$ fmubeam "):
            shown.append((first.removeprefix("$ fmubeam ").split(), output))
    return shown


# Lines of ``fmubeam info`` whose numbers depend on the machine: CasADi folds a term whose
# coefficient is zero in exact arithmetic only when the round-off of the CPU's libraries
# leaves it exactly zero, so the operation counts (and the C's size) differ by a few per
# cent between machines (548 to 559 operations seen on one scene). The README shows one
# machine's numbers; the test asks for the same label, each number within
# VARYING_FRACTION of the one shown, and the pruned count below the unpruned one.
VARYING_LINES = re.compile(r"^(?P<label>\s*(?:instructions [\w, ]+?|generated C bytes))\s+"
                           r"(?P<pruned>\d+)\s+(?P<unpruned>\d+)$")  # fmt: skip
VARYING_FRACTION = 0.05


def shows(shown: str, printed: list[str]) -> bool:
    """True if the command printed the line ``shown`` (a varying count: within range)."""
    if shown in printed:
        return True
    expected = VARYING_LINES.match(shown)
    if expected is None:
        return False
    for line in printed:
        got = VARYING_LINES.match(line)
        if got and got["label"] == expected["label"]:
            pruned, unpruned = int(got["pruned"]), int(got["unpruned"])
            return pruned < unpruned and all(
                math.isclose(int(got[n]), int(expected[n]), rel_tol=VARYING_FRACTION)
                for n in ("pruned", "unpruned")
            )
    return False


def test_the_readme_commands_print_what_it_shows(capsys) -> None:
    from fmubeam.cli import main

    shown = shown_commands()
    assert shown, "the README shows at least one command with its output"
    for argv, output in shown:
        assert main(["-q", *argv]) == 0
        printed = capsys.readouterr().out.splitlines()
        missing = [line for line in output if line.strip() and not shows(line, printed)]
        assert not missing, (argv, missing)


def test_a_varying_count_is_accepted_within_its_range_only() -> None:
    shown = "  instructions M, rhs              559        1756"
    assert shows(shown, ["  instructions M, rhs              548        1711"])
    assert not shows(shown, ["  instructions M, rhs              500        1711"])
    assert not shows(shown, ["  instructions outputs             559        1756"])
    assert not shows("  states                            16          24",
                     ["  states                            17          24"])  # fmt: skip


def test_the_formulations_table_is_what_the_command_prints(capsys) -> None:
    from fmubeam.cli import main

    assert main(["formulations", "--markdown"]) == 0
    printed = capsys.readouterr().out.splitlines()
    text = README.read_text(encoding="utf-8")
    for line in printed:
        assert line in text.splitlines() or line.startswith("|---"), line


def test_the_command_synopsis_names_only_real_options() -> None:
    """Each ``fmubeam COMMAND ...`` line of the README's synopsis block: the command exists
    and every option it shows is one of the command's."""
    import argparse

    from fmubeam.cli import make_parser

    parser = make_parser()
    (subparsers,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    lines = [
        line
        for block in TEXT_BLOCK.findall(README.read_text(encoding="utf-8"))
        for line in block.splitlines()
        if line.startswith("fmubeam ")
    ]
    assert len(lines) >= 5
    for line in lines:
        name, *words = line.split("#")[0].split()[1:]
        assert name in subparsers.choices, line
        options = {o for a in subparsers.choices[name]._actions for o in a.option_strings}
        for word in words:
            option = word.strip("[]").split("=")[0]
            if option.startswith("-"):
                assert option in options, (line, option)


def test_no_tracked_text_names_a_machine_specific_path() -> None:
    """Docs and scripts say ``python``, never the interpreter of one machine."""
    import subprocess

    root = README.parent
    listed = subprocess.run(
        ["git", "ls-files", "*.md", "*.py", "*.toml", "*.txt"],
        cwd=root, capture_output=True, text=True, check=True,
    ).stdout.split()  # fmt: skip
    pattern = re.compile(r"(?<![\w.])/(?:tmp|work|home|Users|opt)/[\w.-]+/(?:bin|venv)")
    pattern_home = re.compile(r"(?<![\w.])/(?:home|Users)/[a-z][\w-]*/")
    me = Path(__file__).resolve().relative_to(root).as_posix()
    found = []
    for name in listed:
        if name == me or name.startswith("benchmarks/results/"):
            continue
        text = (root / name).read_text(encoding="utf-8", errors="replace")
        for number, line in enumerate(text.splitlines(), 1):
            if pattern.search(line) or pattern_home.search(line):
                found.append(f"{name}:{number}: {line.strip()}")
    assert not found, "\n".join(found)


def test_an_install_ships_every_data_file_of_the_package() -> None:
    """``pip install .`` (not editable) copies only the packages listed in pyproject.toml,
    their Python files and the package-data patterns: every package folder must be listed
    (the shipped scenes of ``models/`` as ``fmubeam.models``), and every other file (C
    sources, shipped scenes, the reference data, the measured tables) must match a pattern,
    or an installed fmubeam cannot build a unit or load a scene."""
    import fnmatch

    root = README.parent
    setuptools = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["tool"][
        "setuptools"
    ]
    folders = {"fmubeam": root / "fmubeam"}
    for package in setuptools["packages"]:
        mapped = setuptools["package-dir"].get(package)
        folders[package] = root / (mapped or package.replace(".", "/"))
    found = {
        ".".join(init.parent.relative_to(root).parts)
        for init in (root / "fmubeam").rglob("__init__.py")
    }
    assert found | {"fmubeam.models"} == set(setuptools["packages"])
    assert (folders["fmubeam.models"] / "kane_spinup.toml").is_file()
    missing = []
    for package, folder in folders.items():
        for path in sorted(folder.glob("*")) + sorted(folder.glob("*/*")):
            below = path.relative_to(folder)
            if (
                not path.is_file()
                or path.suffix in (".py", ".pyc")
                or "__pycache__" in below.parts
                or (len(below.parts) > 1 and (path.parent / "__init__.py").is_file())
            ):
                continue
            patterns = setuptools["package-data"].get(package, [])
            if not any(fnmatch.fnmatch(below.as_posix(), pattern) for pattern in patterns):
                missing.append(path.relative_to(root).as_posix())
    assert not missing, f"not in [tool.setuptools.package-data]: {missing}"


MARKDOWN = [
    README,
    *DOCS,
    *(README.parent / folder / "README.md" for folder in ("benchmarks", "fmus")),
]
# a command as the docs show it: an inline code span, or a code line (``$ `` or indented)
SHOWN_COMMAND = re.compile(
    r"`(?:\$ )?fmubeam ([^`]+)`|^(?:\$ |    )fmubeam ([^#\n]+)", re.MULTILINE
)
# a script (python fmus/x.py ...) or a benchmark (python -m benchmarks NAME ...) as shown
SHOWN_SCRIPT = re.compile(
    r"python (?:(fmus/[\w/]+\.py)|-m benchmarks ([\w.]+)|(benchmarks/[\w/]+\.py))([^`#\n]*)"
)


@pytest.mark.parametrize("path", MARKDOWN, ids=lambda p: p.relative_to(README.parent).as_posix())
def test_commands_and_scripts_in_the_docs_take_the_options_shown(path: Path) -> None:
    """Every ``fmubeam COMMAND --option`` a document shows (in code) names a command and
    its options, and every ``python -m benchmarks x --option`` a script that exists and
    declares the option, so no example fails on a renamed command or option."""
    import argparse

    from fmubeam.cli import make_parser

    parser = make_parser()
    (subparsers,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    text = path.read_text(encoding="utf-8").replace("\\\n", " ")  # continued lines
    # the options of fmubeam itself (-q, -v, --version) come before the command
    general = {o for a in parser._actions for o in a.option_strings} | {"-vv"}
    for match in SHOWN_COMMAND.finditer(text):
        name, *words = [w for w in (match[1] or match[2]).split() if w not in general] or ["..."]
        if name in ("...", "…", "--help"):  # a placeholder, or the top-level help
            continue
        assert name in subparsers.choices, (path.name, match[0])
        options = {o for a in subparsers.choices[name]._actions for o in a.option_strings}
        for word in words:
            option = word.strip("[]").split("=")[0]
            if option.startswith("-"):
                assert option in options, (path.name, match[0], option)
    runner = (README.parent / "benchmarks" / "__main__.py").read_text(encoding="utf-8")
    for match in SHOWN_SCRIPT.finditer(text):
        assert not match[3], (path.name, match[0], "run a benchmark as python -m benchmarks NAME")
        if match[2] == "NAME":  # the placeholder of the entry point's usage
            continue
        name = match[1] or "benchmarks/" + match[2].replace(".", "/") + ".py"
        script = README.parent / name
        assert script.is_file(), (path.name, match[0])
        source = script.read_text(encoding="utf-8") + (runner if match[2] else "")
        for option in re.findall(r"(?<!\w)--[a-z][\w-]*", match[4]):
            assert option == "--help" or f'"{option}"' in source, (path.name, option)


def test_the_front_door_examples_run() -> None:
    """The examples of ``fmubeam/__init__.py`` run as written (doctest)."""
    import doctest

    import fmubeam

    failed, attempted = doctest.testmod(fmubeam, optionflags=doctest.ELLIPSIS)
    assert attempted >= 8 and failed == 0


def test_the_robustness_catalogue_counts_its_rows() -> None:
    """docs/robustness.md's *Counting* states as many rows per section as its tables have."""
    text = (README.parent / "docs" / "robustness.md").read_text(encoding="utf-8")
    sections = re.split(r"^## ", text, flags=re.MULTILINE)[1:]
    counts = [
        sum(bool(re.match(r"\| [A-Z][A-Za-z]?\d+ \|", line)) for line in s.splitlines())
        for s in sections
        if not s.startswith("Counting")
    ]
    stated = re.search(r"^(\d+) catalogue rows \(([^)]*)\)", text, flags=re.MULTILINE)
    assert stated, "the Counting section states the number of rows"
    assert int(stated[1]) == sum(counts)
    assert [int(n) for n in re.findall(r"(\d+) [a-zA-Z]", stated[2])] == counts
