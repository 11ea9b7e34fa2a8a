"""One definition of a run's settings: the command line, a TOML file and the
Python API build the same ``RunConfig``, and run the same thing by default."""

from __future__ import annotations

import dataclasses
import json

import pytest

import fleet
from fleet.cli import build_parser, main
from fleet.config import RunConfig, add_arguments, from_arguments, settings
from fleet.envs.errors import FleetError

SETTINGS = {"robots": 6, "steps": 40, "seed": 3, "tasks": "endpoints", "starts": "random", "step_seconds": 2.0,
            "delay_p": 0.01, "repair_steps": "never", "close": ("3,3@5-9",), "learn_congestion": False,
            "route_memory": "64M", "window": 16, "replan": 8, "fault_response": "replan", "record": "none"}


def _cli(argv: list[str]) -> RunConfig:
    args = build_parser().parse_args(["simulate", *argv])
    return from_arguments(args, args.config)


def _argv(values: dict) -> list[str]:
    out = []
    for key, value in values.items():
        flag = "--" + key.replace("_", "-")
        if isinstance(value, tuple):
            for v in value:
                out += [flag, v]
        elif isinstance(value, bool):
            out += [flag] if value else []
        else:
            out += [flag, str(value)]
    return out


def _toml(values: dict) -> str:
    lines = []
    for key, value in values.items():
        if isinstance(value, tuple):
            lines.append(f"{key} = [{', '.join(json.dumps(v) for v in value)}]")
        else:
            lines.append(f"{key} = {json.dumps(value)}")
    return "\n".join(lines) + "\n"


def test_the_cli_the_toml_file_and_python_build_equal_configs(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text(_toml(SETTINGS))
    python = RunConfig(**SETTINGS)
    assert _cli(_argv(SETTINGS)) == python
    assert RunConfig.from_toml(path) == python
    assert _cli(["--config", str(path)]) == python
    # the command line wins over the file, even where it gives the default
    assert _cli(["--config", str(path), "--seed", "0", "--robots", "2"]) == python.replace(seed=0, robots=2)


def test_nothing_given_is_the_same_config_everywhere(tmp_path):
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    assert _cli([]) == RunConfig() == RunConfig.from_toml(empty) == _cli(["--config", str(empty)])


def test_fleet_simulate_fleet_simulate_config_and_the_python_api_run_the_same(capsys, tmp_path):
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    figures = []
    for argv in (["--record", "none"], ["--config", str(empty), "--record", "none"]):
        assert main(["simulate", "--steps", "120", "--json", "--quiet", *argv]) == 0
        figures.append(json.loads(capsys.readouterr().out))
    api = fleet.simulate(fleet.RunConfig(steps=120))
    for f in figures:
        assert (f["tasks_completed"], f["collisions"], f["metrics"]["orders_delivered"], f["stats"]) == (
            api.tasks_completed, api.collisions, api.metrics["orders_delivered"], api.stats)


def test_every_setting_is_an_option_a_toml_key_and_has_its_help():
    import argparse

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    dests = {a.dest for a in parser._actions}  # noqa: SLF001 - the test reads what argparse made
    for name, f in settings().items():
        assert name in dests, name
        assert f.metadata["help"] and f.metadata["group"] in fleet.config.GROUPS, name


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"robots": 0}, "robots must be a whole number >= 1, got 0"),
    ({"robots": "six"}, "robots must be int, got 'six'"),
    ({"tasks": "dance"}, "tasks must be one of pickpack, endpoints, got 'dance'"),
    ({"problem": "p.json", "robots": 3}, "robots: the map, robots, starts and tasks come from problem p.json"),
    ({"tasks": "endpoints", "order_rate": 60.0}, "order_rate needs tasks pickpack"),
    ({"lanes": 1.0}, "lanes guides the anytime planner"),
    ({"ticks": 50}, "ticks is for League of Robot Runners problems"),
    ({"delay_p": 1.5}, "delay_p must be a chance between 0 and 1, got 1.5"),
])
def test_a_bad_setting_in_python_names_it(kwargs, message):
    with pytest.raises(FleetError, match=message):
        RunConfig(**kwargs)


def test_replace_checks_like_a_new_config_and_refuses_unknown_settings():
    base = RunConfig(robots=4)
    assert base.replace(seed=5).seed == 5 and base.seed == 0
    with pytest.raises(FleetError, match="robots must be a whole number >= 1"):
        base.replace(robots=-1)
    with pytest.raises(FleetError, match="unknown setting 'colour'"):
        base.replace(colour="red")
    with pytest.raises(dataclasses.FrozenInstanceError):
        base.robots = 5  # type: ignore[misc]


def test_fleet_sweep_on_its_defaults_finishes_every_run(capsys, tmp_path):
    # the case: with endpoints and homes as a sweep's defaults, every run failed on the seed map
    assert main(["sweep", "--robots", "2,4", "--seeds", "0-1", "--steps", "50", "--out", str(tmp_path / "s"),
                 "--quiet", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["failed"] == 0 and [p["robots"] for p in summary["sizes"]] == [2, 4]


def test_relative_paths_in_a_config_file_are_relative_to_its_folder(tmp_path, capsys, monkeypatch):
    """A config's map and outputs are found beside the file, whatever the current
    folder; a built-in map's name stays a name; the command line's paths
    stay relative to the current folder. fleet sweep reads the same file."""
    folder = tmp_path / "configs"
    (folder / "maps").mkdir(parents=True)
    (folder / "maps" / "m.map").write_text("type octile\nheight 3\nwidth 5\nmap\n.....\n.@.@.\n.....\n")
    (folder / "run.toml").write_text('map = "maps/m.map"\ntasks = "endpoints"\nrobots = 2\nsteps = 10\n'
                                     'record = "out/run.mcap"\n')
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    assert main(["simulate", "--config", str(folder / "run.toml"), "--quiet"]) == 0
    assert (folder / "out" / "run.mcap").is_file() and not (tmp_path / "elsewhere" / "out").exists()
    assert f"recording        {folder / 'out' / 'run.mcap'}" in capsys.readouterr().out
    assert main(["simulate", "--config", str(folder / "run.toml"), "--record", "here.mcap", "--quiet"]) == 0
    assert (tmp_path / "elsewhere" / "here.mcap").is_file()
    assert main(["sweep", "--config", str(folder / "run.toml"), "--robots", "1,2", "--seeds", "0", "--quiet",
                 "--out", "sweep"]) == 0
    assert json.loads((tmp_path / "elsewhere" / "sweep" / "summary.json").read_text())["sizes"]
    (folder / "seed.toml").write_text('map = "seed"\nrobots = 2\nsteps = 5\nrecord = "none"\n')
    assert main(["simulate", "--config", str(folder / "seed.toml"), "--quiet"]) == 0
    assert "seed: 2 robots" in capsys.readouterr().out
