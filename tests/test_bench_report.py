"""The benchmarks' shared parts: the Markdown copy of a result table, peers found only through variables."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench"
PEER_VARIABLES = ("FLEET_STARTKIT", "FLEET_STARTKIT2023", "FLEET_LACAM3", "FLEET_PEER_MAPS", "FLEET_WPPL")


@pytest.fixture(scope="module")
def report():
    spec = importlib.util.spec_from_file_location("bench_report", BENCH / "_report.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_markdown_writes_the_table_verdicts_notes_command_and_machine(report, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["bench/demo.py", "--quick", "--markdown", "x.md"])
    out = tmp_path / "deep" / "demo.md"
    with report.markdown(out):
        report.print_columns(["robots", "ours", "peer"], [["32", "1.5", "2|3"], ["192", "4", "-"]])
        print("\npeers: the issue's figures\n")
        print("a  b    c\nd  e    f")
        report.print_verdicts([("fast", True, "1.5 s"), ("small", False, "3 GB")], "; --quick")
    printed = capsys.readouterr().out
    assert "robots  ours  peer" in printed and "MISSED  small" in printed  # the terminal gets the usual table
    text = out.read_text()
    lines = text.splitlines()
    assert lines[0] == "# bench/demo.py"
    assert re.fullmatch(r"Made by `python bench/demo\.py --quick --markdown x\.md` on \d{4}-\d\d-\d\d \d\d:\d\d.*\.",
                        lines[2])
    assert lines[4].startswith("Machine: ") and f"{os.cpu_count()} cores" in lines[4]
    assert "| robots | ours | peer |\n|---|---|---|\n| 32 | 1.5 | 2\\|3 |\n| 192 | 4 | - |" in text
    assert "\npeers: the issue's figures\n" in text and "```text\na  b    c\nd  e    f\n```" in text
    assert "- met: fast: 1.5 s\n- **MISSED**: small: 3 GB\n\nTargets met: 1 of 2; --quick." in text
    assert "robots  ours  peer" not in text  # the table once, as Markdown, not also as text


def test_markdown_writes_no_machine_folders(report, tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["bench/demo.py"])
    with report.markdown(tmp_path / "m.md"):
        print(f"output in {Path.cwd() / 'runs' / 'a.json'} and {Path.home() / '.cache' / 'x'}")
    text = (tmp_path / "m.md").read_text()
    assert "output in ./runs/a.json and ~/.cache/x" in text


def test_finish_with_json_still_writes_the_markdown(report, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["bench/demo.py", "--json"])
    res = {"x": 1}
    report.finish(res, [("t", True, "f")], lambda r: report.print_columns(["x"], [[str(r["x"])]]), True,
                  tmp_path / "j.md")
    assert capsys.readouterr().out.startswith("{")  # stdout is JSON only
    assert "| x |\n|---|\n| 1 |" in (tmp_path / "j.md").read_text()


def test_no_machine_paths_in_bench():
    """No folder of one machine in the benchmarks: peers come through variables, never a default place."""
    pattern = re.compile(r"/tmp\b|/work\b|\.\./peers|/root\b|/home/|[\"']peers[\"']\s*/")
    found = [f"{p.relative_to(ROOT)}:{n}: {line.strip()}" for p in sorted(BENCH.rglob("*"))
             if p.is_file() and p.suffix in (".py", ".sh", ".md", ".patch")
             for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), start=1) if pattern.search(line)]
    assert found == []


@pytest.mark.parametrize(("args", "variable"), [
    (["wppl.py", "problem.json"], "FLEET_WPPL"),
    (["lacam.py", "--quick"], "FLEET_PEER_MAPS"),
])
def test_a_missing_peer_is_skipped_naming_its_variable(args, variable):
    env = {k: v for k, v in os.environ.items() if k not in PEER_VARIABLES}
    done = subprocess.run([sys.executable, str(BENCH / args[0]), *args[1:]], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"set ${variable} to it" in done.stdout and "skipped" in done.stdout
