"""Fleet-size sweeps: ``fleet sweep --robots 20,40,...,200 --seeds 0-9 --out DIR``.

Every (robots, seed) run of the lifelong simulation, in parallel: on this
machine with a process pool (``engine="local"``), or as Ray tasks on an
existing cluster or a local Ray started for the sweep (``engine="ray"``), with
no other change; a run gives the same figures on either engine. Results go to
``DIR/results.csv`` (one row per run) and ``DIR/summary.json`` (per fleet
size: median, min and max throughput, waiting share, the free-flow bound and
the knee), and a plot ``DIR/throughput.png`` when matplotlib is installed. A
failed run is reported with its parameters and does not lose the others.
With faults (``fleet.envs.faults``), a list of fault rates (``rates``, the values
of ``SweepSpec.fault_axis``: ``delay_p`` or ``breakdown_mtbf``) is one more
axis: one row per (robots, rate, seed), and the plot shows throughput
against the rate, one line per fleet size.

>>> parse_counts("20,40,...,100"), parse_counts("0-3")
([20, 40, 60, 80, 100], [0, 1, 2, 3])
"""

from __future__ import annotations

import csv
import json
import logging
import os
import statistics
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from fleet.config import RunConfig
from fleet.envs.errors import FleetError

__all__ = ["SweepSpec", "check_runs", "parse_counts", "run_sweep", "summarise", "write_outputs"]

#: The knee: the first fleet size beyond which one more robot adds less than
#: this share of what a robot adds in free flow.
KNEE_SHARE = 0.25


def parse_counts(text: str, what: str = "--robots") -> list[int]:
    """``"20,40,...,200"`` (an arithmetic progression), ``"0-9"`` (a range),
    ``"1,5,9"``, or a mix; a ``FleetError`` names the bad item."""
    items = [t.strip() for t in str(text).split(",") if t.strip()]
    out: list[int] = []
    try:
        k = 0
        while k < len(items):
            item = items[k]
            if item == "...":
                if len(out) < 2 or k + 1 >= len(items):
                    raise ValueError(item)
                step, end = out[-1] - out[-2], int(items[k + 1])
                if step <= 0:
                    raise ValueError(item)
                if end <= out[-1]:
                    raise FleetError(f"{what} {text!r}: {out[-2]},{out[-1]},... counts up, so it cannot end at {end}")
                out.extend(range(out[-1] + step, end + 1, step))
                if out[-1] != end:
                    out.append(end)
                k += 2
                continue
            if "-" in item[1:]:
                lo, hi = item.split("-", 1)
                if int(hi) < int(lo):
                    raise FleetError(f"{what} {text!r}: the range {item} runs backwards (expected LOW-HIGH)")
                out.extend(range(int(lo), int(hi) + 1))
            else:
                out.append(int(item))
            k += 1
    except ValueError:
        raise FleetError(f"{what}: cannot read {text!r} (expected e.g. 20,40,...,200 or 0-9)") from None
    if not out or any(v < 0 for v in out):
        raise FleetError(f"{what}: expected non-negative integers, got {text!r}")
    return list(dict.fromkeys(out))


@dataclass(frozen=True)
class SweepSpec:
    """What every run of a sweep shares: one ``RunConfig`` (its ``robots``
    and ``seed`` are the sweep's axes), and the fault rate swept, if any."""

    config: RunConfig = field(default_factory=RunConfig)
    fault_axis: str | None = None  # "delay_p" or "breakdown_mtbf": the fault rate swept (rates in run_sweep)

    def __post_init__(self) -> None:
        if self.fault_axis not in (None, "delay_p", "breakdown_mtbf"):
            raise FleetError(f"the fault axis must be delay_p or breakdown_mtbf, got {self.fault_axis!r}")

    def run_config(self, robots: int, seed: int, rate: float | None = None) -> RunConfig:
        """The configuration of one run."""
        more = {}
        if self.fault_axis is not None and rate is not None:
            more[self.fault_axis] = (rate or None) if self.fault_axis == "breakdown_mtbf" else rate  # MTBF 0: none
        return self.config.replace(robots=robots, seed=seed, **more)


_worker: dict = {}


def _prepare(spec: SweepSpec) -> None:
    """Per worker: the map and the shared route table, built once."""
    from fleet.setup import prepare

    setup = prepare(spec.config)
    _worker.update(spec=spec, warehouse=setup.warehouse, table=setup.table)


def _start_worker(spec: SweepSpec) -> None:
    """A pool worker's start: Ctrl-C is the parent's to handle (the terminal
    sends it to the whole group), and a failure to set up is reported by each
    run as its error, never as a broken pool."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # the parent's too: it stops the pool
    try:
        _prepare(spec)
    except Exception:  # noqa: BLE001 - _run_one prepares again and reports the error in its row
        _worker.clear()


def _run_one(spec: SweepSpec, robots: int, seed: int, rate: float | None = None) -> dict:
    """One run; never raises: a failure comes back as a row with its error."""
    from fleet.sim import simulate

    row = {"robots": robots, "seed": seed, "fault_rate": rate}
    try:
        if _worker.get("spec") != spec:
            _prepare(spec)
        config = spec.run_config(robots, seed, rate).replace(map=_worker["warehouse"], stations=None)
        r = simulate(config, table=_worker["table"])
        row.update(_figures(r))
    except Exception as exc:  # noqa: BLE001 - a failed run is reported, the sweep goes on
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["traceback"] = traceback.format_exc(limit=3)
    return row


def check_runs(spec: SweepSpec, robots: int) -> None:
    """The map, tasks, starts and faults of a sweep's runs, checked once,
    before any worker starts: the run is set up as ``fleet simulate`` sets it
    up and an environment of the largest fleet is reset (their
    ``FleetError`` is the one line the user sees, the same as ``fleet
    simulate``'s)."""
    from fleet.envs.warehouse_v0 import parallel_env
    from fleet.setup import prepare

    setup = prepare(spec.run_config(robots, 0))  # the route table learns nothing yet: each goal when first asked
    hint = " (use --starts random)" if setup.starts == "homes" and len(setup.warehouse.home_ids) == 0 else ""
    try:
        parallel_env(map=setup.warehouse, n_robots=robots, tasks=setup.tasks, starts=setup.starts,
                     max_cycles=1).reset(seed=0)
    except FleetError as exc:
        raise FleetError(f"{exc}{hint}") from None


def _figures(r) -> dict:
    """A run's row of figures."""
    m = r.metrics
    f = m.get("faults", {})
    shares = m["robot_shares"]
    return dict(delays=f.get("delays", 0), breakdowns=f.get("breakdowns", 0),
                robot_steps_lost=f.get("robot_steps_lost", 0),
                robot_steps_lost_share=f.get("robot_steps_lost_share", 0.0),
                tasks_completed=r.tasks_completed, throughput=r.throughput, ms_per_step=r.ms_per_step,
                collisions=r.collisions, moving=shares["moving"], waiting=shares["waiting"],
                working=shares["working"], idle=shares["idle"], deadlocks_broken=r.deadlocks_broken,
                orders_delivered=m.get("orders_delivered", ""), orders_per_hour=m.get("orders_per_hour", ""),
                order_cycle_time_median_s=m.get("order_cycle_time_median_s", ""),
                order_cycle_time_p95_s=m.get("order_cycle_time_p95_s", ""),
                station_queue_mean=m["station_queue_mean"], seconds=r.seconds, error="")


def run_sweep(
    spec: SweepSpec,
    robots: Sequence[int],
    seeds: Sequence[int],
    engine: str = "local",
    address: str | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    rates: Sequence[float | None] = (None,),
    on_row: Callable[[dict], None] | None = None,
    rows: list[dict] | None = None,
) -> list[dict]:
    """Every (robots, fault rate, seed) run (``rates``: the values of
    ``spec.fault_axis``); rows sorted by robots, rate, then seed.

    ``on_row`` is called with each row as its run finishes, and ``rows`` (a
    list of the caller's) receives them too: on Ctrl-C the runs in flight are
    stopped at once and the ``KeyboardInterrupt`` goes on to the caller, with
    every finished run in ``rows``."""
    jobs = [(n, s, q) for n in robots for q in rates for s in seeds]
    rows = [] if rows is None else rows

    def finished(row: dict) -> None:
        rows.append(row)
        if on_row is not None:
            on_row(row)
        if progress:
            progress(len(rows), len(jobs))

    if engine == "local":
        workers = workers or os.cpu_count() or 1
        pool = ProcessPoolExecutor(max_workers=workers, initializer=_start_worker, initargs=(spec,))
        try:
            futures = [pool.submit(_run_one, spec, n, s, q) for n, s, q in jobs]
            for f in as_completed(futures):
                finished(f.result())
        except BaseException:  # Ctrl-C or SIGTERM: stop the workers now, not after their runs
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.kill()  # they ignore SIGTERM, as the parent's to handle
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
    elif engine == "ray":
        if address is not None:
            check_ray_address(address)
        try:
            import ray
        except ImportError:
            raise FleetError("--engine ray needs Ray: in the source tree, pip install -e '.[ray]' (or pip install "
                             "ray)") from None
        started = not ray.is_initialized()
        if started:
            try:
                ray.init(address=address, include_dashboard=False, log_to_driver=False,
                         num_cpus=workers if address is None else None, logging_level=logging.WARNING)
            except (ConnectionError, TimeoutError) as exc:
                where = f"--address {address}" if address else "a local Ray"
                raise FleetError(f"{where}: Ray cannot connect ({str(exc).splitlines()[0]})") from None
        pending = []
        try:
            remote = ray.remote(_run_one)
            pending = [remote.remote(spec, n, s, q) for n, s, q in jobs]
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for row in ray.get(ready):
                    finished(row)
        except BaseException:
            for ref in pending:  # Ctrl-C: the runs in flight are cancelled
                ray.cancel(ref, force=True)
            raise
        finally:
            if started:
                ray.shutdown()
    else:
        raise FleetError(f"--engine must be 'local' or 'ray', got {engine!r}")
    return _sorted(rows)


def check_ray_address(address: str, timeout: float = 5.0) -> None:
    """A ``FleetError`` naming ``address`` unless something answers there
    within ``timeout`` seconds (Ray's own connect retries for minutes).
    ``auto`` and ``local`` are left to Ray; ``ray://HOST:PORT`` is Ray
    Client's address, ``HOST:PORT`` a head node's GCS.

    >>> check_ray_address("127.0.0.1:9", timeout=1.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    fleet.envs.errors.FleetError: --address 127.0.0.1:9: no Ray cluster answers there within 1 s ...; ...
    """
    import socket

    if address in ("auto", "local"):
        return
    where = address.split("://", 1)[-1]
    host, _, port = where.rpartition(":")
    if not host or not port.isdigit():
        raise FleetError(f"--address {address}: expected HOST:PORT (or ray://HOST:PORT, auto, local)")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise FleetError(f"--address {address}: no Ray cluster answers there within {timeout:g} s ({why}); start "
                         "one with `ray start --head` and give the address it prints, or leave --address out for a "
                         "local Ray") from None


def summarise(rows: list[dict], mean_trip: float) -> dict:
    """Per fleet size: throughput median / min / max over seeds, waiting share,
    the free-flow bound (robots / mean trip length) and the knee."""
    groups = sorted({(r["robots"], r.get("fault_rate")) for r in rows}, key=lambda g: (g[0], g[1] or 0.0))
    per = []
    for n, rate in groups:
        mine = [r for r in rows if r["robots"] == n and r.get("fault_rate") == rate]
        ok = [r for r in mine if not r["error"]]
        th = [r["throughput"] for r in ok]
        per.append({
            "robots": n,
            **({"fault_rate": rate} if rate is not None else {}),
            "runs": len(ok),
            "failed": sum(1 for r in mine if r["error"]),
            "throughput_median": statistics.median(th) if th else None,
            "throughput_min": min(th) if th else None,
            "throughput_max": max(th) if th else None,
            "waiting_share": statistics.mean(r["waiting"] for r in ok) if ok else None,
            "collisions": sum(r["collisions"] for r in ok),
            "free_flow": n / mean_trip,
            "robot_steps_lost_share": statistics.mean(r.get("robot_steps_lost_share", 0.0) for r in ok) if ok else None,
            "deadlocks_broken": sum(r["deadlocks_broken"] for r in ok),
        })
        orders = [r for r in ok if r.get("orders_per_hour", "") != ""]
        if orders:  # a pickpack sweep: what a warehouse engineer sizes a fleet by
            cycles = [r["order_cycle_time_p95_s"] for r in orders if r["order_cycle_time_p95_s"] is not None]
            per[-1].update(
                orders_per_hour_median=statistics.median(r["orders_per_hour"] for r in orders),
                order_cycle_time_p95_s_median=statistics.median(cycles) if cycles else None,
                station_queue_mean=statistics.mean(r["station_queue_mean"] for r in orders),
            )
    knee = None
    good = [p for p in per if p["throughput_median"] is not None and not p.get("fault_rate")]
    for a, b in zip(good, good[1:], strict=False):
        gain = (b["throughput_median"] - a["throughput_median"]) / (b["robots"] - a["robots"])
        if gain < KNEE_SHARE / mean_trip:
            knee = a["robots"]
            break
    return {"sizes": per, "mean_trip": mean_trip, "knee": knee, "knee_rule":
            f"the first size after which one more robot adds less than {KNEE_SHARE:.0%} of a free-flow robot's share"}


FIELDS = ["robots", "fault_rate", "seed", "tasks_completed", "throughput", "ms_per_step", "collisions", "moving",
          "waiting", "working", "idle", "deadlocks_broken", "orders_delivered", "orders_per_hour",
          "order_cycle_time_median_s", "order_cycle_time_p95_s", "station_queue_mean", "delays", "breakdowns",
          "robot_steps_lost", "seconds", "error"]


def _sorted(rows: list[dict]) -> list[dict]:
    return sorted(rows, key=lambda r: (r["robots"], r["fault_rate"] or 0.0, r["seed"]))


class _RowLog:
    """``results.csv`` written a row at a time, each flushed to the OS as its run
    finishes (a full disk is a ``FleetError`` naming the file)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            self._f = open(path, "w", newline="", encoding="utf-8")
            self._writer = csv.DictWriter(self._f, fieldnames=FIELDS, extrasaction="ignore")
            self._writer.writeheader()
            self._f.flush()
        except OSError as exc:  # nothing written: no empty file left behind
            if path.is_file():
                path.unlink(missing_ok=True)
            raise FleetError(f"{path}: cannot write the results ({exc.strerror or exc})") from None

    def write(self, row: dict) -> None:
        try:
            self._writer.writerow(row)
            self._f.flush()
        except OSError as exc:
            raise FleetError(f"{self.path}: cannot write the results ({exc.strerror or exc}); the rows before "
                             "this run's are in it") from None

    def __enter__(self) -> _RowLog:
        return self

    def __exit__(self, *exc) -> None:
        try:
            self._f.close()
        except OSError:
            pass


def _replace_text(path: Path, text: str) -> None:
    """Write ``text`` to a new file beside ``path``, then put it in its place:
    ``path`` is whole at every moment (the rows written so far, or all of them)."""
    part = path.with_name(path.name + ".part")
    try:
        part.write_text(text, encoding="utf-8", newline="")
        os.replace(part, path)
    except OSError as exc:
        part.unlink(missing_ok=True)
        raise FleetError(f"{path}: cannot write it ({exc.strerror or exc})") from None


def write_outputs(out: Path, rows: list[dict], summary: dict, meta: dict, plot: bool = True) -> list[str]:
    """``results.csv`` (sorted), ``summary.json`` and (with matplotlib and
    ``plot``) ``throughput.png``; returns messages for the user (a skipped
    plot says why)."""
    import io

    out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=FIELDS, extrasaction="ignore", lineterminator="\r\n")
    writer.writeheader()
    for r in rows:
        writer.writerow(r)
    _replace_text(out / "results.csv", buf.getvalue())
    _replace_text(out / "summary.json", json.dumps({**meta, **summary}, indent=2) + "\n")
    if not plot:
        return []
    notes = []
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        (out / "throughput.png").unlink(missing_ok=True)  # an earlier sweep's plot is not this one's
        return ["matplotlib is not installed: no throughput.png (in the source tree: pip install -e '.[render]')"]
    sizes = [p for p in summary["sizes"] if p["throughput_median"] is not None]
    if not sizes:
        (out / "throughput.png").unlink(missing_ok=True)
        return ["no successful run: no throughput.png"]
    if meta.get("fault_axis"):
        _plot_faults(plt, out, sizes, meta)
        return notes
    fig = throughput_figure(plt, sizes, summary, meta)
    _save_plot(plt, fig, out / "throughput.png")
    return notes


def _save_plot(plt, fig, path: Path) -> None:
    """Save a figure; a full disk is a ``FleetError`` (the results and the
    summary are written by then) and leaves no half picture behind."""
    try:
        fig.savefig(path, dpi=110)
    except OSError as exc:
        path.unlink(missing_ok=True)
        raise FleetError(f"{path}: cannot write the plot ({exc.strerror or exc}); results.csv and summary.json "
                         "are written") from None
    finally:
        plt.close(fig)


def throughput_figure(plt, sizes: list[dict], summary: dict, meta: dict):
    """Throughput against fleet size (median, spread over seeds, the
    free-flow bound, the knee; for pickpack the order rate as the ceiling it
    is), the waiting share from 0, and for pickpack orders per hour and the
    95th percentile cycle time; fleet sizes as whole numbers, the run's
    settings in the title."""
    from matplotlib.ticker import MaxNLocator

    xs = [p["robots"] for p in sizes]
    orders = meta.get("tasks") == "pickpack" and any(p.get("orders_per_hour_median") is not None for p in sizes)
    fig, axes = plt.subplots(3 if orders else 2, 1, figsize=(7, 9.5 if orders else 7), sharex=True)
    ax1, ax2 = axes[0], axes[1]
    ax1.fill_between(xs, [p["throughput_min"] for p in sizes], [p["throughput_max"] for p in sizes], alpha=0.25,
                     color="tab:blue", label="spread over seeds")
    ax1.plot(xs, [p["throughput_median"] for p in sizes], "o-", color="tab:blue", label="throughput (median)")
    ax1.plot(xs, [p["free_flow"] for p in sizes], "--", color="tab:green", label="free-flow bound")
    rate = meta.get("order_rate")
    if orders and rate:  # every order is two goals (the pick, the drop): the rate caps tasks per step
        ceiling = 2 * rate / 3600.0 * meta.get("step_seconds", 1.0)
        ax1.axhline(ceiling, color="tab:red", linestyle="-.", label=f"order rate ({rate:g} an hour)")
    if summary["knee"] is not None:
        ax1.axvline(summary["knee"], color="grey", linestyle=":", label=f"knee ({summary['knee']} robots)")
    ax1.set_ylabel("tasks per step")
    ax1.set_ylim(bottom=0)
    ax1.legend()
    seeds = meta.get("seeds") or []
    settings = (f"{meta.get('tasks', '')} tasks, {meta.get('starts', '')} starts, {meta.get('steps', '')} steps, "
                f"{len(seeds)} seed{'' if len(seeds) == 1 else 's'}")
    ax1.set_title(f"{meta.get('map', '')}: throughput against fleet size\n{settings}")
    ax2.plot(xs, [100 * p["waiting_share"] for p in sizes], "o-", color="tab:orange")
    ax2.set_ylabel("waiting robots (% of robot-steps)")
    ax2.set_ylim(bottom=0)
    if orders:
        ax3 = axes[2]
        ax3.plot(xs, [p.get("orders_per_hour_median") for p in sizes], "o-", color="tab:purple",
                 label="orders per hour (median)")
        ax3.set_ylabel("orders per hour")
        ax3.set_ylim(bottom=0)
        p95 = [p.get("order_cycle_time_p95_s_median") for p in sizes]
        if any(v is not None for v in p95):
            twin = ax3.twinx()
            twin.plot(xs, [v if v is not None else float("nan") for v in p95], "s--", color="tab:brown",
                      label="95th percentile cycle time")
            twin.set_ylabel("cycle time, 95th percentile (s)")
            twin.set_ylim(bottom=0)
            lines = ax3.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
            ax3.legend(lines, [ln.get_label() for ln in lines], loc="upper left")
    axes[-1].set_xlabel("robots")
    axes[-1].xaxis.set_major_locator(MaxNLocator(integer=True))
    if len(xs) <= 12:
        axes[-1].set_xticks(xs)
    fig.tight_layout()
    return fig


def _plot_faults(plt, out: Path, sizes: list[dict], meta: dict) -> None:
    """Throughput against the fault rate, one line per fleet size."""
    axis = meta["fault_axis"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for n in sorted({p["robots"] for p in sizes}):
        mine = [p for p in sizes if p["robots"] == n]
        xs = [p["fault_rate"] for p in mine]
        line = ax1.plot(xs, [p["throughput_median"] for p in mine], "o-", label=f"{n} robots (median)")[0]
        ax1.fill_between(xs, [p["throughput_min"] for p in mine], [p["throughput_max"] for p in mine], alpha=0.2,
                         color=line.get_color())
        ax2.plot(xs, [100 * p["robot_steps_lost_share"] for p in mine], "o-", color=line.get_color())
    label = "delay probability per robot-step" if axis == "delay_p" else "mean steps between breakdowns"
    ax1.set_ylabel("tasks per step")
    ax1.legend()
    ax1.set_title(f"{meta.get('map', '')}: throughput against {label} ({meta.get('fault_response', 'robust')})")
    ax2.set_ylabel("robot-steps lost to faults (%)")
    ax2.set_xlabel(label)
    fig.tight_layout()
    _save_plot(plt, fig, out / "throughput.png")


def _mean_trip(spec: SweepSpec) -> float:
    from fleet.bounds import free_flow
    from fleet.setup import order_source, prepare

    setup = prepare(spec.config.replace(robots=1), table=False)
    c, work = spec.config, 0
    if setup.tasks == "pickpack":
        src = order_source(c.pick_time, c.drop_time)
        work = src.pick_steps + src.drop_steps
    return 1.0 / free_flow(setup.warehouse, 1, setup.tasks, work)


def main_sweep(spec: SweepSpec, robots, seeds, engine, address, out: Path, progress=None,
               rates: Sequence[float | None] = (None,)) -> tuple[dict, list[str]]:
    """What ``fleet sweep`` does: run, summarise, write; returns the summary and notes."""
    from fleet.setup import prepare

    t0 = time.perf_counter()
    rows: list[dict] = []
    setup = prepare(spec.config.replace(robots=1), table=False)
    c = spec.config
    meta = {"map": setup.warehouse.name, "steps": setup.steps, "tasks": setup.tasks, "starts": setup.starts,
            "engine": engine, "seeds": list(seeds), "fault_axis": spec.fault_axis,
            "fault_response": c.fault_response, "order_rate": c.order_rate,
            "runs": len(robots) * len(seeds) * len(rates)}
    out.mkdir(parents=True, exist_ok=True)
    with _RowLog(out / "results.csv") as log:  # each row as its run finishes: a crash loses only the runs in flight
        try:
            done = run_sweep(spec, robots, seeds, engine=engine, address=address, progress=progress, rates=rates,
                             on_row=log.write, rows=rows)
        except KeyboardInterrupt:
            seconds = time.perf_counter() - t0
            summary = summarise(rows, _mean_trip(spec))
            write_outputs(out, _sorted(rows), {**summary, "seconds": seconds, "interrupted": True},
                          {**meta, "seconds": seconds}, plot=False)
            print(f"fleet: sweep stopped: {len(rows)} of {meta['runs']} runs finished, kept in {out}/results.csv "
                  "and summary.json", file=sys.stderr)
            raise
    seconds = time.perf_counter() - t0
    meta["seconds"] = seconds
    rows = done  # sorted by run_sweep
    summary = summarise(rows, _mean_trip(spec))
    notes = write_outputs(out, rows, summary, meta)
    failed = [r for r in rows if r["error"]]
    for r in failed:
        rate = f" {spec.fault_axis}={r['fault_rate']:g}" if spec.fault_axis else ""
        notes.append(f"run robots={r['robots']}{rate} seed={r['seed']} failed: {r['error']}")
    summary["seconds"] = seconds
    summary["failed"] = len(failed)
    return summary, notes
