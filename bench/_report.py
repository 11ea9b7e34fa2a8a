"""The benchmarks' shared parts: the met / MISSED lines, JSON or the table, and finding the peers."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path

__all__ = ["finish", "missing_peer", "peer", "print_verdicts"]

Target = tuple[str, bool, str]  # (target, met, figure)


def spread(x: dict[str, float], fmt: str = ".3f") -> str:
    """``median (min..max)`` of a summary with those keys."""
    return f"{x['median']:{fmt}} ({x['min']:{fmt}}..{x['max']:{fmt}})"


def print_columns(head: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    """A table of text cells, each column as wide as its widest cell."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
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
    for name, met, figure in targets:
        print(f"  {'met   ' if met else 'MISSED'}  {name:<{width}}  {figure}")
    met = [name for name, ok, _ in targets if ok]
    missed = [f"{name} ({fig})" for name, ok, fig in targets if not ok]
    print(f"\ntargets met: {len(met)} of {len(targets)}; missed: {', '.join(missed) or 'none'}{note}")


def finish(res: dict, targets: Sequence[Target], print_table: Callable[[dict], None], as_json: bool) -> int:
    """Store the verdicts in ``res`` and print it as JSON or as the table; exit status 0."""
    res["targets"] = [{"target": name, "met": ok, "figure": fig} for name, ok, fig in targets]
    if as_json:
        print(json.dumps(res, indent=2))
    else:
        print_table(res)
    return 0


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
