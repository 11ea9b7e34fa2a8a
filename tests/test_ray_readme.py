"""The README's Ray commands, run as written: in a fresh home folder (no Ray
token yet), on a free port, with the sweep's output in a temporary folder.
The oracle is Ray itself (its head node starts, or refuses to) and the
sweep's own results file. Like the README, it ends with ``ray stop``, which
stops every Ray of this user on the machine."""

from __future__ import annotations

import csv
import os
import re
import shlex
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def ray_commands() -> list[str]:
    """The shell commands of the README block marked ``ray-commands`` (continued lines joined)."""
    text = README.read_text()
    m = re.search(r"<!-- ray-commands:[^>]*-->\n```sh\n(.*?)```", text, re.S)
    assert m, "README.md has no ray-commands block"
    return [line.strip() for line in m.group(1).replace("\\\n", " ").splitlines() if line.strip()]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run(command: str, env: dict, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(command, shell=True, env=env, cwd=cwd, capture_output=True, text=True, timeout=180)


def test_the_readme_names_the_extra_the_project_declares():
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib

    commands = ray_commands()
    assert commands[0] == "pip install -e '.[ray]'"  # from the source tree: fleet-planner is not on PyPI yet
    extras = tomllib.loads((README.parent / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert "ray" in extras


def test_the_readme_ray_commands_work_with_the_installed_ray(tmp_path):
    pytest.importorskip("ray", reason="needs Ray: pip install -e '.[test,ray]' (the README's test command)")
    ray_cli = shutil.which("ray", path=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
    if ray_cli is None:
        pytest.skip("Ray is installed but its ray command is not on the PATH")
    home = tmp_path / "home"
    home.mkdir()
    env = dict(os.environ, HOME=str(home), RAY_USAGE_STATS_ENABLED="0")
    env.pop("RAY_ADDRESS", None)
    port = free_port()
    commands = []
    for command in ray_commands()[1:]:  # the install: this test runs in the installed project
        command = command.replace("6379", str(port)).replace("runs/ray-sweep", str(tmp_path / "sweep"))
        if command.startswith("ray "):
            command = shlex.quote(ray_cli) + command[3:]
        elif command.startswith("fleet "):
            command = f"{shlex.quote(sys.executable)} -m fleet " + command[6:]
        commands.append(command)
    token, start, sweep, stop = commands
    assert "get-auth-token --generate" in token and "start --head" in start and "stop" in stop
    try:
        # Without the token the head node refuses to start: the README's first step is needed.
        refused = run(start, env, tmp_path)
        assert "no authentication token was found" in refused.stdout + refused.stderr, refused.stdout
        for command in (token, start, sweep):
            done = run(command, env, tmp_path)
            assert done.returncode == 0, f"{command}\n{done.stdout}\n{done.stderr}"
        assert (home / ".ray" / "auth_token").exists()
    finally:
        run(stop, env, tmp_path)
    with open(tmp_path / "sweep" / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 8 and all(r["error"] == "" for r in rows)  # 2 fleet sizes x 4 seeds
    assert {r["robots"] for r in rows} == {"2", "4"}
