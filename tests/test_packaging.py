"""The package as pip sees it: its metadata, its licence, and every module
the import packages use declared as a dependency (read from the code's own
imports, so a new import without its dependency fails here)."""

from __future__ import annotations

import ast
import sys
from importlib import metadata
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("fleet", "envs", "planners", "logs")


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _name(requirement: str) -> str:
    for stop in "<>=!~;[ ":
        requirement = requirement.split(stop)[0]
    return requirement.strip().lower().replace("_", "-")


def test_metadata_names_a_free_distribution_an_spdx_licence_and_its_file():
    p = _project()
    assert p["name"] == "fleet-planner"  # "fleet" on the package index is another project
    assert p["license"] == "Apache-2.0" and p["license-files"] == ["LICENSE"]
    assert "Apache License" in (ROOT / "LICENSE").read_text() and "Version 2.0" in (ROOT / "LICENSE").read_text()
    assert p["requires-python"] == ">=3.10" and p["authors"] and p["classifiers"]
    meta = metadata.metadata("fleet-planner")  # the installed distribution agrees
    assert meta["License-Expression"] == "Apache-2.0" and meta["Requires-Python"] == ">=3.10"


def test_every_third_party_import_is_a_declared_dependency():
    p = _project()
    declared = {_name(r) for r in p["dependencies"]}
    extras = {_name(r) for reqs in p["optional-dependencies"].values() for r in reqs}
    dists = metadata.packages_distributions()
    stdlib = set(sys.stdlib_module_names)
    missing = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for top in {n.split(".")[0] for n in names}:
                    if top in stdlib or top in PACKAGES or top == "__future__":
                        continue
                    owners = {_name(d) for d in dists.get(top, [top])}
                    if not owners & (declared | extras):
                        missing.append(f"{path.relative_to(ROOT)}:{node.lineno}: {top} ({', '.join(owners)})")
    assert not missing, "imported but not declared in pyproject.toml:\n" + "\n".join(missing)
