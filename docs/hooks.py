"""MkDocs hooks (``hooks:`` in mkdocs.yml): the parts of the site that are generated at build time.

- The CLI reference: a page holding the marker ``<!-- fleet-cli-reference -->``
  gets, in its place, the ``--help`` of ``fleet`` and of every subcommand,
  rendered from the real parser (``fleet.cli.build_parser()``), so that the
  reference cannot drift from the command line.
- The API reference's source tree: fleet installs one import package from four
  folders (``fleet/``, and ``envs/``, ``planners/``, ``logs/`` as
  ``fleet.envs``, ``fleet.planners``, ``fleet.logs``, by setuptools'
  ``package-dir``). mkdocstrings reads modules statically from folders laid out
  as their import names, so the build lays that tree out of symbolic links in
  ``build/docs-api/`` (ignored by git), which ``paths:`` in mkdocs.yml names.
  Reading statically, rather than importing, also keeps ``fleet/__main__.py``
  from running.
"""

from __future__ import annotations

import argparse
import os
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
API_TREE = ROOT / "build" / "docs-api"
SUBPACKAGES = {"envs": "envs", "planners": "planners", "logs": "logs"}  # fleet.<name> -> folder
MARKER = "<!-- fleet-cli-reference -->"
WIDTH = "100"  # argparse wraps help to $COLUMNS: fixed, so the page is the same on every machine


def lay_api_tree() -> Path:
    """``build/docs-api/fleet/``: links to every entry of ``fleet/`` and to the three subpackages' folders."""
    shutil.rmtree(API_TREE, ignore_errors=True)
    package = API_TREE / "fleet"
    package.mkdir(parents=True)
    for entry in (ROOT / "fleet").iterdir():
        if entry.name != "__pycache__":
            (package / entry.name).symlink_to(entry)
    for name, folder in SUBPACKAGES.items():
        (package / name).symlink_to(ROOT / folder, target_is_directory=True)
    return API_TREE


def subcommands(parser: argparse.ArgumentParser, prefix: str) -> list[tuple[str, argparse.ArgumentParser]]:
    """Every (command line, parser) below ``parser``, depth first, in the order the parser lists them."""
    out = []
    for action in parser._actions:  # argparse has no public way to list subparsers
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.append((f"{prefix} {name}", sub))
                out.extend(subcommands(sub, f"{prefix} {name}"))
    return out


def cli_reference() -> str:
    """Markdown: ``fleet --help``, then one section per subcommand with its ``--help``."""
    previous = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = WIDTH
    try:
        from fleet.cli import build_parser

        parser = build_parser()
        parts = ["## fleet", "", "```text", parser.format_help().rstrip(), "```", ""]
        for command, sub in subcommands(parser, "fleet"):
            parts += [f"## {command}", "", "```text", sub.format_help().rstrip(), "```", ""]
    finally:
        if previous is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = previous
    return "\n".join(parts)


def on_startup(command: str, dirty: bool) -> None:
    lay_api_tree()


def on_page_markdown(markdown: str, page, config, files) -> str:
    if MARKER in markdown:
        return markdown.replace(MARKER, cli_reference())
    return markdown
