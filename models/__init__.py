"""The scenes shipped with fmubeam: one TOML file per scene (``load_scene("kane_spinup")``).

This folder is installed as the package ``fmubeam.models`` (``[tool.setuptools.package-dir]``
of pyproject.toml), so a wheel finds the scenes by name as a source checkout does.
"""
