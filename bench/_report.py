"""The benchmarks' shared parts: the met / MISSED lines, JSON or the table, a Markdown copy, and finding the peers."""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import json
import os
import platform
import re
import shlex
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

__all__ = ["add_markdown", "finish", "machine", "markdown", "missing_peer", "peer", "print_verdicts", "ran"]

Target = tuple[str, bool, str]  # (target, met, figure)


def spread(x: dict[str, float], fmt: str = ".3f") -> str:
    """``median (min..max)`` of a summary with those keys."""
    return f"{x['median']:{fmt}} ({x['min']:{fmt}}..{x['max']:{fmt}})"


_blocks: list | None = None  # while markdown() captures: what was printed, as ("text" | "table" | "verdicts", ...)
_muted = False  # while a table or the verdicts print: their lines are kept as a block, not as text


@contextlib.contextmanager
def _block(*block) -> Iterator[None]:
    global _muted
    if _blocks is not None:
        _blocks.append(block)
    _muted = True
    try:
        yield
    finally:
        _muted = False


def ran(res: dict, instances: Sequence) -> Iterator[tuple]:
    """``(instance, its result)`` for every instance in ``res["instances"]``, in ``instances``' order."""
    for inst in instances:
        r = res["instances"].get(inst.name)
        if r is not None:
            yield inst, r


def print_columns(head: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    """A table of text cells, each column as wide as its widest cell."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    with _block("table", list(head), [list(r) for r in rows]):
        print("  ".join(f"{h:<{w}}" for h, w in zip(head, widths, strict=True)).rstrip())
        for r in rows:
            print("  ".join(f"{c:<{w}}" for c, w in zip(r, widths, strict=True)).rstrip())


def print_results(head: Sequence[str], rows: Sequence[Sequence[str]], targets: Sequence[Target], steps: int,
                  protocol_steps: int) -> None:
    """The table, then the verdicts, flagged when the run was shorter or
    longer than the protocol's ``protocol_steps``."""
    print_columns(head, rows)
    print()
    note = "" if steps == protocol_steps else f"; {steps} steps, not the protocol's {protocol_steps}"
    print_verdicts(targets, note)


def print_verdicts(targets: Sequence[Target], note: str = "") -> None:
    """One line per target, then the count and the missed ones with their figures."""
    width = max((len(name) for name, _, _ in targets), default=0)
    with _block("verdicts", list(targets), note):
        for name, met, figure in targets:
            print(f"  {'met   ' if met else 'MISSED'}  {name:<{width}}  {figure}")
        met = [name for name, ok, _ in targets if ok]
        missed = [f"{name} ({fig})" for name, ok, fig in targets if not ok]
        print(f"\ntargets met: {len(met)} of {len(targets)}; missed: {', '.join(missed) or 'none'}{note}")


def finish(res: dict, targets: Sequence[Target], print_table: Callable[[dict], None], as_json: bool,
           markdown_file: Path | None = None) -> int:
    """Store the verdicts in ``res`` and print it as JSON or as the table
    (and, with ``markdown_file``, write the table there too); exit status 0."""
    res["targets"] = [{"target": name, "met": ok, "figure": fig} for name, ok, fig in targets]
    if as_json:
        print(json.dumps(res, indent=2))
        if markdown_file is not None:
            with markdown(markdown_file), contextlib.redirect_stdout(io.StringIO()):
                print_table(res)
    elif markdown_file is not None:
        with markdown(markdown_file):
            print_table(res)
    else:
        print_table(res)
    return 0


def add_markdown(ap: argparse.ArgumentParser) -> None:
    """The ``--markdown FILE`` option every benchmark takes."""
    ap.add_argument("--markdown", type=Path, default=None, metavar="FILE.md",
                    help="also write the result table as Markdown (with the command, the date and the machine), "
                         "e.g. docs/benchmarks/NAME.md")


def machine() -> str:
    """One line about the machine: CPU model, cores, memory, OS, Python."""
    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    mem = ""
    with contextlib.suppress(OSError, ValueError, IndexError):
        kb = int(Path("/proc/meminfo").read_text().split("MemTotal:")[1].split()[0])
        mem = f", {kb / 2**20:.0f} GB"
    return (f"{cpu}, {os.cpu_count()} cores{mem}; {platform.system()} {platform.release()}; "
            f"Python {platform.python_version()}")


class _Tee(io.TextIOBase):
    """Passes text on to the real stdout and keeps it as text blocks between the tables."""

    def __init__(self, out) -> None:
        self.out = out

    def write(self, text: str) -> int:
        self.out.write(text)
        if _blocks is not None and not _muted:
            if _blocks and _blocks[-1][0] == "text":
                _blocks[-1] = ("text", _blocks[-1][1] + text)
            else:
                _blocks.append(("text", text))
        return len(text)

    def flush(self) -> None:
        self.out.flush()


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").strip() or " "


def _render(blocks: list, command: str, when: str) -> str:
    title = Path(sys.argv[0]).stem
    out = [f"# bench/{title}.py", "", f"Made by `{command}` on {when}.", "", f"Machine: {machine()}.", ""]
    for block in blocks:
        if block[0] == "table":
            _, head, rows = block
            out += ["| " + " | ".join(_cell(h) for h in head) + " |", "|" + "---|" * len(head)]
            out += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
            out.append("")
        elif block[0] == "verdicts":
            _, targets, note = block
            out += [f"- {'met' if met else '**MISSED**'}: {name}: {figure}" for name, met, figure in targets]
            missed = sum(1 for _, ok, _ in targets if not ok)
            out += ["", f"Targets met: {len(targets) - missed} of {len(targets)}{note}.", ""]
        else:
            for para in re.split(r"\n\s*\n", block[1].strip("\n")):
                lines = para.splitlines()
                if any("  " in line.strip() for line in lines):  # laid out in columns: kept as it is
                    out += ["```text", *lines, "```", ""]
                else:
                    out += [x for line in lines if line.strip() for x in (line.strip().replace("|", "\\|"), "")]
    while out and not out[-1]:
        out.pop()
    return _no_machine_paths("\n".join(out) + "\n")


def _no_machine_paths(text: str) -> str:
    """This machine's folders, as a reader elsewhere would write them: the
    repository as ``.``, the temporary folder as ``$TMPDIR``, home as ``~``."""
    for folder, name in ((Path.cwd(), "."), (Path(tempfile.gettempdir()), "$TMPDIR"), (Path.home(), "~")):
        text = text.replace(str(folder.resolve()) + os.sep, name + "/")
    return text


@contextlib.contextmanager
def markdown(path: Path) -> Iterator[None]:
    """Write what is printed inside the block (``print_columns`` tables as
    Markdown tables, ``print_verdicts`` as a list, other lines as text) to
    ``path``, headed by the command that ran, the date and ``machine()``."""
    global _blocks
    _blocks = []
    try:
        with contextlib.redirect_stdout(_Tee(sys.stdout)):
            yield
        blocks = _blocks
    finally:
        _blocks = None
    command = "python " + " ".join(shlex.quote(a) for a in [os.path.relpath(sys.argv[0]), *sys.argv[1:]])
    when = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(_render(blocks, command, when), encoding="utf-8")
    print(f"wrote {path}", file=sys.stderr)


def peer(variable: str) -> Path | None:
    """The peer (a binary, a folder, a file) that the environment variable
    ``variable`` names, or None where it is unset or names nothing: no
    benchmark looks for a peer in a folder of its own choosing."""
    value = os.environ.get(variable, "").strip()
    return Path(value).expanduser() if value and Path(value).expanduser().exists() else None


def missing_peer(variable: str, what: str) -> str:
    """What a benchmark says where a peer is not set: the variable to set, and to what."""
    value = os.environ.get(variable, "").strip()
    if value:
        return f"{what}: ${variable} is {value!r}, which does not exist; skipped"
    return f"{what}: set ${variable} to it to run it beside fleet; skipped"
