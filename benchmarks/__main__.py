"""``python -m benchmarks [NAME [--results DIR | --update-results] [options of NAME]]``.

Without a name: the list of benchmarks, each with the first line of its docstring. With
one: runs its ``main()`` with the remaining options, writing into the results folder
(:mod:`benchmarks.outputs`), then stamps every file the run wrote there.
"""

from __future__ import annotations

import ast
import importlib
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
HELPERS = ("common", "outputs", "__init__", "__main__")  # modules that are no benchmark


def benchmarks() -> dict[str, str]:
    """Every benchmark module (top level and ``peer_codes``) with its one-line summary."""
    found = {}
    for path in sorted([*HERE.glob("*.py"), *HERE.glob("peer_codes/*.py")]):
        if path.stem in HELPERS:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        if not any(isinstance(n, ast.FunctionDef) and n.name == "main" for n in tree.body):
            continue
        name = path.relative_to(HERE).with_suffix("").as_posix().replace("/", ".")
        found[name] = (ast.get_docstring(tree) or "").strip().splitlines()[0]
    return found


def usage(listed: dict[str, str]) -> str:
    width = max(map(len, listed))
    lines = [
        "usage: python -m benchmarks NAME [--results DIR | --update-results] [options of NAME]",
        "       python -m benchmarks NAME --help     (the options of one benchmark)",
        "",
        "Results go to out/benchmarks/ (untracked) unless --results DIR or --update-results",
        "(the tracked benchmarks/results/, docs/ and package data) says otherwise.",
        "",
        "benchmarks:",
    ]
    lines += [f"  {name.ljust(width)}  {summary}" for name, summary in listed.items()]
    return "\n".join(lines)


def split_options(arguments: list[str]) -> tuple[str | None, bool, list[str]]:
    """(``--results`` folder, ``--update-results``, the benchmark's own options)."""
    results, update, rest = None, False, []
    words = iter(arguments)
    for word in words:
        if word == "--update-results":
            update = True
        elif word == "--results":
            results = next(words, None)
            if results is None:
                raise SystemExit("python -m benchmarks: --results needs a folder")
        elif word.startswith("--results="):
            results = word.split("=", 1)[1]
        else:
            rest.append(word)
    if update and results:
        raise SystemExit("python -m benchmarks: give --results DIR or --update-results, not both")
    return results, update, rest


def main(arguments: list[str]) -> int:
    listed = benchmarks()
    if not arguments or arguments[0] in ("-h", "--help", "--list"):
        print(usage(listed))
        return 0
    name, *rest = arguments
    if name not in listed:
        print(f"python -m benchmarks: no benchmark {name!r}\n\n{usage(listed)}", file=sys.stderr)
        return 2
    results, update, options = split_options(rest)
    from benchmarks import outputs

    if update:
        os.environ[outputs.UPDATE_ENV] = "1"
    if results:
        os.environ[outputs.RESULTS_ENV] = str(Path(results).resolve())
    outputs = importlib.reload(outputs)  # its folders as the options say
    outputs.RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    module = importlib.import_module(f"benchmarks.{name}")
    sys.argv = [f"python -m benchmarks {name}", *options]
    values = outputs.stamp(" ".join(["python -m benchmarks", name, *rest]))
    started = time.time()
    try:
        status = module.main()
    finally:
        written = sorted(
            {
                path
                for folder in (outputs.RESULTS_DIR, outputs.DOCS_DIR, outputs.DATA_DIR)
                if folder.is_dir()
                for path in folder.rglob("*")
                if path.is_file() and path.stat().st_mtime >= started - 1
            }
        )
        outputs.stamp_files(written, values)
        if written:
            print(f"{len(written)} result files in {outputs.RESULTS_DIR}, stamped", file=sys.stderr)
    return int(status or 0)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
