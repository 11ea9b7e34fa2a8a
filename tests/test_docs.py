"""The README and the documentation site.

The README is short (at most 200 lines), starts with the two commands that work on a fresh machine,
the second of them exactly what CI runs (``.ci/run``), every ``fleet`` command it shows is accepted by
the real parser, and every relative link in it points at a file of the repository. The site builds
with ``mkdocs build --strict`` (no broken link, no missing page, no docstring it cannot render), and
its generated command line reference holds the help of every subcommand the parser has.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from fleet.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
FENCE = re.compile(r"^```([a-z]*)\n(.*?)^```$", re.S | re.M)


def code_blocks(text: str) -> list[tuple[str, str]]:
    """``(language, body)`` of every fenced block, in order."""
    return [(m.group(1), m.group(2)) for m in FENCE.finditer(text)]


def shell_lines(body: str) -> list[str]:
    """The commands of a shell block, continued lines joined."""
    return [line.strip() for line in body.replace("\\\n", " ").splitlines() if line.strip()]


def fleet_invocations(command: str) -> list[list[str]]:
    """The arguments of every ``fleet`` command in one shell line (``a && fleet b > f`` gives ``[["b"]]``)."""
    out, current = [], None
    for token in shlex.split(command, comments=True):
        if token in ("&&", "||", ";", "|", ">", ">>", "<"):
            if current is not None:
                out.append(current)
            current = None
            continue
        if current is None:
            current = [] if token == "fleet" else None
            continue
        current.append(token)
    if current is not None:
        out.append(current)
    return out


def ci_command() -> str:
    """The one command ``.ci/run`` runs, besides its shell settings, its ``cd`` and the
    browser install (``.ci/chromium``, which never fails)."""
    lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    commands = [line for line in lines if line and not line.startswith(("#", "set ", "cd ", ".ci/chromium"))]
    assert len(commands) == 1, commands
    return commands[0]


def test_readme_is_at_most_200_lines():
    n = len(README.read_text().splitlines())
    assert n <= 200, f"README.md has {n} lines; the rest belongs in docs/"


def test_readme_opens_with_the_two_commands_and_the_second_is_what_ci_runs():
    text = README.read_text()
    blocks = code_blocks(text)
    first, second = blocks[0], blocks[1]
    assert text.index("```") < text.index("\n## "), "the two commands come before the first section"
    assert len(shell_lines(first[1])) == len(shell_lines(second[1])) == 1, "one command in each of the two blocks"
    assert shell_lines(second[1]) == [ci_command()]
    install, run = shell_lines(first[1])[0].split(" && ")
    assert install == "pip install -e ."
    assert fleet_invocations(run) == [["simulate"]], "the main job, on its defaults"


def test_every_fleet_command_in_the_readme_is_accepted_by_the_parser():
    seen = 0
    for lang, body in code_blocks(README.read_text()):
        if lang not in ("bash", "sh"):
            continue
        for line in shell_lines(body):
            for args in fleet_invocations(line):
                seen += 1
                err = io.StringIO()
                try:
                    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                        build_parser().parse_args(args)
                except SystemExit:
                    pytest.fail(f"README: fleet {shlex.join(args)}: {err.getvalue().strip().splitlines()[-1]}")
    assert seen >= 8, f"only {seen} fleet commands found in the README's shell blocks"


def test_every_relative_link_in_the_readme_points_at_a_file():
    links = re.findall(r"\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)", README.read_text())
    local = [link for link in links if not re.match(r"[a-z]+:", link) and not link.startswith("#")]
    assert local, "the README links to no page of the docs"
    missing = [link for link in local if not (README.parent / link.split("#")[0]).exists()]
    assert not missing, f"README.md links to files that do not exist: {missing}"


def _load_fences():
    if importlib.util.find_spec("griffe") is None:
        pytest.skip("griffe is not installed (pip install -e '.[docs]')")
    spec = importlib.util.spec_from_file_location("griffe_fences", ROOT / "docs" / "griffe_fences.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_api_reference_fences_doctests_and_tables_and_leaves_prose_alone():
    fence = _load_fences().fence
    assert fence("Adds.\n\n>>> 1 + 1\n2\n\nDone.") == "Adds.\n\n```pycon\n>>> 1 + 1\n2\n```\n\nDone."
    assert fence("Args:\n    x: one.\n\n    >>> f(\n    ... 1)\n    [1]\n") == (
        "Args:\n    x: one.\n\n    ```pycon\n    >>> f(\n    ... 1)\n    [1]\n    ```\n")
    table = "==== ====\nkey  kind\n==== ====\n``a`` one\n==== ====\n"
    assert fence("A table:\n\n" + table + "\nAfter.") == "A table:\n\n```text\n" + table + "```\n\nAfter."
    prose = "Not a doctest: >>> inside a line, and a list [a][b].\n\n    indented code::"
    assert fence(prose) == prose


def test_the_site_builds_strictly_with_the_cli_reference_of_every_subcommand(tmp_path):
    missing = [m for m in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python")
               if importlib.util.find_spec(m.split(".")[0]) is None]
    if missing:
        pytest.skip(f"the docs tools are not installed ({', '.join(missing)}): pip install -e '.[docs]'")
    site = tmp_path / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"),
                           "-d", str(site)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    page = (site / "reference" / "cli" / "index.html").read_text()
    parser = build_parser()
    commands = ["fleet"]
    for action in parser._subparsers._group_actions:  # the parser's own list of subcommands
        for name, sub in action.choices.items():
            commands.append(f"fleet {name}")
            if sub._subparsers is not None:
                commands += [f"fleet {name} {n}" for a in sub._subparsers._group_actions for n in a.choices]
    absent = [c for c in commands if f"usage: {c}" not in page]
    assert not absent, f"the CLI reference lacks the help of {absent}"
    assert "<!-- fleet-cli-reference -->" not in page
    api = (site / "reference" / "api" / "envs" / "index.html").read_text()
    assert 'id="fleet.envs.maps.load_map"' in api
    assert '<span class="gp">&gt;&gt;&gt; </span>' in api, "the doctests are not highlighted as Python sessions"


@pytest.mark.parametrize("page", ["README.md", "docs/python.md"])
def test_the_python_examples_of_the_readme_and_the_api_guide_run(tmp_path, page):
    """Every ``python`` block of the page, in order, in one fresh interpreter
    (from a folder of its own: the installed fleet, not the source tree)."""
    blocks = [body for lang, body in code_blocks((ROOT / page).read_text(encoding="utf-8")) if lang == "python"]
    assert blocks, page
    script = tmp_path / "page.py"
    script.write_text("\n".join(blocks), encoding="utf-8")
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
