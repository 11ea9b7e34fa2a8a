"""fleet's Python API: ``simulate(config, policy, observers)``.

One call runs a lifelong simulation and returns its ``SimResult``: the
environment hosts the robots and the task source, a policy (fleet's own
reservation scheduler unless you give one) acts, and the loop validates,
measures and, when ``config.record`` names a file, records every step.
``tasks="endpoints"`` is the RHCR protocol (every goal a uniformly random
pick endpoint, throughput = tasks finished per step); ``tasks="pickpack"``
(the default) runs orders: pick and drop times, a backlog or a Poisson
order stream, stations serving one robot at a time.

>>> from fleet.config import RunConfig
>>> result = simulate(RunConfig(robots=3, steps=30, tasks="endpoints", seed=1))
>>> result.collisions, result.steps
(0, 30)
>>> run = simulate(RunConfig(robots=4, steps=200, order_rate=360.0))
>>> run.metrics["orders_delivered"] > 0, run.collisions
(True, 0)
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from fleet.bounds import free_flow
from fleet.config import RunConfig
from fleet.envs.errors import FleetError
from fleet.loop import SimResult, run
from fleet.metrics import HEATMAP_FORMATS
from fleet.observers import Observer, StepOutcome
from fleet.outputs import output_path, write_safely
from fleet.policy import Policy, SchedulerPolicy
from fleet.setup import Setup, goal_table, order_source, prepare

__all__ = ["Observer", "Policy", "SchedulerPolicy", "SimResult", "StepOutcome", "free_flow", "goal_table",
           "order_source", "outputs", "simulate"]


def outputs(setup: Setup) -> dict[str, Path]:
    """The files ``setup``'s run will write (option -> path), checked before it
    starts: none of them one of its inputs, each one writable."""
    c = setup.config
    inputs: dict[str, Any] = {"--map": setup.warehouse.source}
    if setup.problem is not None:  # the map is the problem's, and so are the files it names
        inputs = {"--problem": setup.problem.source, "problem's map": setup.warehouse.source,
                  **dict(setup.problem.files)}
    if c.heatmap is not None and Path(c.heatmap).suffix.lower().lstrip(".") not in HEATMAP_FORMATS:
        raise FleetError(f"--heatmap {c.heatmap}: the picture's format comes from its suffix; use one of "
                         f"{', '.join('.' + f for f in HEATMAP_FORMATS)}")
    if c.heatmap is not None and importlib.util.find_spec("matplotlib") is None:
        raise FleetError(f"--heatmap {c.heatmap}: drawing it needs matplotlib, which is not installed: in the "
                         "source tree, pip install -e '.[render]' (or pip install matplotlib)")
    out: dict[str, Path] = {}
    for opt, text in (("--record", c.record), ("--heatmap", c.heatmap), ("--lorr-output", c.lorr_output)):
        if text is not None and str(text) != "none":  # record = "none": no recording
            out[opt] = output_path(str(text), opt, {**inputs, **out})
    if c.lorr_output is not None and setup.problem is None:  # and PlanViz's map beside it
        from fleet.logs.planviz import map_beside

        out["--lorr-output's map"] = output_path(str(map_beside(c.lorr_output)), "--lorr-output's map",
                                                 {**inputs, **out})
    return out


def simulate(
    config: RunConfig | None = None,
    policy: Policy | None = None,
    observers: Sequence[Any] = (),
    *,
    setup: Setup | None = None,
    table: Any = None,
    progress: Callable[[int, int], None] | None = None,
    record_process: bool = True,
    validate: bool = True,
    retable: Any = None,
) -> SimResult:
    """Run one simulation and measure it.

    Args:
        config: every setting of the run (``fleet.RunConfig``; default: the
            defaults, as ``fleet simulate`` runs them).
        policy: what decides the robots' actions, anything with ``reset(world)``
            and ``act(state, deadline)`` (``fleet.policy.Policy``); default:
            fleet's reservation scheduler.
        observers: more watchers of every step (``start``, ``step``, ``end``;
            ``fleet.observers``), after fleet's own metrics, validator and
            recorder.
        setup: the run's parts, as ``fleet.setup.prepare(config)`` makes them,
            for a caller that changes one (start cells, a fault model, a task
            source); ``config`` is then ``setup.config``.
        table: a shared route table to reuse (default: learned as needed).
        progress: called as ``progress(step, steps)`` after every step.
        record_process: write the recording from a second process (the same
            bytes as in the loop's thread, in less of the loop's time).
        validate: check every step with the independent validator
            (``fleet.planners.validate``) and the fault check.
        retable: ``retable(step, waits)`` after every step; a route table it
            returns routes the scheduler from then on.

    Returns:
        The run's ``SimResult``; with ``config.heatmap`` the congestion map
        is drawn there too.

    The validator raises ``fleet.planners.validate.PlanError`` on a conflict.
    A bad setting raises a ``FleetError`` naming it, before anything runs.
    """
    setup = setup or prepare(config, table)
    files = outputs(setup)
    result = run(setup, policy, observers, record=files.get("--record"), progress=progress,
                 record_process=record_process, validate=validate, retable=retable)
    if "--heatmap" in files:
        from fleet.metrics import save_heatmap

        note = write_safely(files["--heatmap"], "--heatmap", "the heatmap",
                            lambda path: save_heatmap(setup.warehouse, result.metrics["congestion"], path))
        if note:
            result.metrics["heatmap_note"] = note
    return result
