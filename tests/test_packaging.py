"""The package as pip sees it: its metadata, its licence, and every module
the import packages use declared as a dependency (read from the code's own
imports, so a new import without its dependency fails here)."""

from __future__ import annotations

import ast
import sys
from importlib import metadata
from pathlib import Path

import pytest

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


def _imports():
    """Every absolute import in the four folders: ``(path, node, module names)``."""
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.Import):
                    yield path, node, [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    yield path, node, [node.module]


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
    for path, node, names in _imports():
        for top in {n.split(".")[0] for n in names}:
            if top in stdlib or top in PACKAGES or top == "__future__":
                continue
            owners = {_name(d) for d in dists.get(top, [top])}
            if not owners & (declared | extras):
                missing.append(f"{path.relative_to(ROOT)}:{node.lineno}: {top} ({', '.join(owners)})")
    assert not missing, "imported but not declared in pyproject.toml:\n" + "\n".join(missing)


def test_the_distribution_installs_one_import_package_fleet():
    """No import name of another distribution: envs/, planners/ and logs/
    install as fleet.envs, fleet.planners and fleet.logs."""
    import fleet.envs
    import fleet.logs
    import fleet.planners

    assert tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"] == [
        "fleet", "fleet.envs", "fleet.planners", "fleet.logs"]
    for package, folder in ((fleet.envs, "envs"), (fleet.planners, "planners"), (fleet.logs, "logs")):
        assert Path(package.__file__).resolve() == ROOT / folder / "__init__.py"
    for path, node, names in _imports():
        for name in names:
            assert name.split(".")[0] not in ("envs", "planners", "logs"), \
                f"{path.relative_to(ROOT)}:{node.lineno}: imports {name}, not fleet.{name}"


def test_the_wheel_lives_beside_pypis_envs_and_planners_and_outlives_their_removal(tmp_path):
    """The built wheel in a fresh environment, with the index's ``envs`` and
    ``planners`` (import names fleet once installed) beside it: all three
    work, and removing the other two leaves fleet whole."""
    import subprocess
    import venv

    def run(*argv, check=True):
        # from the scratch folder: from the repository's root, "import envs" finds the folder envs/ there
        done = subprocess.run(argv, capture_output=True, text=True, timeout=600, cwd=tmp_path)
        assert not check or done.returncode == 0, f"{' '.join(map(str, argv))}:\n{done.stdout}\n{done.stderr}"
        return done

    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path / "w"),
        str(ROOT))
    wheel = next((tmp_path / "w").glob("fleet_planner-*.whl"))
    venv.create(tmp_path / "env", system_site_packages=True, with_pip=True)  # fleet's dependencies from here
    py = str(tmp_path / "env" / ("Scripts" if sys.platform == "win32" else "bin") / "python")
    run(py, "-m", "pip", "install", "-q", "--no-deps", "--force-reinstall", str(wheel))
    others = run(py, "-m", "pip", "install", "-q", "envs", "planners", check=False)
    if others.returncode != 0:
        pytest.skip(f"the package index is out of reach: {others.stderr.strip().splitlines()[-1:]}")
    site = run(py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").stdout.strip()
    probe = ("import envs, planners, fleet.envs, fleet.planners, fleet.logs; "
             "print(envs.__file__); print(planners.__file__); "
             "from fleet.envs import load_map; print(load_map('seed').n_cells)")
    out = run(py, "-c", probe).stdout.split()
    assert out[0].startswith(site) and out[1].startswith(site) and int(out[2]) > 0
    argv = (py, "-m", "fleet", "simulate", "--steps", "5", "--record", "none")
    assert "tasks completed" in run(*argv).stdout
    run(py, "-m", "pip", "uninstall", "-y", "-q", "envs", "planners")
    assert "tasks completed" in run(*argv).stdout


def test_no_module_imports_another_modules_private_names():
    """``from fleet.x import _name`` across modules couples one module to
    another's internals: what two modules share is public, named without the
    underscore (issue 21). Tests may reach inside; the package may not."""
    bad = []
    for path, node, _ in _imports():
        if isinstance(node, ast.ImportFrom) and node.module.startswith("fleet"):
            private = [a.name for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
            if private:
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno}: from {node.module} import " + ", ".join(private))
    assert not bad, "private names imported from other modules:\n" + "\n".join(bad)
